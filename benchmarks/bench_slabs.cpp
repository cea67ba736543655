// Slab sets and portal culling figures (docs/slabs.md): build time per axis, visibility query
// time, culling tightness against the brute-force reference, memory, and a thickness sweep.
// --thickness 0 (the default): defaultSlabThickness of the phantom (16 voxels at 512^3).
//
//   bench_slabs [--size 512] [--thickness d] [--synthetic] [--sweep] [--queries 2000] [--wall-margin 2]
//
// --wall-margin: VisibilityOptions::wallMarginVoxels (-1: the paper's lumen-only culling).
//
// Default data: the built-in phantom (makePhantom + segmentLumen) at --size^3; --synthetic uses a
// colon-like swept tube instead (no CT simulation, quicker).
#include "../tests/unit/SlabShapes.h"

#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/slab/SlabSet.h>
#include <vdbslab/slab/Visibility.h>

#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>

using namespace vdbslab;

namespace {
double now()
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Data
{
    openvdb::BoolGrid::Ptr lumen;
    std::vector<openvdb::Vec3d> pathWorld;
    std::uint64_t volumeVoxels = 0;
};

std::vector<ViewFrustum> pathCameras(const Data& data, int n, std::uint32_t seed)
{
    std::vector<ViewFrustum> cams;
    std::mt19937 rng(seed);
    std::normal_distribution<double> g(0.0, 0.15);
    const auto& p = data.pathWorld;
    for (int i = 0; i < n && p.size() > 2; ++i) {
        const std::size_t k = std::size_t(i) * (p.size() - 2) / std::size_t(n);
        ViewFrustum c;
        c.eye = p[k];
        openvdb::Vec3d d = p[std::min(k + 3, p.size() - 1)] - p[k];
        d.normalize();
        const double gz = g(rng), gy = g(rng), gx = g(rng); // sequenced (z, y, x as GCC drew them)
        c.direction = d + openvdb::Vec3d(gx, gy, gz);
        c.up = openvdb::Vec3d(0, 0, 1);
        c.fovYDeg = 90;
        c.aspect = 1.0;
        cams.push_back(c);
    }
    return cams;
}

VisibilityOptions gVisibility; // --wall-margin

void visibilityFigures(const Data& data, const SlabSets& sets, int queries, int refQueries, bool print,
                       double* usPerQuery, double* tight, double* visVoxels)
{
    SlabVisibility vis(sets, *data.lumen, gVisibility);
    const auto cams = pathCameras(data, queries, 7);
    VisibleSet out;
    int axis = -1;
    std::uint64_t boxVox = 0, count = 0;
    const double t0 = now();
    for (const auto& c : cams) {
        axis = vis.chooseAxis(c, axis);
        vis.query(c, axis, out);
        for (std::uint32_t s : out.slabs) boxVox += sets[axis].slabs[s].box.volume();
        count += out.slabs.size();
    }
    const double us = cams.empty() ? 0.0 : 1e6 * (now() - t0) / double(cams.size());
    std::size_t culled = 0, ref = 0, misses = 0, fallback = 0;
    for (int i = 0; i < refQueries && !cams.empty(); ++i) {
        const auto& c = cams[std::size_t(i) * cams.size() / std::size_t(refQueries)];
        const int a = vis.chooseAxis(c);
        vis.query(c, a, out);
        fallback += out.eyeInLumen ? 0 : 1;
        const auto r = referenceVisibleSlabs(sets[a], *data.lumen, c, 32, 32);
        culled += out.slabs.size();
        ref += r.size();
        for (std::uint32_t s : r) misses += std::binary_search(out.slabs.begin(), out.slabs.end(), s) ? 0 : 1;
    }
    *usPerQuery = us;
    *tight = ref ? double(culled) / double(ref) : 0.0;
    *visVoxels = cams.empty() ? 0.0 : double(boxVox) / double(cams.size());
    if (print)
        std::printf("visibility: %.2f us/query over %zu path cameras (fov 90), %.1f visible slabs/query, "
                    "%.0f voxels in visible boxes/query\n"
                    "tightness: culled/reference = %.2f over %d cameras (32x32 reference rays), %zu misses, "
                    "%zu fallbacks (eye not in lumen)\n",
                    us, cams.size(), cams.empty() ? 0.0 : double(count) / double(cams.size()), *visVoxels,
                    *tight, refQueries, misses, fallback);
}
} // namespace

