// vdbslab: a synthetic CT colonography volume with known ground truth (the built-in default data).
#pragma once

#include <vdbslab/Volume.h>
#include <vdbslab/util/Interrupt.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace vdbslab {

struct PhantomOptions
{
    openvdb::Coord dims{128, 128, 128};
    /// Millimetres per voxel; when zero, chosen so the volume spans a 380 mm abdomen.
    openvdb::Vec3d spacingMm{0.0, 0.0, 0.0};
    std::uint32_t seed = 1;
    double noiseSigmaHU = 15.0;    ///< CT noise (Gaussian)
    double blurSigmaVoxels = 0.6;  ///< partial-volume blur (Gaussian)
    bool taggedFluid = false;      ///< pools of tagged fluid (~+500 HU) in dependent parts
    bool collapsedSegment = false; ///< a collapsed stretch splitting the colon in two segments
    /// The rectal catheter of CT colonography: an air-filled tube (3.5 mm inner, 5 mm outer radius)
    /// from the rectum out through the skin, which joins the colon's air to the outside air.
    bool rectalTube = false;
    /// Phantoms whose floats, with workBytesPerVoxel more a voxel for what the caller does with
    /// them next, would need more memory than this are refused before anything is allocated
    /// (ResourceError). The default work is writing it as int16 (2 bytes) and 1 byte of slack:
    /// `vdbslab phantom` peaks at 5.9 bytes a voxel at 384^3 (over the process's own memory).
    std::uint64_t memoryBudgetBytes = std::uint64_t(8) << 30;
    std::uint32_t workBytesPerVoxel = 3;
    Interrupter* interrupter = nullptr;
    bool threaded = true;
};

struct PhantomPolyp
{
    openvdb::Vec3d centerWorld; ///< RAS mm
    double radiusMm = 0.0;
    double arcLengthMm = 0.0; ///< where along the centerline it sits
};

/// A named stretch of the colon, in arc length from the rectum.
struct PhantomSegment
{
    std::string name; ///< rectum, sigmoid, descending, transverse, ascending, caecum
    double beginMm = 0.0;
    double endMm = 0.0;
};

/// Hounsfield units the phantom paints (before blur and noise).
namespace phantom_hu {
constexpr float kAir = -1000.0f; ///< colon lumen and outside air
constexpr float kLung = -850.0f;
constexpr float kFat = -100.0f;
constexpr float kSoftTissue = 40.0f; ///< colon wall, polyps, skin, organs (roughly)
constexpr float kTaggedFluid = 500.0f;
constexpr float kBone = 900.0f; ///< cortical shell; cancellous interior is lower
} // namespace phantom_hu

struct PhantomTruth
{
    std::vector<openvdb::Vec3d> centerlineWorld; ///< RAS mm, rectum (start) to caecum (end)
    std::vector<double> radiusMm;                ///< lumen radius at each centerline point
    std::vector<double> arcLengthMm;
    std::vector<PhantomPolyp> polyps;
    /// Arc-length intervals [begin, end] of open lumen; one interval unless collapsed.
    std::vector<std::pair<double, double>> openIntervalsMm;
    std::uint32_t seed = 0;

    // Added fields (all lengths in world mm).
    std::vector<PhantomSegment> segments; ///< rectum ... caecum, in order
    /// Arc-length intervals holding tagged fluid pools (empty unless taggedFluid).
    std::vector<std::pair<double, double>> fluidIntervalsMm;
    double wallThicknessMm = 0.0; ///< colon wall around the lumen
    double lengthMm = 0.0;        ///< centerline length
    /// The anatomy is laid out for a 380 mm cube and scaled uniformly by this factor to fit the
    /// smallest extent of the field of view (1 for the default spacing); radii scale with it.
    double anatomyScale = 1.0;
    std::vector<openvdb::Vec3d> lungCentersWorld; ///< the two lungs (air that is not colon)
    std::uint64_t lumenAirVoxels = 0;             ///< voxels painted as colon air (before blur/noise)
    std::uint64_t fluidVoxels = 0;                ///< voxels painted as tagged fluid
    /// With rectalTube: the tube's axis from its end in the rectum to its end outside the body
    /// (RAS mm), and the voxels it painted as air that the colon did not (not in lumenAirVoxels).
    std::optional<std::pair<openvdb::Vec3d, openvdb::Vec3d>> rectalTubeWorld;
    std::uint64_t rectalTubeAirVoxels = 0;
    double rectalTubeInnerRadiusMm = 0.0; ///< its lumen's radius (with rectalTube)
};

struct Phantom
{
    CtVolume volume;
    PhantomTruth truth;
};

Phantom makePhantom(const PhantomOptions& options = {});

/// The ground truth as JSON text (dims, spacing, centerline, radii, polyps, segments).
std::string phantomTruthToJson(const Phantom& phantom);

} // namespace vdbslab
