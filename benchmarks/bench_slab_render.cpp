// Slab renderer against the exact reference along a fly-through of the phantom or an asset
// (docs/slab-renderer.md):
// a parameter sweep over runFlythroughBench (the library's bench, also `vdbslab bench`), printing
// its markdown table: ms/frame (median, p95), fps, speedup, error vs the reference (PSNR, SSIM),
// slabs visible / cast, cache hit rates, triangles.
//
//   bench_slab_render [--size 256] [--frames 300] [--res 512] [--warps plane,portal,mesh,mipmesh]
//                     [--caches host+texture] [--compositors cpu] [--tolerance 3]
//                     [--per-slab-direction 0|1] [--exact-layers 0,1] [--thickness d]
//                     [--blends 10] [--asset ASSET.vdb (instead of the phantom)]
#include <vdbslab/asset/Asset.h>
#include <vdbslab/bench/FlythroughBench.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include <openvdb/openvdb.h>

#include <chrono>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

using namespace vdbslab;

namespace {

std::vector<std::string> split(const std::string& s)
{
    std::vector<std::string> out;
    std::stringstream ss(s);
    for (std::string item; std::getline(ss, item, ',');)
        if (!item.empty()) out.push_back(item);
    return out;
}

} // namespace

int main(int argc, char** argv)
{
    int size = 256, frames = 300, res = 512, thickness = 0; // 0: the default (about 12 mm)
    double tolerance = 3.0;
    bool perSlab = false;
    std::string warps = "plane,portal,mesh,mipmesh", caches = "host+texture", compositors = "cpu,gl",
                exact = "0", blends = "", assetPath;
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
        else if (k == "--per-slab-direction")
            perSlab = v == "1";
        else if (k == "--exact-layers")
            exact = v;
        else if (k == "--blends")
            blends = v;
        else if (k == "--asset")
            assetPath = v;
        else {
            std::fprintf(stderr, "unknown option %s\n", k.c_str());
            return 2;
        }
    }
    openvdb::initialize();
    const auto t0 = std::chrono::steady_clock::now();
    Asset asset;
    if (assetPath.empty()) {
        PhantomOptions po;
        po.dims = openvdb::Coord(size);
        const Phantom ph = makePhantom(po);
        asset = buildAsset(ph.volume, segmentLumen(ph.volume));
    } else {
        asset = readAsset(assetPath);
    }
    const std::string source = assetPath.empty() ? "the phantom " + std::to_string(size) + "^3" : assetPath;
    SlabOptions so;
    so.thickness = thickness;
    auto sets = std::make_shared<const SlabSets>(buildSlabSets(*asset.lumen, so));
    const Centerline cl = computeCenterline(*asset.lumen);
    std::printf("%s, thickness %d, tolerance %.1f deg, %s directions, prepared in %.1f s\n\n", source.c_str(),
                sets->thickness, tolerance, perSlab ? "per-slab" : "view",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());

    BenchOptions o;
    o.frames = frames;
    o.width = o.height = res;
    o.configs.clear();
    for (const std::string& comp : split(compositors))
        for (const std::string& cache : split(caches))
            for (const std::string& warp : split(warps))
                for (const std::string& e : split(exact))
                    for (const std::string& b :
                         blends.empty() ? std::vector<std::string>{""} : split(blends)) {
                        BenchConfig c;
                        c.name = comp + " / " + cache + " / " + warp + " / exact " + e;
                        c.slab.warp = parseWarpMode(warp);
                        c.slab.cache = parseCacheMode(cache);
                        c.slab.compositor = parseCompositor(comp);
                        c.slab.toleranceDeg = tolerance;
                        c.slab.perSlabDirection = perSlab;
                        c.slab.exactLayers = std::stoi(e);
                        if (!b.empty()) { // else the renderer's default
                            c.name += " / blend " + b;
                            c.slab.switchBlendDegrees = std::stod(b);
                        }
                        o.configs.push_back(c);
                    }
    BenchReport rep = runFlythroughBench(asset, sets, cl.paths.at(0), o);
    rep.source = source;
    std::printf("%s", benchMarkdown(rep).c_str());
    return 0;
}
