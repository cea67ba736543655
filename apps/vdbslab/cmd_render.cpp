// vdbslab render: one frame of the exact reference ray caster (issue 4), RGBA + first-hit depth.
#include "FrameRenderer.h"
#include "RenderCli.h"

#include <vdbslab/render/DefaultView.h>
#include <vdbslab/render/FrameMemory.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/render/TransferFunction.h>
#include <vdbslab/util/AtomicFile.h>

#include <tbb/global_control.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

namespace vdbslab::cli {

void addRenderOptions(CLI::App* sub, RenderArgs& a)
{
    sub->add_option("asset", a.asset, "Asset (.vdb) with a density grid (HU)")->required();
    sub->add_option("--res", a.res, "Image size WxH")->capture_default_str();
    sub->add_option("--fov", a.fov, "Vertical field of view, degrees")
        ->check(finiteRange(1.0, 170.0))
        ->capture_default_str();
    sub->add_option("--near", a.nearMm, "Near plane, mm from the eye")->check(finiteRange(0.0, 1e6));
    sub->add_flag("--ortho", a.ortho, "Orthographic camera");
    sub->add_option("--frame", a.frameMm, "Orthographic frame width, mm (default 80)")
        ->check(finiteRange(0.0, 1e6));
    sub->add_option("--step", a.step, "Sample distance, voxels (of the smallest spacing)")
        ->check(finiteRange(0.01, 100.0))
        ->capture_default_str();
    sub->add_option("--preset", a.preset,
                    "Transfer function: ctc | soft-tissue, or a .json file of control points (docs/cli.md)")
        ->check(transferFunctionName())
        ->capture_default_str();
    sub->add_flag("--exhaustive", a.exhaustive, "No empty-space skipping (proves skipping exact)");
    sub->add_flag("--no-beams", a.noBeams,
                  "Each ray crosses the air alone, not in 8x8 packets (same image; to measure the beams)");
    sub->add_option("--cpus", a.cpus, "Threads (0 = all)")->check(CLI::Range(0, 1024));
    sub->add_option("--tile", a.tile, "Tile size, pixels")->check(CLI::Range(1, 4096))->capture_default_str();
    sub->add_option("--up", a.up, "Up vector x,y,z (default: asset superior +z, or the path's frame)");
    sub->add_option("--renderer", a.renderer, "reference (exact ray caster) | slab (slab renderer)")
        ->check(CLI::IsMember({"reference", "slab"}))
        ->capture_default_str();
    sub->add_option("--warp", a.warp, "Slab image warp: plane | portal | mesh | mipmesh")
        ->check(CLI::IsMember({"plane", "portal", "mesh", "mipmesh"}))
        ->capture_default_str();
    sub->add_option("--cache", a.cache, "Slab image caches: none | host | host+texture")
        ->check(CLI::IsMember({"none", "host", "host+texture"}))
        ->capture_default_str();
    sub->add_option("--compositor", a.compositor,
                    "auto | cpu | gl (auto: GL on a hardware OpenGL 3.3 driver, else cpu)")
        ->check(CLI::IsMember({"auto", "cpu", "gl"}))
        ->capture_default_str();
    sub->add_option("--tolerance", a.tolerance, "Slab image reuse tolerance, degrees")
        ->check(finiteRange(0.5, 45.0))
        ->capture_default_str();
    sub->add_option("--mesh-merge", a.meshMerge,
                    "Mesh warp: draw grid blocks planar within V voxels as two triangles (0 = regular grid)")
        ->check(finiteRange(0.0, 64.0))
        ->capture_default_str();
    CLI::Option* blend =
        sub->add_option(
               "--switch-blend", a.switchBlend,
               "Slab renderer: blend the two nearest slab sets within DEG of their boundary (0 = off; "
               "frames there cost about twice)")
            ->check(finiteRange(0.0, 45.0))
            ->capture_default_str();
    sub->add_option("--switch-fade", a.switchFade,
                    "Slab renderer: cross-fade each slab-set switch over N frames instead of the "
                    "--switch-blend (0 = off)")
        ->check(CLI::Range(0, 1000))
        ->capture_default_str()
        ->excludes(blend);
    sub->add_flag("--deferred-shading,!--baked-shading", a.deferredShading,
                  "Slab renderer: light each fragment with its own pixel's ray (as the reference; the "
                  "default), or bake the slab's projection direction into its image (the paper's)");
    sub->add_option(
           "--hole-fill", a.holeFill,
           "Slab renderer: ray cast exactly the pixels the slabs left below this opacity (holes near "
           "the eye; 0 = off)")
        ->check(finiteRange(0.0, 1.0))
        ->capture_default_str();
    sub->add_option("--near-field", a.nearFieldMm,
                    "Slab renderer: ray cast exactly, in front of the slabs, what lies within MM of the "
                    "eye (0 = off; it moves with the eye, so plane crossings and set switches do not pop)")
        ->check(finiteRange(0.0, 1e6))
        ->capture_default_str();
    sub->add_option("--near-field-pitch", a.nearFieldPitch,
                    "Slab renderer: one near-field ray per NxN pixels, upsampled")
        ->check(CLI::Range(1, 16))
        ->capture_default_str();
    sub->add_option("--disk-cache", a.diskCache,
                    "Slab renderer: folder of an on-disk slab image database (L3), read before casting "
                    "and filled by every cast; keyed by the asset and settings, so never stale");
    sub->add_option("--disk-cache-mib", a.diskCacheMiB,
                    "Budget of the disk cache, MiB (least recently used images are deleted beyond it)")
        ->check(finiteRange(0.0, 1e9))
        ->capture_default_str();
    sub->add_option("--thickness", a.thickness, "Slab thickness, voxels (0 = stored sets, else about 12 mm)")
        ->check(CLI::Range(0, 4096));
    sub->add_option("--exact-layers", a.exactLayers,
                    "Slab layers nearest the eye ray cast exactly (0 = the paper's method)")
        ->check(CLI::Range(0, 1 << 20))
        ->capture_default_str();
    sub->add_option("--pitch", a.pitch,
                    "One ray per NxN pixels, upsampled (reference: the whole frame; slab: its exact layers)")
        ->check(CLI::Range(1, 16))
        ->capture_default_str();
    sub->add_option(
           "--refine", a.refine,
           "With --pitch: refine adaptively, casting rays where the coarse image bends by more than T "
           "(RGBA, 0..1; 0 = none)")
        ->check(finiteRange(0.0, 1.0))
        ->capture_default_str();
    sub->add_option("--memory-budget", a.budgetGiB,
                    "Refuse an image size whose frame, with the asset, would need more than this many GiB")
        ->check(finiteRange(0.001, 1e6))
        ->capture_default_str();
}

void checkFrameMemory(const RenderArgs& a, const Asset& asset, bool exr)
{
    int w = 0, h = 0;
    parseResolution(a.res, w, h);
    const FrameCost cost =
        a.renderer == "slab" ? slabFrameCost(slabRenderOptions(a, nullptr), exr) : referenceFrameCost(exr);
    vdbslab::checkFrameMemory(cost, w, h, asset, gibToBytes(a.budgetGiB),
                              "raise it with --memory-budget GiB");
}

void parseResolution(const std::string& text, int& w, int& h)
{
    char x = 0;
    std::istringstream s(text);
    if (!(s >> w >> x >> h) || (x != 'x' && x != 'X') || !s.eof() || w < 1 || h < 1 || w > 16384 || h > 16384)
        throw CLI::ValidationError("--res", "expected WxH (1..16384), got '" + text + "'");
}

openvdb::Vec3d parseVec(const std::string& text, const char* what)
{
    double v[3];
    if (!parseTriple(text, v)) throw CLI::ValidationError(what, "expected x,y,z, got '" + text + "'");
    return openvdb::Vec3d(v[0], v[1], v[2]);
}

openvdb::Vec3d parseDirection(const std::string& text, const char* what)
{
    const openvdb::Vec3d v = parseVec(text, what);
    if (!(v.length() > 1e-12))
        throw CLI::ValidationError(what, "is the zero vector, which names no direction");
    return v;
}

openvdb::Vec3d directionBetween(const openvdb::Vec3d& from, const openvdb::Vec3d& to, const char* flags)
{
    // Relative to the points' size: at 1e5 mm a difference below 1e-7 mm is rounding, not a view.
    // Both are scaled first, so that points far out (1e300 mm) neither overflow nor look equal.
    auto maxAbs = [](const openvdb::Vec3d& v) {
        return std::max({std::abs(v.x()), std::abs(v.y()), std::abs(v.z())});
    };
    const double scale = std::max({1.0, maxAbs(from), maxAbs(to)});
    const openvdb::Vec3d d = to / scale - from / scale;
    if (!(d.length() > 1e-12))
        throw CLI::ValidationError(flags, "are the same point, which gives no view direction");
    return d;
}

Camera makeCamera(const RenderArgs& a, const openvdb::Vec3d& eye, const openvdb::Vec3d& dir,
                  const openvdb::Vec3d& up)
{
    Camera c;
    parseResolution(a.res, c.width, c.height);
    c.eye = eye;
    c.direction = dir;
    c.up = perpendicularUp(dir, up); // a default up along the view: the most perpendicular axis
    c.fovYDegrees = a.fov;
    c.nearMm = a.nearMm;
    c.orthographic = a.ortho;
    const double frame = a.frameMm > 0.0 ? a.frameMm : 80.0;
    c.orthoHeightMm = frame * c.height / c.width;
    c.validate();
    return c;
}

std::shared_ptr<void> limitThreads(int cpus)
{
    if (cpus <= 0) return nullptr;
    return std::make_shared<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                 std::size_t(cpus));
}

