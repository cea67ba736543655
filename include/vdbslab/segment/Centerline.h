// vdbslab: the colon centerline and the fly-through camera path.
//
// Method (a penalised-distance centerline in the spirit of TEASAR, Sato et al. 2000, and of the
// virtual-colonoscopy path planning of Hong et al. 1997 / Bitter et al. 2001):
//   1. the lumen's 6-connected components (openvdb::tools::segmentActiveVoxels), one path each;
//   2. the exact anisotropic distance to the wall inside each component (DistanceTransform.h);
//   3. endpoints: a double sweep of Dijkstra's algorithm on the 26-connected voxel graph, each
//      time taking the voxel farthest along the lumen (rectum / caecum ends), or given ones;
//   4. the minimum-cost path between them, cost = step length x (maxRadius / radius)^centreWeight,
//      which keeps it near the medial axis;
//   5. Gaussian smoothing in arc length (never leaving the lumen), resampling at a fixed step;
//   6. a rotation-minimising camera frame (double reflection, Wang, Juettler, Zheng & Liu, "Computation
//      of rotation minimizing frames", ACM TOG 27(1), 2008), so the up vector never flips.
// World coordinates are RAS millimetres (the lumen grid's transform, possibly anisotropic).
#pragma once

#include <vdbslab/util/Interrupt.h>

#include <openvdb/openvdb.h>

#include <optional>
#include <string>
#include <vector>

namespace vdbslab {

struct Asset;

/// The accepted range of a CenterlineOptions number (inclusive): computeCenterline throws
/// InputError outside it, the CLI refuses it as a usage error. A 1e-9 mm step would ask for 1e12
/// points; a NaN or huge exponent makes every step cost NaN or inf.
struct CenterlineRange
{
    double lo, hi;
    bool contains(double v) const { return v >= lo && v <= hi; } ///< false for NaN
};
inline constexpr CenterlineRange kCenterlineStepMm{0.01, 1000.0};
inline constexpr CenterlineRange kCenterlineSmoothingMm{0.0, 100.0};
inline constexpr CenterlineRange kCenterlineLookAheadMm{0.0, 1000.0};
inline constexpr CenterlineRange kCenterlineCentreWeight{0.0, 32.0};

struct CenterlineOptions
{
    double stepMm = 1.0; ///< arc-length step between output points
    /// Gaussian smoothing of the voxel path (sigma, mm of arc length); 0 = automatic (2 voxels).
    double smoothingMm = 0.0;
    /// Half-width of the window (mm of arc length) over which the view direction is averaged.
    double lookAheadMm = 3.0;
    /// Exponent p of the centre penalty (maxRadius / radius)^p; larger keeps the path more central.
    double centreWeight = 4.0;
    /// Components with fewer lumen voxels get no path.
    std::uint64_t minComponentVoxels = 64;
    /// Given endpoints (world mm, both or neither): one path, in the component holding them.
    std::optional<openvdb::Vec3d> from, to;
    Interrupter* interrupter = nullptr;
    bool threaded = true;
};

struct CameraPathPoint
{
    openvdb::Vec3d position;  ///< world mm
    openvdb::Vec3d direction; ///< unit view direction (the smoothed tangent)
    openvdb::Vec3d up;        ///< unit, orthogonal to direction, parallel transported
    double arcLengthMm = 0.0; ///< from the start of the path
    double radiusMm = 0.0;    ///< distance to the centre of the nearest non-lumen voxel
};

/// One path per lumen component, largest component first; each path runs from its lower
/// (inferior, smaller world z) end to its upper end, i.e. rectum towards caecum for a full colon.
/// With given endpoints, one path from `from` to `to`.
struct Centerline
{
    std::vector<std::vector<CameraPathPoint>> paths;
    double stepMm = 1.0;
};

/// Computes the centerline. Throws EmptyResultError when the lumen is empty (or every component
/// is too small) and InputError when a given endpoint is not in the lumen or the two are in
/// different components.
Centerline computeCenterline(const openvdb::BoolGrid& lumen, const CenterlineOptions& options = {});

/// Metadata key of the centerline in the asset (JSON text, see docs/centerline.md).
constexpr const char* kCenterlineMetadataKey = "vdbslab_centerline_v1";

/// Stores the centerline in asset.extraMetadata (replacing an earlier one).
void storeCenterline(Asset& asset, const Centerline& centerline);
/// The stored centerline, if any; InputError when the stored text is malformed.
std::optional<Centerline> loadCenterline(const Asset& asset);

/// JSON text: {"format": "vdbslab_centerline", "version": 1, "step_mm", "paths": [...]}.
std::string centerlineToJson(const Centerline& centerline);
/// Parses centerlineToJson's text; InputError (naming `what`) when malformed.
Centerline centerlineFromJson(const std::string& json, const std::string& what = "centerline JSON");

/// Distances between our paths (all together) and a reference polyline, e.g. a ground truth.
struct CenterlineComparison
{
    double meanToReferenceMm = 0.0; ///< our points -> reference polyline
    double maxToReferenceMm = 0.0;
    double meanFromReferenceMm = 0.0; ///< reference points -> our polylines
    double maxFromReferenceMm = 0.0;
    double coveredFraction = 0.0; ///< reference points within toleranceMm of our paths
    /// With a lumen given: where the two lines part (reference points farther than toleranceMm
    /// from our paths), the wall clearance at those reference points and at their nearest points
    /// on our paths. It tells which line leaves the centre there: a reference drawn by hand or
    /// from a surface model need not follow the lumen's distance ridge.
    std::size_t apartCount = 0;
    double apartReferenceClearanceMm = 0.0; ///< mean clearance of the apart reference points
    double apartOursClearanceMm = 0.0;      ///< mean clearance of their nearest points on our paths
    std::size_t apartOursMoreCentral = 0;   ///< apart points whose nearest point of ours has more
};

/// Compares with `reference` (world mm). Point-to-polyline distances, exact per segment. With
/// `lumen`, also the clearances where the lines part (wallClearanceMm, one distance transform).
CenterlineComparison compareCenterlines(const Centerline& centerline,
                                        const std::vector<openvdb::Vec3d>& reference,
                                        double toleranceMm = 5.0, const openvdb::BoolGrid* lumen = nullptr,
                                        bool threaded = true);

/// Distance to the wall at world points: to the centre of the nearest non-lumen voxel, in mm,
/// trilinear between voxel centres, 0 off the lumen (the field behind CameraPathPoint::radiusMm,
/// over the whole lumen rather than one component). One exact distance transform over the
/// lumen's bounding box; ResourceError when that box is too large.
std::vector<double> wallClearanceMm(const openvdb::BoolGrid& lumen, const std::vector<openvdb::Vec3d>& world,
                                    bool threaded = true);

/// `count` camera poses evenly spaced in arc length along `path` (positions, directions and ups
/// interpolated linearly, directions and ups renormalised): the frames of a fly-through.
std::vector<CameraPathPoint> resamplePath(const std::vector<CameraPathPoint>& path, int count);

} // namespace vdbslab
