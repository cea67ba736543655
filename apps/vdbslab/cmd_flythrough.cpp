// vdbslab flythrough: frames along the colon centerline (stored by `vdbslab centerline --store`)
// or, with --from/--to, along a straight path; prints ms/frame of the reference ray caster.
#include "FrameRenderer.h"
#include "RenderCli.h"

#include <vdbslab/render/Image.h>
#include <vdbslab/render/TransferFunction.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/util/AtomicFile.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

namespace vdbslab::cli {

namespace {

struct FlyArgs : RenderArgs
{
    std::string outDir;
    int frames = 30;
    std::string from, to;
    int path = 0;
    std::string format = "png";
    bool noWrite = false;
    int prefetch = 0, prefetchBudget = 4;
};

struct Pose
{
    openvdb::Vec3d eye, dir, up;
};

int runFly(const FlyArgs& a, const Context& ctx)
{
    const auto threads = limitThreads(a.cpus);
    const Asset asset = readAsset(a.asset);
    checkFrameMemory(a, asset, !a.noWrite && a.format == "exr");
    if (!a.noWrite) checkFolderWritable(a.outDir); // made once the path and renderer stand

    std::vector<Pose> poses;
    if (!a.from.empty() || !a.to.empty()) {
        if (a.from.empty() || a.to.empty()) throw CLI::ValidationError("--from/--to", "give both");
        const openvdb::Vec3d p0 = parseVec(a.from, "--from"), p1 = parseVec(a.to, "--to");
        const openvdb::Vec3d dir = directionBetween(p0, p1, "--from and --to").unitSafe();
        const openvdb::Vec3d up = !a.up.empty()             ? parseDirection(a.up, "--up")
                                  : std::abs(dir.z()) < 0.9 ? openvdb::Vec3d(0, 0, 1)
                                                            : openvdb::Vec3d(0, 1, 0);
        for (int f = 0; f < a.frames; ++f) {
            const double w = a.frames == 1 ? 0.0 : double(f) / (a.frames - 1);
            poses.push_back({p0 + w * (p1 - p0), dir, up});
        }
    } else {
        const std::optional<Centerline> cl = loadCenterline(asset);
        if (!cl || cl->paths.empty())
            throw InputError(a.asset, "no centerline stored (run `vdbslab centerline ASSET --store`) "
                                      "and no --from/--to given");
        if (a.path < 0 || std::size_t(a.path) >= cl->paths.size() ||
            cl->paths[std::size_t(a.path)].size() < 2)
            throw InputError(a.asset, "centerline path " + std::to_string(a.path) + " does not exist");
        // --up replaces the path's own frame (e.g. superior throughout, as a reading room may want).
        const std::optional<openvdb::Vec3d> up =
            a.up.empty() ? std::nullopt : std::optional<openvdb::Vec3d>(parseDirection(a.up, "--up"));
        for (const CameraPathPoint& p : resamplePath(cl->paths[std::size_t(a.path)], a.frames))
            poses.push_back({p.position, p.direction, up ? *up : p.up});
    }

    if (!a.up.empty()) { // a fixed up cannot suit every view of a bending path: say where it did not
        const std::size_t parallel = std::size_t(std::count_if(
            poses.begin(), poses.end(), [](const Pose& p) { return upIsParallel(p.dir, p.up); }));
        if (parallel > 0)
            note(ctx, "--up is parallel to the view direction (within 2.6 degrees) at " +
                          std::to_string(parallel) + " of " + std::to_string(poses.size()) +
                          " frames: those use the world axis most perpendicular to their view");
    }
    if (a.prefetch > 0 && a.renderer != "slab")
        throw CLI::ValidationError("--prefetch", "needs --renderer slab (the reference caches nothing)");
    Progress progress(ctx);
    FrameRenderer renderer(a, asset, &progress);
    if (renderer.isSlab()) note(ctx, "compositor: " + renderer.compositorReason());
    // A failure part way (a full disk, Ctrl-C) takes back the frames written and the folders made:
    // no half fly-through.
    UndoOnFailure undo;
    if (!a.noWrite) undo.makeFolder(a.outDir);
    std::vector<double> ms;
    std::size_t prefetched = 0;
    auto cameraAt = [&](std::size_t f) { return makeCamera(a, poses[f].eye, poses[f].dir, poses[f].up); };
    Image img; // reused frame to frame, as a viewer's would be
    for (std::size_t f = 0; f < poses.size(); ++f) {
        checkInterrupt(&progress, int(100 * f / poses.size())); // between frames, whatever renders
        const auto t0 = std::chrono::steady_clock::now();
        renderer.render(cameraAt(f), img);
        if (a.prefetch > 0) { // part of the frame's time: the casts move earlier, they are not free
            prefetched += renderer.prefetch(camerasAhead(f, std::size_t(a.prefetch), poses.size(), cameraAt),
                                            std::size_t(a.prefetchBudget));
        }
        ms.push_back(1e3 * secondsSince(t0));
        if (!a.noWrite) {
            char name[64];
            std::snprintf(name, sizeof(name), "frame_%04zu.%s", f, a.format.c_str());
            const std::string path = (std::filesystem::path(a.outDir) / name).string();
            writeImage(img, path);
            undo.wrote(path);
        }
    }
    undo.done();
    // Median and worst of the frames after the first (which fills the slab caches).
    std::vector<double> warm(ms.begin() + (ms.size() > 1 ? 1 : 0), ms.end());
    std::sort(warm.begin(), warm.end());
    const double median = warm[warm.size() / 2], worst = warm.back();
    double total = 0.0;
    for (double m : ms) total += m;
    std::ostringstream s;
    s << std::fixed << std::setprecision(1) << "flythrough " << poses.size() << " frames " << a.res
      << " step " << a.step << " vox preset " << a.preset << " " << renderer.describe() << ": "
      << total / double(ms.size()) << " ms/frame mean, median " << median << " (" << 1e3 / median
      << " fps), worst " << worst << ", first " << ms.front();
    if (a.prefetch > 0) s << "; " << prefetched << " slab images cast ahead";
    std::cout << s.str() << "\n";
    return kOk;
}

} // namespace

void addFlythroughCommand(CLI::App& app, Context& ctx)
{
    auto a = std::make_shared<FlyArgs>();
    CLI::App* sub = app.add_subcommand("flythrough", "Render frames along the centerline (or --from/--to)");
    addRenderOptions(sub, *a);
    sub->add_option("-o,--output", a->outDir, "Output folder (frame_0000.png, ...)")->required();
    sub->add_option("--frames", a->frames, "Number of frames")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
    sub->add_option("--from", a->from, "Straight path start x,y,z (world mm)");
    sub->add_option("--to", a->to, "Straight path end x,y,z (world mm)");
    sub->add_option("--path", a->path, "Centerline path index (0 = largest component)");
    sub->add_flag("--no-write", a->noWrite, "Render and time the frames without writing them");
    sub->add_option("--prefetch", a->prefetch,
                    "Slab renderer: after each frame, cast the slab images the next N frames need ahead "
                    "(the paper's future work; timed with the frame)")
        ->check(CLI::Range(0, 1000));
    sub->add_option("--prefetch-budget", a->prefetchBudget,
                    "At most this many slab images cast ahead per frame")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
    sub->add_option("--format", a->format, "Frame file type")->check(CLI::IsMember({"png", "exr"}));
    sub->callback([a, &ctx] { ctx.exitCode = runFly(*a, ctx); });
}

} // namespace vdbslab::cli
