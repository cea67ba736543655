// vdbslab: the whole conversion of a CT volume into a colon asset, in one call: read the volume
// (io/VolumeIO.h), segment the lumen (segment/LumenSegmentation.h), build the asset and write it
// atomically (asset/Asset.h), recording the options used in the asset's parameters JSON.
//
// This is what `vdbslab convert` and the Python module's convert, convert_array and convert_grid
// run, so the same options give the same file whichever front end made it.
#pragma once

#include <vdbslab/Volume.h>
#include <vdbslab/asset/Asset.h>
#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/util/Interrupt.h>

#include <openvdb/math/Vec3.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace vdbslab {

/// Called when a stage of convertVolume begins (`finished` false) and when it ends (true), in
/// order: "reading", "segmenting", "building asset", "writing". A stage that throws never ends.
using ConvertStageCallback = std::function<void(const char* stage, bool finished)>;

struct ConvertOptions
{
    std::string input;       ///< the volume readVolume reads (or, with a reader, the name it is known by)
    std::string output;      ///< the asset (.vdb) to write
    std::string dicomSeries; ///< DICOM folder of several series: which (ReadOptions::dicomSeries)

    // Segmentation (SegmentOptions).
    float airThresholdHU = -800.0f;
    bool cleanseFluid = false;
    float fluidThresholdHU = 200.0f;
    std::optional<openvdb::Vec3d> seed; ///< voxel (i, j, k), or world mm when seedIsWorld
    bool seedIsWorld = false;
    /// The seed as the user wrote it, recorded in the parameters; empty: "x,y,z" printed from seed.
    std::string seedText;
    std::string maskPath;
    double minSegmentMl = 2.0;
    double outsideNeckMm = 8.0; ///< SegmentOptions::outsideNeckMm (the rectal catheter's neck)

    // Asset (AssetOptions).
    double wallBandMm = 3.0;
    bool densityHalfFloat = true; ///< store density as 16-bit floats on disk

    /// The conversion's peak working memory: the volume's floats, its reading and the
    /// segmentation's arrays (ReadOptions::memoryBudgetBytes; conversionReadOptions). Volumes that
    /// would need more are refused before their voxels are read (ResourceError).
    std::uint64_t memoryBudgetBytes = std::uint64_t(8) << 30;

    /// Progress and cancellation for every stage (InterruptedError; no output file is left).
    Interrupter* interrupter = nullptr;
    ConvertStageCallback onStage;
};

struct ConvertResult
{
    AssetStats stats;                  ///< of the asset written
    std::vector<SegmentInfo> kept;     ///< the colon segments, largest first
    std::vector<SegmentInfo> rejected; ///< the largest rejected components
    std::uint64_t fluidVoxels = 0;     ///< tagged-fluid voxels cleansed into the lumen
    /// Wall-clock seconds per stage; total is the whole call.
    double readSeconds = 0.0, segmentSeconds = 0.0, buildSeconds = 0.0, writeSeconds = 0.0,
           totalSeconds = 0.0;
};

/// Produces the CT volume of a conversion (stage "reading"), e.g. from memory instead of a file.
using VolumeReader = std::function<CtVolume()>;

/// The ReadOptions a conversion reads its volume with: its budget, with the segmentation's
/// working memory declared as the work that follows the read. A VolumeReader of one's own should
/// check its volume against these (checkMemoryBudget) before it allocates one.
ReadOptions conversionReadOptions(const ConvertOptions& options);

/// Converts options.input (any volume readVolume reads) into the asset options.output.
/// The output is checked writable first; throws InputError, OutputError, ResourceError (over the
/// memory budget), EmptyResultError (no lumen) or InterruptedError, and then leaves no output.
ConvertResult convertVolume(const ConvertOptions& options);

/// The same with the volume produced by `read` (options.input only names it).
ConvertResult convertVolume(const ConvertOptions& options, const VolumeReader& read);

} // namespace vdbslab