ReferenceRenderOptions renderOptions(const RenderArgs& a, Interrupter* interrupter)
{
    ReferenceRenderOptions o;
    o.stepVoxels = a.step;
    o.exhaustive = a.exhaustive;
    o.beamSkipping = !a.noBeams;
    o.tileSize = a.tile;
    o.pixelPitch = a.pitch;
    o.refineThreshold = a.refine;
    o.interrupter = interrupter;
    return o;
}

namespace {

struct RenderCommandArgs : RenderArgs
{
    std::string output;
    std::string depth;
    std::string eye, lookat;
    int repeat = 1;
};

int runRender(const RenderCommandArgs& a, const Context& ctx)
{
    const auto threads = limitThreads(a.cpus);
    const Asset asset = readAsset(a.asset);
    const auto isExr = [](const std::string& path) {
        std::string ext = std::filesystem::path(path).extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(),
                       [](unsigned char c) { return char(std::tolower(c)); });
        return ext == ".exr";
    };
    checkFrameMemory(a, asset, isExr(a.output) || isExr(a.depth));
    checkImageWritable(a.output);
    if (!a.depth.empty()) checkImageWritable(a.depth);
    checkOutputsDistinct({a.asset}, {a.output, a.depth});
    openvdb::Vec3d eye, dir, up;
    if (a.eye.empty()) {
        CameraView view;
        try {
            view = defaultView(asset);
        } catch (const EmptyResultError& e) {
            throw EmptyResultError(std::string(e.what()) + ": give --eye and --lookat");
        }
        eye = view.eye, dir = view.direction, up = view.up;
        if (!a.lookat.empty())
            dir = directionBetween(eye, parseVec(a.lookat, "--lookat"), "--lookat and the eye");
    } else {
        eye = parseVec(a.eye, "--eye");
        if (a.lookat.empty()) throw CLI::ValidationError("--lookat", "required with --eye");
        dir = directionBetween(eye, parseVec(a.lookat, "--lookat"), "--eye and --lookat");
        up = openvdb::Vec3d(0, 0, 1); // superior
    }
    if (!a.up.empty()) {
        up = parseDirection(a.up, "--up");
        if (upIsParallel(dir, up)) // replacing what was asked for would roll the image unasked
            throw CLI::ValidationError("--up", "is parallel to the view direction (within 2.6 degrees), "
                                               "which leaves the image's roll undefined: give another");
    }
    const Camera cam = makeCamera(a, eye, dir, up);

