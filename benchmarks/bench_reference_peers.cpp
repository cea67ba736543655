// Peer benchmark of the exact reference ray caster (issue 4): the same phantom, camera, image
// size and sample distance rendered by (a) vdbslab's ReferenceRenderer (skipping and exhaustive),
// (b) OpenVDB's vdb_render on the same .vdb, (c) VTK's vtkFixedPointVolumeRayCastMapper
// (benchmarks/vtk_peer.py under xvfb-run). One run; prints ms/frame and ratios, saves the images
// and a side-by-side strip. Never pass/fail on time.
//
//   bench_reference_peers ASSET [--res 512x512] [--step 0.5] [--frames 5] [--out DIR]
//                         [--eye x,y,z --lookat x,y,z] [--vtk-script benchmarks/vtk_peer.py]
//                         [--peers 0]   (ours only: for profiling)
#include <vdbslab/asset/Asset.h>
#include <vdbslab/bench/PeerRenderers.h>
#include <vdbslab/render/ReferenceRenderer.h>
#include <vdbslab/segment/Centerline.h>

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

using namespace vdbslab;
using openvdb::Vec3d;

namespace {

double nowMs()
{
    return 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// CPU time of the process (all threads, user + system): less sensitive to a loaded machine.
double cpuMs()
{
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return 1e3 * (double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
                  1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec));
}

Vec3d parseVec(const std::string& s)
{
    Vec3d v;
    if (std::sscanf(s.c_str(), "%lf,%lf,%lf", &v[0], &v[1], &v[2]) != 3)
        throw Error("bad vector '" + s + "'");
    return v;
}

std::string vecText(const Vec3d& v)
{
    std::ostringstream s;
    s.precision(10);
    s << v[0] << "," << v[1] << "," << v[2];
    return s.str();
}

/// Medians of two option sets rendered alternately frame by frame (the same load for both), and
/// whether every frame is the bits of `expected`.
struct Alternated
{
    double msA = 0, msB = 0;
    bool sameBits = true;
};

Alternated alternate(const ReferenceRenderer& renderer, const Camera& cam, const ReferenceRenderOptions& a,
                     const ReferenceRenderOptions& b, int frames, const Image& expected)
{
    std::vector<double> ta, tb;
    Alternated out;
    Image img;
    for (int f = 0; f < frames; ++f)
        for (int k = 0; k < 2; ++k) {
            const bool first = (f + k) % 2 == 0;
            const double t0 = nowMs();
            renderer.renderInto(cam, first ? a : b, img);
            (first ? ta : tb).push_back(nowMs() - t0);
            out.sameBits = out.sameBits && img.rgba == expected.rgba && img.depth == expected.depth;
        }
    std::sort(ta.begin(), ta.end());
    std::sort(tb.begin(), tb.end());
    out.msA = ta[ta.size() / 2], out.msB = tb[tb.size() / 2];
    return out;
}

/// Beams on and off alternated frame by frame over `frames` cameras spread along the stored
/// centerline (docs/reference-renderer.md, "Beams"): ms per frame, leaps and cell tests per ray,
/// and whether every frame is the same bits.
void beamPath(const Asset& asset, int frames, int width, int height, double step, double fov)
{
    const auto cl = loadCenterline(asset);
    if (!cl || cl->paths.empty()) throw Error("--beam-path needs a centerline in the asset");
    const auto& path = cl->paths[0];
    if (path.size() < 12) throw Error("--beam-path: the centerline is too short");
    const ReferenceRenderer renderer(asset.density, TransferFunction::preset("ctc"));
    renderer.skipStructure();
    double ms[2] = {0, 0};
    ReferenceRenderStats sum[2];
    int differing = 0;
    for (int f = 0; f < frames; ++f) {
        const auto& p = path[5 + (path.size() - 11) * std::size_t(f) / std::size_t(std::max(1, frames - 1))];
        const Camera cam = Camera::lookAt(p.position, p.position + p.direction, p.up, fov, width, height);
        Image img[2];
        for (int k = 0; k < 2; ++k) {
            const int beams = (f + k) % 2 == 0 ? 1 : 0; // alternate which goes first
            ReferenceRenderOptions o;
            o.stepVoxels = step;
            o.beamSkipping = beams == 1;
            ReferenceRenderStats st;
            const double t0 = nowMs();
            img[beams] = renderer.render(cam, o, &st);
            ms[beams] += nowMs() - t0;
            sum[beams] += st;
        }
        if (img[0].rgba != img[1].rgba || img[0].depth != img[1].depth) ++differing;
    }
    for (int beams : {0, 1}) {
        const double rays = double(std::max<std::uint64_t>(sum[beams].rays, 1));
        std::printf(
            "  beams %-3s: %.1f ms/frame mean over %d path frames; per ray %.2f leaps, %.2f cell tests, "
            "%.2f samples\n",
            beams ? "on" : "off", ms[beams] / frames, frames, double(sum[beams].leaps) / rays,
            double(sum[beams].cellTests) / rays, double(sum[beams].samples) / rays);
    }
    std::printf("  speed-up %.2fx; frames whose bits differ: %d\n", ms[0] / ms[1], differing);
}

} // namespace

