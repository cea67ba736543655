// vdbslab convert: CT volume (DICOM folder, NIfTI, MetaImage, NRRD) -> sparse .vdb colon asset.
#include "CliCommon.h"

#include <vdbslab/asset/Convert.h>
#include <vdbslab/util/AtomicFile.h>

#include <algorithm>
#include <iostream>
#include <memory>

namespace vdbslab::cli {

namespace {
/// The options bind to ConvertOptions' fields; --seed (seedText) is parsed, the budget and
/// --full-float are converted.
struct ConvertArgs
{
    ConvertOptions options; ///< seedText holds --seed as written
    double budgetGiB = 8.0;
    bool fullFloat = false;
};

int runConvert(const ConvertArgs& a, Context& ctx)
{
    // The output is checked before the seed is parsed, as the library checks it before reading.
    checkWritable(a.options.output);
    if (a.options.cleanseFluid && !(a.options.fluidThresholdHU > a.options.airThresholdHU))
        throw CLI::ValidationError("--fluid", "must be above --air (tagged fluid is brighter than air)");
    Progress progress(ctx);

    ConvertOptions o = a.options;
    if (!o.seedText.empty()) {
        double v[3];
        if (!parseTriple(o.seedText, v)) throw CLI::ValidationError("--seed", "expected X,Y,Z");
        o.seed = openvdb::Vec3d(v[0], v[1], v[2]);
    }
    o.densityHalfFloat = !a.fullFloat;
    o.memoryBudgetBytes = gibToBytes(a.budgetGiB);
    o.interrupter = &progress;
    o.onStage = [&progress](const char* stage, bool end) { end ? progress.end() : progress.start(stage); };
    const ConvertResult r = convertVolume(o);

    const AssetStats& st = r.stats;
    std::cout << "converted " << o.input << " -> " << o.output << "\n";
    std::cout << "  volume " << st.dims.x() << "x" << st.dims.y() << "x" << st.dims.z() << ", spacing "
              << st.spacing[0] << " x " << st.spacing[1] << " x " << st.spacing[2] << " mm\n";
    std::cout << "  segments kept " << r.kept.size() << ":";
    for (const auto& s : r.kept) std::cout << " #" << s.id << " " << s.volumeMl << " ml";
    std::cout << "\n  rejected:";
    for (std::size_t i = 0; i < std::min<std::size_t>(4, r.rejected.size()); ++i)
        std::cout << " " << roleName(r.rejected[i].role) << " " << r.rejected[i].volumeMl << " ml";
    std::cout << "\n  lumen_voxels " << st.lumenVoxels << ", density active " << st.densityActiveVoxels
              << " of " << st.totalVoxels << " ("
              << 100.0 * double(st.densityActiveVoxels) / double(st.totalVoxels) << " %)";
    if (r.fluidVoxels) std::cout << ", cleansed fluid voxels " << r.fluidVoxels;
    std::cout << "\n  time: read " << r.readSeconds << " s, segment " << r.segmentSeconds << " s, total "
              << r.totalSeconds << " s\n";
    return kOk;
}
} // namespace

void addConvertCommand(CLI::App& app, Context& ctx)
{
    auto a = std::make_shared<ConvertArgs>();
    CLI::App* sub = app.add_subcommand("convert", "Convert a CT volume into a sparse OpenVDB colon asset");
    sub->add_option("input", a->options.input, "DICOM series folder, .nii/.nii.gz, .mhd/.mha or .nrrd/.nhdr")
        ->required();
    sub->add_option("output", a->options.output, "Output asset (.vdb)")->required();
    sub->add_option(
        "--series", a->options.dicomSeries,
        "DICOM folder of several series (a study's supine and prone scans): the SeriesInstanceUID "
        "to convert, or a unique start of it (without it such a folder's error lists them)");
    sub->add_option("--air", a->options.airThresholdHU, "Air threshold in HU (voxels below are air)")
        ->check(finiteRange(-1e4, 1e4));
    CLI::Option* cleanse =
        sub->add_flag("--cleanse", a->options.cleanseFluid,
                      "Electronic cleansing: tagged fluid touching the colon air is lumen");
    // Each of these means nothing without the other: a usage error, not an option ignored.
    sub->add_option("--fluid", a->options.fluidThresholdHU, "Tagged-fluid threshold in HU (with --cleanse)")
        ->check(finiteRange(-1e4, 1e4))
        ->needs(cleanse);
    CLI::Option* seed =
        sub->add_option("--seed", a->options.seedText,
                        "Keep only the component containing this voxel I,J,K (or X,Y,Z mm with --seed-mm)");
    sub->add_flag("--seed-mm", a->options.seedIsWorld, "--seed is in world RAS millimetres")->needs(seed);
    sub->add_option("--mask", a->options.maskPath,
                    "Use this segmentation (same grid, non-zero = lumen) instead of thresholding");
    sub->add_option("--min-segment-ml", a->options.minSegmentMl, "Drop air components smaller than this (ml)")
        ->check(finiteRange(0.0, 1e9));
    sub->add_option("--outside-neck", a->options.outsideNeckMm,
                    "Cut air off the outside air where it joins only through a neck narrower than this "
                    "(mm; the rectal catheter); 0 keeps such necks")
        ->check(finiteRange(0.0, 100.0));
    sub->add_option("--wall-band", a->options.wallBandMm, "Keep density this many mm around the lumen")
        ->check(finiteRange(0.0, 100.0));
    sub->add_option("--memory-budget", a->budgetGiB,
                    "Refuse volumes whose conversion would need more than this many GiB at its peak (about "
                    "10 bytes a voxel)")
        ->check(finiteRange(0.001, 1e6));
    sub->add_flag("--full-float", a->fullFloat, "Store density as 32-bit floats (default 16-bit)");
    sub->callback([a, &ctx] { ctx.exitCode = runConvert(*a, ctx); });
}

} // namespace vdbslab::cli
