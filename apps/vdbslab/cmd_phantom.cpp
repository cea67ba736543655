// vdbslab phantom: writes the built-in CT colonography phantom and its ground truth.
#include "CliCommon.h"

#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/phantom/Phantom.h>

#include <vdbslab/util/AtomicFile.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <memory>

namespace vdbslab::cli {

namespace {
struct PhantomArgs
{
    std::string output;
    std::string truth;
    int size = 128;
    std::string dims;
    std::string spacing;
    unsigned seed = 1;
    double noise = 15.0;
    bool fluid = false;
    bool collapsed = false;
    bool rectalTube = false;
    double budgetGiB = 8.0;
};

int runPhantom(const PhantomArgs& a, Context& ctx)
{
    const auto t0 = std::chrono::steady_clock::now();
    PhantomOptions opt;
    opt.dims = openvdb::Coord(a.size);
    double v[3];
    if (!a.dims.empty()) {
        if (!parseTriple(a.dims, v)) throw CLI::ValidationError("--dims", "expected X,Y,Z");
        for (const double d : v) // before the conversion to int, undefined beyond its range
            if (!(d >= 1.0 && d < 2147483648.0 && d == std::floor(d)))
                throw CLI::ValidationError("--dims", "expected three whole numbers of voxels");
        opt.dims = openvdb::Coord(int(v[0]), int(v[1]), int(v[2]));
    }
    if (!a.spacing.empty()) {
        if (!parseTriple(a.spacing, v)) throw CLI::ValidationError("--spacing", "expected X,Y,Z in mm");
        opt.spacingMm = openvdb::Vec3d(v[0], v[1], v[2]);
    }
    opt.seed = a.seed;
    opt.noiseSigmaHU = a.noise;
    opt.taggedFluid = a.fluid;
    opt.collapsedSegment = a.collapsed;
    opt.rectalTube = a.rectalTube;
    opt.memoryBudgetBytes = gibToBytes(a.budgetGiB);
    Progress progress(ctx);
    opt.interrupter = &progress;
    checkWritable(a.output);
    const std::string truthPath =
        a.truth.empty()
            ? a.output.substr(0, a.output.find_last_of('.') == std::string::npos ? a.output.size()
                                                                                 : a.output.rfind(".nii")) +
                  ".truth.json"
            : a.truth;
    checkWritable(truthPath);
    checkOutputsDistinct({}, {a.output, truthPath});

    progress.start("phantom");
    const Phantom phantom = makePhantom(opt);
    progress.end();
    writeVolume(phantom.volume, a.output);
    writeAtomically(truthPath, [&](const std::string& temp) {
        std::ofstream out(temp);
        out << phantomTruthToJson(phantom) << '\n';
        if (!out) throw OutputError(truthPath, "write failed");
    });
    const openvdb::Vec3d sp = phantom.volume.spacing();
    std::cout << "phantom " << a.output << ": " << phantom.volume.dims.x() << "x" << phantom.volume.dims.y()
              << "x" << phantom.volume.dims.z() << " voxels, spacing " << sp[0] << " x " << sp[1] << " x "
              << sp[2] << " mm, seed " << opt.seed << ", " << phantom.truth.polyps.size() << " polyps; truth "
              << truthPath << " (" << secondsSince(t0) << " s)\n";
    return kOk;
}
} // namespace

void addPhantomCommand(CLI::App& app, Context& ctx)
{
    auto args = std::make_shared<PhantomArgs>();
    CLI::App* sub = app.add_subcommand(
        "phantom", "Write a synthetic CT colonography volume (NIfTI/MHA/NRRD) and its ground truth JSON");
    sub->add_option("output", args->output, "Output volume (.nii.gz, .nii, .mha, .nrrd)")->required();
    sub->add_option("--truth", args->truth, "Ground-truth JSON path (default: OUTPUT stem + .truth.json)");
    sub->add_option("--size", args->size, "Cube size N (N^3 voxels)")->check(CLI::Range(16, 2048));
    sub->add_option("--dims", args->dims, "Dimensions X,Y,Z (overrides --size)");
    sub->add_option("--spacing", args->spacing, "Voxel spacing X,Y,Z in mm (default: 380 mm field of view)");
    sub->add_option("--seed", args->seed, "Random seed (anatomy variation and noise)");
    sub->add_option("--noise", args->noise, "CT noise sigma in HU")->check(finiteRange(0.0, 500.0));
    sub->add_flag("--fluid", args->fluid, "Add tagged-fluid pools");
    sub->add_flag("--collapsed", args->collapsed,
                  "Collapse a stretch of the descending colon (two segments)");
    sub->add_option("--memory-budget", args->budgetGiB,
                    "Refuse phantoms that would need more than this many GiB (7 bytes a voxel)")
        ->check(finiteRange(0.001, 1e6));
    sub->add_flag("--rectal-tube", args->rectalTube,
                  "Add the rectal catheter: an air-filled tube from the rectum out through the skin");
    sub->callback([args, &ctx] { ctx.exitCode = runPhantom(*args, ctx); });
}

} // namespace vdbslab::cli