int main(int argc, char** argv)
try {
    openvdb::initialize();
    if (argc < 2) {
        std::cerr << "usage: bench_reference_peers ASSET [--res WxH] [--step S] [--frames N] [--out DIR] "
                     "[--eye x,y,z --lookat x,y,z] [--vtk-script PATH] [--beam-path N]\n";
        return 2;
    }
    const std::string assetPath = argv[1];
    int width = 512, height = 512, frames = 5, beamFrames = 0;
    double step = 0.5, fov = 60.0;
    bool peers = true;
    std::string outDir = "bench-reference-out", eyeText, lookText, vtkScript; // "": findVtkPeerScript()
    for (int i = 2; i + 1 < argc; i += 2) {
        const std::string k = argv[i], v = argv[i + 1];
        if (k == "--res")
            std::sscanf(v.c_str(), "%dx%d", &width, &height);
        else if (k == "--step")
            step = std::stod(v);
        else if (k == "--frames")
            frames = std::stoi(v);
        else if (k == "--out")
            outDir = v;
        else if (k == "--eye")
            eyeText = v;
        else if (k == "--lookat")
            lookText = v;
        else if (k == "--vtk-script")
            vtkScript = v;
        else if (k == "--fov")
            fov = std::stod(v);
        else if (k == "--peers")
            peers = std::stoi(v) != 0;
        else if (k == "--beam-path")
            beamFrames = std::stoi(v);
        else
            throw Error("unknown option " + k);
    }
    std::filesystem::create_directories(outDir);
    const Asset asset = readAsset(assetPath);
    if (beamFrames > 0) {
        beamPath(asset, beamFrames, width, height, step, fov);
        return 0;
    }

    // Camera: given, or a quarter of the way along the stored centerline (inside the colon).
    Vec3d eye, look, up(0, 0, 1);
    if (!eyeText.empty()) {
        eye = parseVec(eyeText), look = parseVec(lookText);
    } else {
        const auto cl = loadCenterline(asset);
        if (!cl || cl->paths.empty()) throw Error("no centerline in the asset: give --eye and --lookat");
        const auto& p = cl->paths[0][cl->paths[0].size() / 4];
        eye = p.position, look = p.position + 20.0 * p.direction, up = p.up;
    }
    Camera cam = Camera::lookAt(eye, look, up, fov, width, height);
    cam.validate();
    const ShadingParameters shading;
    const TransferFunction tf = TransferFunction::preset("ctc");
    const ReferenceRenderer renderer(asset.density, tf, shading);

    // (a) ours, skipping (structure built once, timed apart) and exhaustive.
    double t0 = nowMs();
    renderer.skipStructure();
    const double buildMs = nowMs() - t0;
    ReferenceRenderOptions opt;
    opt.stepVoxels = step;
    ReferenceRenderStats stats;
    Image ours = renderer.render(cam, opt, &stats); // warm-up
    std::vector<double> times;
    const double cpu0 = cpuMs();
    for (int f = 0; f < frames; ++f) {
        t0 = nowMs();
        renderer.renderInto(cam, opt, ours); // a viewer's reused frame buffer
        times.push_back(nowMs() - t0);
    }
    const double oursCpuMs = (cpuMs() - cpu0) / frames;
    std::sort(times.begin(), times.end());
    const double oursMs = times[times.size() / 2]; // median
    // The packets' beams (ReferenceRenderOptions::beamSkipping) against rays alone, and the march
    // built for this CPU (cpuDispatch) against the baseline build, each pair alternated frame by
    // frame so that both see the same load.
    ReferenceRenderOptions rayOpt = opt, baselineOpt = opt;
    rayOpt.beamSkipping = false;
    baselineOpt.cpuDispatch = false;
    const Alternated beams = alternate(renderer, cam, opt, rayOpt, frames, ours);
    std::printf("  beams: median %.1f ms with, %.1f ms without (%.2fx), %s\n", beams.msA, beams.msB,
                beams.msB / beams.msA, beams.sameBits ? "the same bits" : "IMAGES DIFFER");
    const Alternated march = alternate(renderer, cam, opt, baselineOpt, frames, ours);
    std::printf("  march: %s, median %.1f ms; the baseline build %.1f ms (%.2fx), %s\n",
                ReferenceRenderer::marchInstructionSet(), march.msA, march.msB, march.msB / march.msA,
                march.sameBits ? "the same bits" : "IMAGES DIFFER");
    const double rays = double(std::max<std::uint64_t>(stats.rays, 1));
    std::printf("  ours: median %.1f ms, best %.1f ms of %d, cpu %.1f ms/frame (all threads); per ray %.2f "
                "samples, %.2f shaded, %.2f leaps, %.2f cell tests; "
                "structure %.1f MiB, %.3f of bricks occupied\n",
                oursMs, times.front(), frames, oursCpuMs, double(stats.samples) / rays,
                double(stats.shadedSamples) / rays, double(stats.leaps) / rays,
                double(stats.cellTests) / rays, double(renderer.accelerationBytes()) / (1 << 20),
                renderer.occupiedBrickFraction());
    std::fflush(stdout);
    if (!peers) return 0;
    ReferenceRenderOptions exOpt = opt;
    exOpt.exhaustive = true;
    const int exFrames = std::min(frames, 2); // slow: the tree path for every sample
    t0 = nowMs();
    Image exhaustive;
    for (int f = 0; f < exFrames; ++f) exhaustive = renderer.render(cam, exOpt);
    const double exMs = (nowMs() - t0) / exFrames;
    const float diff = maxRgbaDifference(ours, exhaustive);
    writeImage(ours, outDir + "/ours.png");
    writeImage(ours, outDir + "/ours.exr");

    // (b) vdb_render on the same .vdb (its own emission/scattering model; timing peer only) and
    // (c) VTK's CPU mapper (benchmarks/vtk_peer.py under xvfb-run), same camera, size and step.
    PeerSettings ps;
    ps.stepVoxels = step;
    ps.workDir = outDir;
    ps.vtkScript = vtkScript;
    const PeerTiming vr = timeVdbRender(assetPath, std::vector<Camera>(std::size_t(frames), cam), ps);
    const PeerTiming vt = timeVtk(asset, tf, shading, std::vector<Camera>(std::size_t(frames), cam), ps);
    const double vrMs = vr.ran ? vr.medianMs : -1.0, vtkMs = vt.ran ? vt.medianMs : -1.0,
                 vtkCpuMs = vt.ran ? vt.cpuMsPerFrame : -1.0;
    for (const PeerTiming* p : {&vr, &vt})
        if (!p->ran) std::cerr << p->name << ": " << p->note << "\n";

    // Side-by-side strip: ours | vdb_render | VTK (whichever exist).
    std::vector<Image> strip{ours};
    for (const char* name : {"/vdb_render.png", "/vtk.png"})
        if (std::filesystem::exists(outDir + name)) strip.push_back(readImage(outDir + name));
    writeImage(sideBySide(strip), outDir + "/side_by_side.png");

    std::printf("reference renderer peers: %s, %dx%d, step %.3g voxel (%.3g mm), ctc, %d frames each\n",
                assetPath.c_str(), width, height, step, step * renderer.voxelSizeMm(), frames);
    std::printf("  camera eye %s lookat %s up %s fov %g\n", vecText(eye).c_str(), vecText(look).c_str(),
                vecText(up).c_str(), fov);
    std::printf("  %-44s %10.1f ms/frame  (cpu %.1f ms/frame; skip structure %.1f ms, once)\n",
                "vdbslab reference (exact skipping)", oursMs, oursCpuMs, buildMs);
    std::printf("  %-44s %10.1f ms/frame  (max |skip - exhaustive| = %g)\n", "vdbslab reference --exhaustive",
                exMs, diff);
    std::printf("  %-44s %10.1f ms/frame  (its own ray-tracing time, median)\n", "vdb_render (OpenVDB 10)",
                vrMs);
    std::printf("  %-44s %10.1f ms/frame  (cpu %.1f ms/frame, all threads)\n",
                "VTK vtkFixedPointVolumeRayCastMapper", vtkMs, vtkCpuMs);
    if (vrMs > 0) std::printf("  speed-up vs vdb_render: %.2fx\n", vrMs / oursMs);
    if (vtkMs > 0) std::printf("  speed-up vs VTK:        %.2fx\n", vtkMs / oursMs);
    if (vtkCpuMs > 0) std::printf("  cpu-time ratio VTK / ours: %.2fx\n", vtkCpuMs / oursCpuMs);
    std::printf("  speed-up of skipping vs exhaustive: %.2fx\n", exMs / oursMs);
    std::printf("  images: %s/{ours,vdb_render,vtk,side_by_side}.png\n", outDir.c_str());
    return 0;
} catch (const std::exception& e) {
    std::cerr << "bench_reference_peers: " << e.what() << "\n";
    return 1;
}