    Progress progress(ctx);
    const auto t0 = std::chrono::steady_clock::now();
    FrameRenderer renderer(a, asset, &progress);
    const double buildMs = 1e3 * secondsSince(t0);
    if (renderer.isSlab()) note(ctx, "compositor: " + renderer.compositorReason());
    Image img;
    double best = INFINITY, total = 0.0, first = 0.0;
    for (int i = 0; i < a.repeat; ++i) {
        const auto t1 = std::chrono::steady_clock::now();
        renderer.render(cam, img);
        const double ms = 1e3 * secondsSince(t1);
        if (i == 0) first = ms;
        best = std::min(best, ms), total += ms;
    }
    writeImage(img, a.output);
    if (!a.depth.empty()) writeDepth(img, a.depth);
    std::ostringstream s;
    s << std::fixed << std::setprecision(1) << "render " << cam.width << "x" << cam.height << " step "
      << a.step << " vox preset " << a.preset << " " << renderer.describe() << ": " << total / a.repeat
      << " ms/frame (best " << best << ", " << a.repeat << " frames";
    if (renderer.isSlab()) s << ", first " << first << " fills the caches";
    s << "), setup " << buildMs << " ms";
    std::cout << s.str() << "\n";
    std::ostringstream where; // %g-like: an eye far out (1e300 mm) was 300 digits of std::to_string
    where << "eye " << eye.x() << "," << eye.y() << "," << eye.z() << "  " << renderer.lastFrameStats();
    note(ctx, where.str());
    return kOk;
}

} // namespace

void addRenderCommand(CLI::App& app, Context& ctx)
{
    auto a = std::make_shared<RenderCommandArgs>();
    CLI::App* sub =
        app.add_subcommand("render", "Render one frame (exact reference ray caster, or --renderer slab)");
    addRenderOptions(sub, *a);
    sub->add_option("-o,--output", a->output, "Image (.png, .exr: RGBA + Z)")->required();
    sub->add_option("--depth", a->depth, "First-hit depth image (.exr float mm, or .png 16-bit)");
    sub->add_option("--eye", a->eye, "Camera position x,y,z (world mm); default: inside the largest lumen");
    sub->add_option("--lookat", a->lookat, "Point to look at x,y,z (world mm)");
    sub->add_option("--repeat", a->repeat, "Render N times and report the mean ms/frame")
        ->check(CLI::Range(1, 10000));
    sub->callback([a, &ctx] { ctx.exitCode = runRender(*a, ctx); });
}

} // namespace vdbslab::cli
