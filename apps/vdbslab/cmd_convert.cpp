// vdbslab convert: CT volume (DICOM folder, NIfTI, MetaImage, NRRD) -> sparse .vdb colon asset.
#include "CliCommon.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include <vdbslab/util/AtomicFile.h>

#include <nlohmann/json.hpp>

#include <iostream>
#include <memory>

namespace vdbslab::cli {

namespace {
struct ConvertArgs
{
    std::string input, output;
    float airHU = -800.0f;
    bool cleanse = false;
    float fluidHU = 200.0f;
    std::string seed;
    bool seedWorld = false;
    std::string mask;
    double minMl = 2.0;
    double bandMm = 3.0;
    double budgetGiB = 8.0;
    bool fullFloat = false;
};

int runConvert(const ConvertArgs& a, Context& ctx)
{
    const auto t0 = std::chrono::steady_clock::now();
    checkWritable(a.output); // fail before the expensive work
    Progress progress(ctx);

    ReadOptions ro;
    ro.memoryBudgetBytes = std::uint64_t(a.budgetGiB * 1024.0 * 1024.0 * 1024.0);
    ro.interrupter = &progress;
    progress.start("reading");
    const CtVolume volume = readVolume(a.input, ro);
    progress.end();
    const double tRead = secondsSince(t0);

    SegmentOptions so;
    so.airThresholdHU = a.airHU;
    so.cleanseFluid = a.cleanse;
    so.fluidThresholdHU = a.fluidHU;
    so.maskPath = a.mask;
    so.minSegmentMl = a.minMl;
    so.interrupter = &progress;
    if (!a.seed.empty()) {
        double v[3];
        if (!parseTriple(a.seed, v)) throw InputError("--seed", "expected X,Y,Z");
        so.seed = openvdb::Vec3d(v[0], v[1], v[2]);
        so.seedIsWorld = a.seedWorld;
    }
    progress.start("segmenting");
    const LumenSegmentation seg = segmentLumen(volume, so);
    progress.end();
    const double tSeg = secondsSince(t0) - tRead;

    AssetOptions ao;
    ao.wallBandMm = a.bandMm;
    ao.saveFloatAsHalf = !a.fullFloat;
    ao.interrupter = &progress;
    nlohmann::json params = {{"air_threshold_hu", a.airHU},
                             {"cleanse_fluid", a.cleanse},
                             {"fluid_threshold_hu", a.fluidHU},
                             {"mask", a.mask},
                             {"seed", a.seed},
                             {"seed_is_world", a.seedWorld},
                             {"min_segment_ml", a.minMl},
                             {"wall_band_mm", a.bandMm},
                             {"density_half_float", !a.fullFloat}};
    ao.parametersJson = params.dump();
    progress.start("building asset");
    Asset asset = buildAsset(volume, seg, ao);
    progress.end();
    writeAsset(asset, a.output);
    const double total = secondsSince(t0);

    const AssetStats st = computeStats(asset);
    std::cout << "converted " << a.input << " -> " << a.output << "\n";
    std::cout << "  volume " << st.dims.x() << "x" << st.dims.y() << "x" << st.dims.z() << ", spacing "
              << st.spacing[0] << " x " << st.spacing[1] << " x " << st.spacing[2] << " mm\n";
    std::cout << "  segments kept " << seg.kept.size() << ":";
    for (const auto& s : seg.kept) std::cout << " #" << s.id << " " << s.volumeMl << " ml";
    std::cout << "\n  rejected:";
    for (std::size_t i = 0; i < std::min<std::size_t>(4, seg.rejected.size()); ++i)
        std::cout << " " << roleName(seg.rejected[i].role) << " " << seg.rejected[i].volumeMl << " ml";
    std::cout << "\n  lumen_voxels " << st.lumenVoxels << ", density active " << st.densityActiveVoxels
              << " of " << st.totalVoxels << " ("
              << 100.0 * double(st.densityActiveVoxels) / double(st.totalVoxels) << " %)";
    if (seg.fluidVoxels) std::cout << ", cleansed fluid voxels " << seg.fluidVoxels;
    std::cout << "\n  time: read " << tRead << " s, segment " << tSeg << " s, total " << total << " s\n";
    return kOk;
}
} // namespace

void addConvertCommand(CLI::App& app, Context& ctx)
{
    auto a = std::make_shared<ConvertArgs>();
    CLI::App* sub = app.add_subcommand("convert", "Convert a CT volume into a sparse OpenVDB colon asset");
    sub->add_option("input", a->input, "DICOM series folder, .nii/.nii.gz, .mhd/.mha or .nrrd/.nhdr")
        ->required();
    sub->add_option("output", a->output, "Output asset (.vdb)")->required();
    sub->add_option("--air", a->airHU, "Air threshold in HU (voxels below are air)");
    sub->add_flag("--cleanse", a->cleanse,
                  "Electronic cleansing: tagged fluid touching the colon air is lumen");
    sub->add_option("--fluid", a->fluidHU, "Tagged-fluid threshold in HU (with --cleanse)");
    sub->add_option("--seed", a->seed,
                    "Keep only the component containing this voxel I,J,K (or X,Y,Z mm with --seed-mm)");
    sub->add_flag("--seed-mm", a->seedWorld, "--seed is in world RAS millimetres");
    sub->add_option("--mask", a->mask,
                    "Use this segmentation (same grid, non-zero = lumen) instead of thresholding");
    sub->add_option("--min-segment-ml", a->minMl, "Drop air components smaller than this (ml)");
    sub->add_option("--wall-band", a->bandMm, "Keep density this many mm around the lumen")
        ->check(CLI::Range(0.0, 100.0));
    sub->add_option("--memory-budget", a->budgetGiB, "Refuse volumes needing more than this many GiB")
        ->check(CLI::PositiveNumber);
    sub->add_flag("--full-float", a->fullFloat, "Store density as 32-bit floats (default 16-bit)");
    sub->callback([a, &ctx] { ctx.exitCode = runConvert(*a, ctx); });
}

} // namespace vdbslab::cli
