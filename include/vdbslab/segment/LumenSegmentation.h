// vdbslab: segmentation of the colon lumen (the air, and optionally tagged fluid, inside the colon).
//
// Method: threshold air, label 6-connected components, discard air touching the volume border
// across the body (outside air; the faces that cut the body axis may cut the colon) and lung-shaped
// components, keep the large remaining ones: a well distended
// colon is one component, a collapsed colon several. Lungs are told apart by shape, not position:
// a colon segment is a tube, so its volume V is large against the cube of its largest inscribed
// radius r (V / r^3 = pi L / r for a tube of length L), whereas a lung is compact (V / r^3 ~ 10).
// Before classifying, air joined to the outside only through a thin neck (the rectal catheter) is
// split off it (segment/OutsideAirNecks.h).
#pragma once

#include <vdbslab/Volume.h>
#include <vdbslab/util/Interrupt.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace vdbslab {

struct SegmentOptions
{
    float airThresholdHU = -800.0f; ///< voxels below are air
    /// Electronic cleansing: tagged fluid (above fluidThresholdHU) touching the colon air counts
    /// as lumen, and the partial-volume layer between air and fluid is absorbed into the lumen.
    /// Outside air and lungs are found on the air alone first, so that bone (also above the
    /// threshold) near the skin cannot join the colon to the outside air. The layer is bridged
    /// by 2 voxels on each side, which on coarse scans reaches bone near the colon through its
    /// wall; components above the threshold that do not meet the air over a level (segment/
    /// FluidLevels.h: contact with the air below a quarter of V^(2/3)) are bone, not fluid.
    bool cleanseFluid = false;
    float fluidThresholdHU = 200.0f;
    /// Keep only the component containing this voxel (index space, or world mm when seedIsWorld).
    std::optional<openvdb::Vec3d> seed;
    bool seedIsWorld = false;
    /// Use this segmentation (any volume readable by readVolume, same grid; non-zero = lumen)
    /// instead of thresholding; components are still labelled and reported.
    std::string maskPath;
    double minSegmentMl = 2.0;          ///< smaller components are dropped
    double minFractionOfLargest = 0.02; ///< ... and those below this fraction of the largest
    double lungMinMl = 150.0;           ///< compact components at least this big are lungs
    double tubeMinElongation = 25.0;    ///< V / r^3 below this is "compact"
    /// Air joined to the outside air only through necks narrower than this (mm) and at most
    /// pi * outsideNeckMm^2 in cross-section is split off before classifying: the rectal catheter
    /// of CT colonography joins the colon's air to the air around the body. 0 keeps the necks.
    double outsideNeckMm = 8.0;
    /// Memory budget for reading `maskPath` beside the volume (ReadOptions::memoryBudgetBytes).
    std::uint64_t memoryBudgetBytes = std::uint64_t(8) << 30;
    Interrupter* interrupter = nullptr;
    bool threaded = true;
};

/// One connected air component and what was decided about it.
struct SegmentInfo
{
    enum class Role { Colon, Outside, Lung, Small, NotSeeded, NoAir };
    int id = 0; ///< 1-based among kept segments; 0 for rejected ones
    Role role = Role::Colon;
    std::uint64_t voxels = 0;
    double volumeMl = 0.0;
    openvdb::CoordBBox bbox;  ///< index space
    double maxRadiusMm = 0.0; ///< largest inscribed sphere, to about 2 voxels (0 where not computed)
    double elongation = 0.0;  ///< V / r^3 (0 where not computed)
};

const char* roleName(SegmentInfo::Role role);

struct LumenSegmentation
{
    openvdb::BoolGrid::Ptr lumen;      ///< active (and true) where lumen; the volume's transform
    std::vector<SegmentInfo> kept;     ///< the colon segments, largest first
    std::vector<SegmentInfo> rejected; ///< the largest rejected components, for reports
    std::uint64_t fluidVoxels = 0;     ///< voxels added by electronic cleansing
    /// With cleansing, lumen voxels at or above this HU are fluid or the air/fluid layer; the
    /// asset replaces them by air (-1000 HU). NaN without cleansing.
    float cleansedAboveHU = std::numeric_limits<float>::quiet_NaN();
};

/// Working memory of segmentLumen per voxel of the volume, beside the volume itself (the peak;
/// the lumen grid it returns is sparse and not counted). Reading a mask needs its own, checked
/// against options.memoryBudgetBytes.
std::uint32_t segmentationBytesPerVoxel(const SegmentOptions& options);

/// Segments the lumen. Throws EmptyResultError when nothing is kept.
LumenSegmentation segmentLumen(const CtVolume& volume, const SegmentOptions& options = {});

} // namespace vdbslab