int main(int argc, char** argv)
{
    openvdb::initialize();
    int size = 512, thickness = 0, queries = 2000;
    bool synthetic = false, sweep = false;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--size") && i + 1 < argc)
            size = std::atoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--thickness") && i + 1 < argc)
            thickness = std::atoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--queries") && i + 1 < argc)
            queries = std::atoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--wall-margin") && i + 1 < argc)
            gVisibility.wallMarginVoxels = std::atof(argv[++i]);
        else if (!std::strcmp(argv[i], "--synthetic"))
            synthetic = true;
        else if (!std::strcmp(argv[i], "--sweep"))
            sweep = true;
        else {
            std::fprintf(stderr, "usage: bench_slabs [--size N] [--thickness d] [--queries n] [--synthetic] "
                                 "[--sweep] [--wall-margin m]\n");
            return 2;
        }
    }
    Data data;
    const double tData = now();
    if (synthetic) {
        auto shape = test::colonLike(size, size * 0.035);
        data.lumen = shape.lumen;
        for (const auto& p : shape.path) data.pathWorld.push_back(data.lumen->transform().indexToWorld(p));
        std::printf("data: synthetic colon-like tube %d^3, radius %.1f voxels", size, size * 0.035);
    } else {
        PhantomOptions po;
        po.dims = openvdb::Coord(size, size, size);
        const Phantom ph = makePhantom(po);
        const LumenSegmentation seg = segmentLumen(ph.volume);
        data.lumen = seg.lumen;
        data.pathWorld = ph.truth.centerlineWorld;
        std::printf("data: phantom %d^3 (makePhantom + segmentLumen)", size);
    }
    data.volumeVoxels = std::uint64_t(size) * std::uint64_t(size) * std::uint64_t(size);
    const std::uint64_t lumenVoxels = data.lumen->activeVoxelCount();
    std::printf(", %llu lumen voxels (%.2f %%), %zu leaves; made in %.1f s\n",
                (unsigned long long)lumenVoxels, 100.0 * double(lumenVoxels) / double(data.volumeVoxels),
                std::size_t(data.lumen->tree().leafCount()), now() - tData);

    SlabOptions o;
    o.thickness = thickness;
    for (int threads : {2, 1}) {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
        SlabSets best;
        best.buildSeconds = 1e30;
        for (int rep = 0; rep < 3; ++rep) {
            SlabSets s = buildSlabSets(*data.lumen, o);
            if (s.buildSeconds < best.buildSeconds) best = std::move(s);
        }
        std::printf(
            "build (d = %d, %d thread%s, best of 3): x %.3f s, y %.3f s, z %.3f s, all three %.3f s\n",
            best.thickness, threads, threads > 1 ? "s" : "", best[0].buildSeconds, best[1].buildSeconds,
            best[2].buildSeconds, best.buildSeconds);
        if (threads != 2) continue;
        std::size_t stored = 0;
        for (int a = 0; a < 3; ++a) {
            const SlabSet& s = best[a];
            stored += encodeSlabSet(s).size();
            std::printf("  %c: %4d layers %5zu slabs %5zu portals, boxes cover %.2f %% of the volume "
                        "(lumen is %.1f %% of the boxes)\n",
                        "xyz"[a], s.layerCount(), s.slabs.size(), s.portals.size(),
                        100.0 * double(s.boxVoxels()) / double(data.volumeVoxels),
                        100.0 * double(lumenVoxels) / double(std::max<std::uint64_t>(1, s.boxVoxels())));
        }
        std::printf("memory: %zu bytes in memory, %zu bytes stored in the asset (base64 zlib)\n",
                    best.memoryBytes(), stored);
        double us, tight, vv;
        visibilityFigures(data, best, queries, 100, true, &us, &tight, &vv);
    }
    if (sweep) {
        std::printf(
            "\nthickness sweep (2 threads): d, build s, slabs/portals per set (mean), covered %% of volume, "
            "us/query, visible slabs' box voxels/query, culled/reference\n");
        for (int d : {4, 8, 12, 16, 24, 32, 48, 64}) {
            SlabOptions od;
            od.thickness = d;
            const SlabSets s = buildSlabSets(*data.lumen, od);
            double us, tight, vv;
            visibilityFigures(data, s, std::min(queries, 500), 40, false, &us, &tight, &vv);
            double slabs = 0, portals = 0, cov = 0;
            for (int a = 0; a < 3; ++a)
                slabs += s[a].slabs.size() / 3.0, portals += s[a].portals.size() / 3.0,
                    cov += s[a].boxVoxels() / 3.0;
            std::printf("  d %2d  %.3f s  %7.0f / %7.0f  %6.2f %%  %6.2f us  %10.0f  %.2f\n", d,
                        s.buildSeconds, slabs, portals, 100.0 * cov / double(data.volumeVoxels), us, vv,
                        tight);
        }
    }
    return 0;
}
