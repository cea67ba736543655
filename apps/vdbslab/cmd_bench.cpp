// vdbslab bench: speed against error along a fly-through (issue 6): every frame by the exact
// reference and by each configuration; CSV, JSON and a markdown summary in the output folder.
#include "CliCommon.h"
#include "RenderCli.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/asset/Convert.h>
#include <vdbslab/bench/FlythroughBench.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/render/TransferFunction.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/util/AtomicFile.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>
#include <vector>

namespace vdbslab::cli {

namespace {

struct BenchArgs
{
    std::string asset;
    int phantom = 0;
    double budgetGiB = 8.0;
    int frames = 300;
    std::string res = "512x512";
    double fov = 60.0;
    std::string outDir = "bench";
    int cpus = 0;
    std::string sweep = "default";
    std::string preset = BenchOptions{}.preset;
    int peers = 3;
    double memoryMib = 0.0;
};

int runBench(const BenchArgs& a, const Context& ctx)
{
    const auto threads = limitThreads(a.cpus);
    if (a.asset.empty() == (a.phantom == 0))
        throw CLI::ValidationError("ASSET/--phantom", "give an asset or --phantom N");
    std::vector<BenchConfig> configs;
    try {
        configs = benchSweep(a.sweep); // before any work: a typo fails at once
    } catch (const Error& e) {
        throw CLI::ValidationError("--sweep", e.what());
    }
    BenchOptions o;
    parseResolution(a.res, o.width, o.height);
    o.frameBudgetBytes = gibToBytes(a.budgetGiB); // rows beyond it run in later passes
    checkBenchFrameMemory(configs, o.width, o.height, o.frameBudgetBytes,
                          "raise it with --memory-budget GiB");
    checkFolderWritable(a.outDir); // made once the input is read: a bad input leaves no folder
    Asset asset;
    std::string source = a.asset;
    if (a.phantom > 0) {
        PhantomOptions po;
        po.dims = openvdb::Coord(a.phantom);
        // Converted in memory next: counted as a conversion's peak (ConvertOptions' defaults).
        ConvertOptions co;
        co.memoryBudgetBytes = gibToBytes(a.budgetGiB);
        po.memoryBudgetBytes = co.memoryBudgetBytes;
        po.workBytesPerVoxel = conversionReadOptions(co).workBytesPerVoxel;
        const Phantom ph = makePhantom(po);
        asset = buildAsset(ph.volume, segmentLumen(ph.volume));
        source = "the built-in phantom " + std::to_string(a.phantom) + "^3";
    } else {
        asset = readAsset(a.asset);
    }
    // On any failure from here on: no half report (a bad asset, a full disk, Ctrl-C).
    UndoOnFailure undo;
    undo.makeFolder(a.outDir);
    const std::filesystem::path dir(a.outDir);
    for (const char* name : {"bench.csv", "bench.json", "bench.md"}) checkWritable((dir / name).string());
    checkImageWritable((dir / "speed-vs-error.png").string());

    o.configs = std::move(configs);
    o.frames = a.frames;
    o.fovDeg = a.fov;
    o.preset = a.preset;
    Progress interrupt(ctx);
    o.interrupter = &interrupt;
    const bool bar = !ctx.quiet && errIsTerminal();
    o.progress = [&](std::size_t done, std::size_t total) {
        if (bar && (done % 8 == 0 || done == total))
            err() << "\rbench: " << done << " / " << total << " frames rendered"
                  << (done == total ? "\n" : "") << std::flush;
    };
    o.peerFrames = a.peers;
    o.memoryBudgetBytes = std::uint64_t(a.memoryMib * double(1 << 20));
    o.assetPath = a.asset;
    o.peer.workDir = a.outDir;
    o.peer.threads = a.cpus > 0 ? a.cpus : int(std::max(1u, std::thread::hardware_concurrency()));
    // vdb_render reads files: the phantom's asset is written for it and removed afterwards.
    const std::filesystem::path phantomFile = std::filesystem::path(a.outDir) / "bench-phantom-asset.vdb";
    struct RemoveAfter
    {
        std::filesystem::path path;
        ~RemoveAfter()
        {
            std::error_code e;
            if (!path.empty()) std::filesystem::remove(path, e);
        }
    } cleanup;
    if (a.peers > 0 && a.asset.empty()) {
        writeAsset(asset, phantomFile.string());
        cleanup.path = phantomFile;
        o.assetPath = phantomFile.string();
    }
    BenchReport rep = runFlythroughBench(asset, o);
    rep.source = source;
    const std::string md = benchMarkdown(rep);
    for (const auto& file : {std::pair{"bench.csv", benchCsv(rep)}, std::pair{"bench.json", benchJson(rep)},
                             std::pair{"bench.md", md}}) {
        const std::string path = (dir / file.first).string();
        writeAtomically(path, [&](const std::string& tmp) {
            std::ofstream f(tmp, std::ios::binary);
            f << file.second;
            if (!f.flush()) throw OutputError(path, "cannot write");
        });
        undo.wrote(path);
    }
    writeSpeedErrorPlot(rep, (dir / "speed-vs-error.png").string());
    undo.done();
    std::cout << md;
    note(ctx, "wrote " + (dir / "bench.csv").string() + ", bench.json, bench.md, speed-vs-error.png");
    return kOk;
}

} // namespace

void addBenchCommand(CLI::App& app, Context& ctx)
{
    auto a = std::make_shared<BenchArgs>();
    CLI::App* sub =
        app.add_subcommand("bench", "Speed against error along a fly-through (reference vs slab renderer)");
    sub->add_option("asset", a->asset, "Asset (.vdb); or --phantom N");
    sub->add_option("--phantom", a->phantom, "Make the built-in phantom at N^3 instead")
        ->check(CLI::Range(32, 1024));
    sub->add_option("--memory-budget", a->budgetGiB,
                    "Run the rows whose frames would not fit this many GiB side by side in later passes; "
                    "refuse a --res at which one row alone, or a --phantom whose making and conversion, "
                    "would need more")
        ->check(finiteRange(0.001, 1e6))
        ->capture_default_str();
    sub->add_option("--frames", a->frames, "Frames along the centerline")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
    sub->add_option("--res", a->res, "Image size WxH")->capture_default_str();
    sub->add_option("--fov", a->fov, "Vertical field of view, degrees")
        ->check(finiteRange(1.0, 170.0))
        ->capture_default_str();
    sub->add_option(
           "--preset", a->preset,
           "Transfer function of every configuration and the reference: ctc | soft-tissue, or a .json "
           "file of control points")
        ->check(transferFunctionName())
        ->capture_default_str();
    sub->add_option("-o,--output", a->outDir,
                    "Output folder (bench.csv, bench.json, bench.md, speed-vs-error.png)")
        ->capture_default_str();
    std::string families;
    for (const std::string& f : benchSweepFamilies()) families += f + ", ";
    sub->add_option("--sweep", a->sweep,
                    "Configurations, comma-separated sweep families: " + families +
                        "or all (docs/performance.md)")
        ->capture_default_str();
    sub->add_option("--peers", a->peers,
                    "Also time vdb_render and VTK's CPU mapper (when installed) on this many frames "
                    "(0 = no peers)")
        ->check(CLI::Range(0, 1000))
        ->capture_default_str();
    sub->add_option("--cpus", a->cpus, "Threads (0 = all)")->check(CLI::Range(0, 1024));
    sub->add_option("--memory-mib", a->memoryMib,
                    "Cache budgets of the slab rows rendering side by side; rows beyond it run in later "
                    "passes along the path (0 = three fifths of the memory available)")
        ->check(finiteRange(0.0, 1e9));
    sub->callback([a, &ctx] { ctx.exitCode = runBench(*a, ctx); });
}

} // namespace vdbslab::cli
