// Slab renderer against the exact reference along a phantom fly-through (docs/slab-renderer.md):
// per configuration ms/frame (median, p95), fps, error vs the reference (PSNR, SSIM), slabs
// visible / rendered, triangles, fragments; the reference's own time in the same run.
//
//   bench_slab_render [--size 256] [--frames 60] [--res 512] [--warps plane,portal,mesh,mipmesh]
//                     [--caches none,host,host+texture] [--compositors cpu,gl] [--tolerance 3]
//                     [--view-direction 0|1] [--exact-layers 1] [--thickness 16] [--save DIR]
#include <vdbslab/asset/Asset.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/render/ImageMetrics.h>
#include <vdbslab/render/ReferenceRenderer.h>
#include <vdbslab/render/SlabRenderer.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

using namespace vdbslab;

namespace {

double now()
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::vector<std::string> split(const std::string& s)
{
    std::vector<std::string> out;
    std::stringstream ss(s);
    for (std::string item; std::getline(ss, item, ',');)
        if (!item.empty()) out.push_back(item);
    return out;
}

double quantile(std::vector<double> v, double q)
{
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, std::size_t(q * double(v.size() - 1) + 0.5))];
}

} // namespace

int main(int argc, char** argv)
{
    int size = 256, frames = 60, res = 512, thickness = 16;
    double tolerance = 3.0;
    bool viewDirection = false;
    int exactLayers = 1;
    std::string warps = "plane,portal,mesh,mipmesh", caches = "host+texture", compositors = "cpu", save;
    for (int i = 1; i + 1 < argc; i += 2) {
        const std::string k = argv[i], v = argv[i + 1];
        if (k == "--size")
            size = std::stoi(v);
        else if (k == "--frames")
            frames = std::stoi(v);
        else if (k == "--res")
            res = std::stoi(v);
        else if (k == "--warps")
            warps = v;
        else if (k == "--caches")
            caches = v;
        else if (k == "--compositors")
            compositors = v;
        else if (k == "--tolerance")
            tolerance = std::stod(v);
        else if (k == "--thickness")
            thickness = std::stoi(v);
        else if (k == "--save")
            save = v;
        else if (k == "--view-direction")
            viewDirection = v == "1";
        else if (k == "--exact-layers")
            exactLayers = std::stoi(v);
        else {
            std::fprintf(stderr, "unknown option %s\n", k.c_str());
            return 2;
        }
    }
    openvdb::initialize();
    double t = now();
    PhantomOptions po;
    po.dims = openvdb::Coord(size);
    const Phantom ph = makePhantom(po);
    const LumenSegmentation seg = segmentLumen(ph.volume);
    const Asset asset = buildAsset(ph.volume, seg);
    SlabOptions so;
    so.thickness = thickness;
    auto sets = std::make_shared<const SlabSets>(buildSlabSets(*asset.lumen, so));
    const Centerline cl = computeCenterline(*asset.lumen);
    const std::vector<CameraPathPoint> poses = resamplePath(cl.paths.at(0), frames);
    std::printf("phantom %d^3, %zu frames %dx%d, thickness %d, prepared in %.1f s\n", size, poses.size(), res,
                res, thickness, now() - t);

    std::vector<Camera> cams;
    for (const CameraPathPoint& p : poses)
        cams.push_back(Camera::lookAt(p.position, p.position + p.direction, p.up, 60.0, res, res));

    const TransferFunction tf = TransferFunction::preset("ctc");
    ReferenceRenderer ref(asset.density, tf);
    ref.skipStructure();
    std::vector<Image> refImages;
    std::vector<double> refMs;
    for (const Camera& c : cams) {
        const double t0 = now();
        refImages.push_back(ref.render(c));
        refMs.push_back(1e3 * (now() - t0));
    }
    const double refMedian = quantile(refMs, 0.5);
    std::printf("%-28s %8s %8s %7s %8s %8s %7s %7s %6s %6s %9s\n", "config", "med ms", "p95 ms", "fps",
                "PSNR med", "PSNR min", "SSIM md", "SSIM mn", "vis", "rend", "tris");
    std::printf("%-28s %8.1f %8.1f %7.1f %8s %8s %7s %7s\n", "reference (exact skipping)", refMedian,
                quantile(refMs, 0.95), 1e3 / refMedian, "-", "-", "-", "-");

    for (const std::string& comp : split(compositors)) {
        for (const std::string& cache : split(caches)) {
            for (const std::string& warp : split(warps)) {
                SlabRenderOptions o;
                o.warp = parseWarpMode(warp);
                o.cache = parseCacheMode(cache);
                o.compositor = parseCompositor(comp);
                o.toleranceDeg = tolerance;
                o.perSlabDirection = !viewDirection;
                o.exactLayers = exactLayers;
                std::unique_ptr<SlabRenderer> sr;
                try {
                    sr = std::make_unique<SlabRenderer>(asset.density, asset.lumen, sets, tf, o);
                } catch (const std::exception& e) {
                    std::printf("%s/%s/%s: %s\n", comp.c_str(), cache.c_str(), warp.c_str(), e.what());
                    continue;
                }
                std::vector<double> ms, psnr, ssim;
                double vis = 0, rend = 0, tris = 0, frags = 0;
                for (std::size_t f = 0; f < cams.size(); ++f) {
                    SlabFrameStats st;
                    const double t0 = now();
                    const Image img = sr->render(cams[f], &st);
                    ms.push_back(1e3 * (now() - t0));
                    const ImageError e = compareImages(img, refImages[f]);
                    psnr.push_back(e.psnrDb);
                    ssim.push_back(e.ssim);
                    vis += st.slabsVisible, rend += st.slabsRendered, tris += double(st.triangles);
                    frags += double(st.fragments);
                    if (!save.empty() && f == cams.size() / 2) {
                        writeImage(sideBySide({img, refImages[f]}),
                                   save + "/" + comp + "-" + cache + "-" + warp + ".png");
                    }
                }
                // Warm: frames after the first (the first fills the caches).
                std::vector<double> warm(ms.begin() + (ms.size() > 1 ? 1 : 0), ms.end());
                const double n = double(cams.size());
                const std::string name = comp + "/" + cache + "/" + warp;
                std::printf("%-28s %8.1f %8.1f %7.1f %8.2f %8.2f %7.3f %7.3f %6.1f %6.1f %9.0f  (first %.0f "
                            "ms, %.1f Mfrag)\n",
                            name.c_str(), quantile(warm, 0.5), quantile(warm, 0.95),
                            1e3 / quantile(warm, 0.5), quantile(psnr, 0.5), quantile(psnr, 0.0),
                            quantile(ssim, 0.5), quantile(ssim, 0.0), vis / n, rend / n, tris / n, ms[0],
                            frags / n * 1e-6);
                std::fflush(stdout);
            }
        }
    }
    return 0;
}
