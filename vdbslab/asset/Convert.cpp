// vdbslab: convertVolume, the read -> segment -> build -> write sequence of a conversion (shared
// by the vdbslab command and the Python module).
#include <vdbslab/asset/Convert.h>

#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/util/AtomicFile.h>

#include <nlohmann/json.hpp>

#include <cctype>
#include <chrono>
#include <filesystem>
#include <sstream>

namespace vdbslab {

namespace {

double secondsSince(std::chrono::steady_clock::time_point t)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

/// Every option of the conversion, as recorded in the asset (vdbslab_parameters).
std::string parametersJson(const ConvertOptions& o)
{
    std::string seedText = o.seedText;
    if (seedText.empty() && o.seed) {
        std::ostringstream s;
        s << (*o.seed)[0] << "," << (*o.seed)[1] << "," << (*o.seed)[2];
        seedText = s.str();
    }
    const nlohmann::json params = {{"air_threshold_hu", o.airThresholdHU},
                                   {"cleanse_fluid", o.cleanseFluid},
                                   {"fluid_threshold_hu", o.fluidThresholdHU},
                                   {"mask", o.maskPath},
                                   {"dicom_series", o.dicomSeries},
                                   {"seed", seedText},
                                   {"seed_is_world", o.seedIsWorld},
                                   {"min_segment_ml", o.minSegmentMl},
                                   {"outside_neck_mm", o.outsideNeckMm},
                                   {"wall_band_mm", o.wallBandMm},
                                   {"density_half_float", o.densityHalfFloat}};
    return params.dump();
}

/// Runs one stage between the onStage calls and adds its duration to `seconds`.
template <typename F> auto stage(const ConvertOptions& o, const char* name, double& seconds, F&& f)
{
    const auto t = std::chrono::steady_clock::now();
    if (o.onStage) o.onStage(name, false);
    auto result = f();
    if (o.onStage) o.onStage(name, true);
    seconds = secondsSince(t);
    return result;
}

SegmentOptions segmentOptions(const ConvertOptions& o)
{
    SegmentOptions so;
    so.airThresholdHU = o.airThresholdHU;
    so.cleanseFluid = o.cleanseFluid;
    so.fluidThresholdHU = o.fluidThresholdHU;
    so.maskPath = o.maskPath;
    so.minSegmentMl = o.minSegmentMl;
    so.outsideNeckMm = o.outsideNeckMm;
    so.seed = o.seed;
    so.seedIsWorld = o.seedIsWorld;
    so.memoryBudgetBytes = o.memoryBudgetBytes;
    so.interrupter = o.interrupter;
    return so;
}

} // namespace

ReadOptions conversionReadOptions(const ConvertOptions& options)
{
    ReadOptions ro;
    ro.memoryBudgetBytes = options.memoryBudgetBytes;
    ro.workBytesPerVoxel = segmentationBytesPerVoxel(segmentOptions(options));
    ro.dicomSeries = options.dicomSeries;
    ro.interrupter = options.interrupter;
    return ro;
}

ConvertResult convertVolume(const ConvertOptions& options)
{
    return convertVolume(options,
                         [&options] { return readVolume(options.input, conversionReadOptions(options)); });
}

ConvertResult convertVolume(const ConvertOptions& o, const VolumeReader& read)
{
    const auto t0 = std::chrono::steady_clock::now();
    ConvertResult r;
    checkWritable(o.output); // fail before the expensive work
    // `convert scan.nii.gz scan.nii.gz` replaced the scan by an asset.
    std::string ext = std::filesystem::path(o.output).extension().string();
    for (char& ch : ext) ch = char(std::tolower(static_cast<unsigned char>(ch)));
    if (ext != ".vdb")
        throw OutputError(o.output, "an asset is a .vdb file: give the output the extension .vdb");
    for (const std::string& in : {o.input, o.maskPath})
        if (sameFile(in, o.output))
            throw OutputError(o.output, "is also an input: refusing to write over it");

    const CtVolume volume = stage(o, "reading", r.readSeconds, read);

    const SegmentOptions so = segmentOptions(o);
    const LumenSegmentation seg =
        stage(o, "segmenting", r.segmentSeconds, [&] { return segmentLumen(volume, so); });

    AssetOptions ao;
    ao.wallBandMm = o.wallBandMm;
    ao.saveFloatAsHalf = o.densityHalfFloat;
    ao.parametersJson = parametersJson(o);
    ao.interrupter = o.interrupter;
    const Asset asset =
        stage(o, "building asset", r.buildSeconds, [&] { return buildAsset(volume, seg, ao); });

    stage(o, "writing", r.writeSeconds, [&] {
        writeAsset(asset, o.output);
        return true;
    });

    r.stats = computeStats(asset);
    r.kept = seg.kept;
    r.rejected = seg.rejected;
    r.fluidVoxels = seg.fluidVoxels;
    r.totalSeconds = secondsSince(t0);
    return r;
}

} // namespace vdbslab
