// The fly-through benchmark: figures are computed against the reference frame by frame (the
// reference itself and a slab renderer casting every layer exactly are identical to it), and the
// reports carry every configuration.
#include "TestSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/bench/FlythroughBench.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/render/FrameMemory.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <unistd.h>

using namespace vdbslab;

namespace {

/// A phantom of n^3 voxels as an asset, its slab sets (thickness 16, which these tests were
/// written for; the default at these coarse spacings would be 2) and centerline.
struct BenchScene
{
    Asset asset;
    std::shared_ptr<const SlabSets> sets;
    Centerline cl;
    explicit BenchScene(int n)
    {
        openvdb::initialize();
        PhantomOptions po;
        po.dims = openvdb::Coord(n);
        const Phantom ph = makePhantom(po);
        asset = buildAsset(ph.volume, segmentLumen(ph.volume));
        SlabOptions so;
        so.thickness = 16;
        sets = std::make_shared<const SlabSets>(buildSlabSets(*asset.lumen, so));
        cl = computeCenterline(*asset.lumen);
    }
};

/// A short 32 x 32 run whose only row so far is the plain slab mesh on the CPU compositor.
BenchOptions plainMeshRun(int frames)
{
    BenchOptions o;
    o.frames = frames;
    o.width = o.height = 32;
    o.configs.clear();
    BenchConfig b;
    b.name = "mesh";
    b.slab.compositor = CompositorKind::Cpu;
    o.configs.push_back(b);
    return o;
}

} // namespace

TEST(FlythroughBench, MeasuresEveryConfigurationAgainstTheReference)
{
    const BenchScene sc(64);
    const Asset& asset = sc.asset;
    const auto& sets = sc.sets;
    const Centerline& cl = sc.cl;

    BenchOptions o;
    o.frames = 4;
    o.width = o.height = 48;
    o.configs.clear();
    BenchConfig ex;
    ex.name = "reference exhaustive";
    ex.reference = ex.exhaustive = true;
    o.configs.push_back(ex);
    BenchConfig exact;
    exact.name = "slab, every layer exact";
    exact.slab.compositor = CompositorKind::Cpu;
    exact.slab.exactLayers = 1000;
    o.configs.push_back(exact);
    BenchConfig mesh;
    mesh.name = "slab mesh";
    mesh.slab.compositor = CompositorKind::Cpu;
    mesh.slab.exactLayers = 0;
    o.configs.push_back(mesh);
    std::size_t calls = 0;
    o.progress = [&](std::size_t, std::size_t) { ++calls; };

    const BenchReport rep = runFlythroughBench(asset, sets, cl.paths.at(0), o);
    EXPECT_EQ(calls, 4u * 4u); // reference + three configurations, four frames
    EXPECT_EQ(rep.preset, "ctc");
    EXPECT_NE(benchMarkdown(rep).find("preset ctc"), std::string::npos);
    ASSERT_EQ(rep.results.size(), 3u);
    EXPECT_TRUE(std::isinf(rep.results[0].psnrWorst)) << "exhaustive must equal skipping bit for bit";
    EXPECT_TRUE(std::isinf(rep.results[1].psnrWorst)) << "exact layers reproduce the reference";
    EXPECT_TRUE(std::isfinite(rep.results[2].psnrMedian));
    // Temporal stability: frames identical to the reference change exactly as it does.
    ASSERT_EQ(rep.referenceChange.size(), 4u);
    EXPECT_GT(rep.referenceChange[1], 0.0) << "the camera moves";
    for (std::size_t i : {0, 1}) {
        EXPECT_EQ(rep.results[i].popWorst, 0.0) << rep.results[i].name;
        EXPECT_EQ(rep.results[i].change, rep.referenceChange) << rep.results[i].name;
    }
    EXPECT_EQ(rep.results[0].planeCrossings + rep.results[0].setSwitches, 0) << "the reference has no slabs";
    EXPECT_EQ(rep.results[0].raysPerPixel, 1.0) << "one ray per pixel at pitch 1";
    EXPECT_EQ(rep.results[2].raysPerPixel, 0.0) << "slab rows do not count rays";
    EXPECT_GT(rep.results[2].slabsVisible, 0.0);
    EXPECT_GT(rep.referenceMedianMs, 0.0);
    for (const BenchResult& r : rep.results) {
        EXPECT_EQ(r.ms.size(), 4u);
        EXPECT_GT(r.medianMs, 0.0);
        // The per-frame events add up to the counts, and only slab rows cast slab images.
        ASSERT_EQ(r.events.size(), 4u);
        ASSERT_EQ(r.slabsCast.size(), 4u);
        EXPECT_EQ(std::count(r.events.begin(), r.events.end(), 1), r.planeCrossings) << r.name;
        EXPECT_EQ(std::count(r.events.begin(), r.events.end(), 2), r.setSwitches) << r.name;
    }
    EXPECT_EQ(rep.results[0].slabsCast, std::vector<std::uint32_t>(4, 0u));
    // The ordinary frames' percentiles: of the excess over the frames with no event, recomputed here.
    for (const BenchResult& r : rep.results) {
        std::vector<double> ordinary;
        for (std::size_t f = 1; f < r.change.size(); ++f)
            if (r.events[f] == 0) ordinary.push_back(255.0 * (r.change[f] - rep.referenceChange[f]));
        std::sort(ordinary.begin(), ordinary.end());
        const double top = ordinary.empty() ? 0.0 : ordinary.back();
        EXPECT_LE(r.popOrdinaryP95, r.popOrdinaryP99) << r.name;
        EXPECT_EQ(r.popOrdinaryP99, top) << r.name << ": with 3 steps the 99th percentile is the largest";
        EXPECT_LE(r.popOrdinaryP99, r.popWorst) << r.name;
    }
    EXPECT_EQ(rep.results[0].popOrdinaryP99, 0.0) << "the exhaustive reference has no excess";
    EXPECT_GT(rep.results[2].slabsCast[0], 0u) << "the first frame casts every slab it sees";
    const std::string csv = benchCsv(rep), json = benchJson(rep), md = benchMarkdown(rep);
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 4);
    for (const BenchResult& r : rep.results) {
        EXPECT_NE(csv.find(r.name), std::string::npos);
        EXPECT_NE(json.find(r.name), std::string::npos);
        EXPECT_NE(md.find(r.name), std::string::npos);
    }
    EXPECT_NE(md.find("Temporal stability"), std::string::npos);
    // Memory per configuration: the reference rows hold the shared skip structure, a slab
    // configuration its caster's structure plus its cached slab images.
    EXPECT_GT(rep.results[0].heldBytesPeak, 0u);
    EXPECT_GT(rep.results[2].heldBytesPeak, rep.results[0].heldBytesPeak) << "the host cache holds images";
    for (const BenchResult& r : rep.results) EXPECT_LE(r.peakTransientBytes, rep.peakRssBytes) << r.name;
    EXPECT_GT(rep.peakRssBytes, 0u);
    EXPECT_NE(md.find("held MiB"), std::string::npos);
    EXPECT_NE(csv.find(",held_bytes_peak,peak_transient_bytes,rays_per_pixel,prefetched_per_frame,"
                       "prefetch_hit_share,disk_hits_per_frame,pop_ordinary_p95,pop_ordinary_p99,"
                       "pop_crossing_local_median,pop_crossing_local_worst,pop_switch_local_median,"
                       "pop_switch_local_worst\n"),
              std::string::npos)
        << "CSV header names";
    EXPECT_EQ(json.find("inf"), std::string::npos) << "JSON numbers must be finite (null for infinite PSNR)";
}

TEST(FlythroughBench, SweepsOwnTheirSlabSets)
{
    const BenchScene sc(48);
    const Asset& asset = sc.asset;
    const auto& sets = sc.sets; // thickness 16
    const Centerline& cl = sc.cl;
    BenchOptions o;
    o.frames = 3;
    o.width = o.height = 32;
    o.configs.clear();
    for (int d : {0, 8, 32}) { // every layer exact: equal to the reference whatever the thickness
        BenchConfig b;
        b.name = "exact, thickness " + std::to_string(d);
        b.thickness = d;
        b.slab.compositor = CompositorKind::Cpu;
        b.slab.exactLayers = 1 << 20;
        o.configs.push_back(b);
        b.name = "mesh, thickness " + std::to_string(d);
        b.slab.exactLayers = 0;
        o.configs.push_back(b);
    }
    const BenchReport rep = runFlythroughBench(asset, sets, cl.paths.at(0), o);
    ASSERT_EQ(rep.results.size(), 6u);
    for (std::size_t i = 0; i < 6; i += 2)
        EXPECT_TRUE(std::isinf(rep.results[i].psnrWorst)) << rep.results[i].name;
    // Thinner slabs: more slabs visible along the same path (measured 16: 1.33, 8: more).
    EXPECT_GT(rep.results[3].slabsVisible, rep.results[1].slabsVisible);
    o.configs[0].thickness = -1;
    EXPECT_THROW(runFlythroughBench(asset, sets, cl.paths.at(0), o), Error);

    // A thickness given as a length is resolved with the asset's spacing and named with it.
    o.configs.resize(1);
    o.configs[0].thickness = 0;
    o.configs[0].thicknessMm = 40.0;
    const int d = slabThicknessForLength(40.0, asset.lumen->voxelSize());
    const BenchReport mm = runFlythroughBench(asset, sets, cl.paths.at(0), o);
    ASSERT_EQ(mm.results.size(), 1u);
    EXPECT_EQ(mm.results[0].name, o.configs[0].name + " (" + std::to_string(d) + " voxels)");
    EXPECT_TRUE(std::isinf(mm.results[0].psnrWorst)); // every layer exact
    o.configs[0].thicknessMm = NAN;
    EXPECT_THROW(runFlythroughBench(asset, sets, cl.paths.at(0), o), Error);
}

TEST(FlythroughBench, PrefetchRowsRenderTheSameFramesFromTheCache)
{
    const BenchScene sc(48);
    BenchOptions o = plainMeshRun(6);
    BenchConfig b = o.configs[0];
    b.name = "mesh, prefetch";
    b.prefetchFrames = 2;
    b.prefetchBudget = 100;
    o.configs.push_back(b);
    const BenchReport rep = runFlythroughBench(sc.asset, sc.sets, sc.cl.paths.at(0), o);
    ASSERT_EQ(rep.results.size(), 2u);
    const BenchResult &plain = rep.results[0], &ahead = rep.results[1];
    for (std::size_t f = 0; f < plain.errors.size(); ++f)
        EXPECT_EQ(plain.errors[f].psnrDb, ahead.errors[f].psnrDb) << "frame " << f << ": the same image";
    EXPECT_EQ(plain.prefetchedPerFrame, 0.0);
    EXPECT_GT(ahead.prefetchedPerFrame, 0.0);
    EXPECT_GT(ahead.prefetchHitShare, 0.0);
    EXPECT_LT(ahead.slabsRendered, plain.slabsRendered) << "the frames find what was cast ahead";
    EXPECT_GT(ahead.hostHitRate, plain.hostHitRate);
    EXPECT_NE(benchMarkdown(rep).find(" ahead |"), std::string::npos);
}

TEST(FlythroughBench, DiskRowsReadWhatTheRowBeforeWrote)
{
    const BenchScene sc(48);
    BenchOptions o;
    o.frames = 4;
    o.width = o.height = 32;
    o.configs = benchSweep("disk");
    for (BenchConfig& c : o.configs) c.slab.compositor = CompositorKind::Cpu;
    const BenchReport rep = runFlythroughBench(sc.asset, sc.sets, sc.cl.paths.at(0), o);
    ASSERT_EQ(rep.results.size(), 2u);
    const BenchResult &filling = rep.results[0], &filled = rep.results[1];
    EXPECT_GT(filling.slabsRendered, 0.0);
    EXPECT_EQ(filling.diskHitsPerFrame, 0.0);
    EXPECT_EQ(filled.slabsRendered, 0.0) << "every image was on disk";
    EXPECT_GT(filled.diskHitsPerFrame, 0.0);
    for (std::size_t f = 0; f < filling.errors.size(); ++f)
        EXPECT_EQ(filling.errors[f].psnrDb, filled.errors[f].psnrDb) << "frame " << f;
    EXPECT_FALSE(std::filesystem::exists(std::filesystem::temp_directory_path() /
                                         ("vdbslab-bench-" + std::to_string(::getpid()) + "-1")))
        << "the bench removes its database";
}

TEST(FlythroughBench, PassesGiveTheRowsTheirOneRunFigures)
{
    // Rows beyond the memory budget run in later passes along the path; each row's frames, and
    // so its errors and temporal figures, are those of the run with every row side by side.
    const BenchScene sc(48);
    BenchOptions o = plainMeshRun(5);
    for (const BenchConfig& d : benchSweep("disk")) o.configs.push_back(d); // a reader after its writer
    BenchConfig ref;
    ref.name = "reference, 1 ray per 2x2 px";
    ref.reference = true;
    ref.pixelPitch = 2;
    o.configs.insert(o.configs.begin() + 1, ref);
    for (BenchConfig& c : o.configs) c.slab.compositor = CompositorKind::Cpu;
    o.memoryBudgetBytes = std::uint64_t(1) << 40;
    const BenchReport one = runFlythroughBench(sc.asset, sc.sets, sc.cl.paths.at(0), o);
    o.memoryBudgetBytes = 1; // every slab row alone
    const BenchReport many = runFlythroughBench(sc.asset, sc.sets, sc.cl.paths.at(0), o);
    ASSERT_EQ(one.passReferenceMedianMs.size(), 1u);
    ASSERT_EQ(many.passReferenceMedianMs.size(), 3u); // mesh with the reference row, writer, reader
    EXPECT_EQ(many.referenceChange, one.referenceChange);
    ASSERT_EQ(many.results.size(), one.results.size());
    const int passes[] = {0, 0, 1, 2};
    for (std::size_t c = 0; c < one.results.size(); ++c) {
        const BenchResult &a = one.results[c], &b = many.results[c];
        EXPECT_EQ(a.pass, 0);
        EXPECT_EQ(b.pass, passes[c]) << b.name;
        ASSERT_EQ(a.errors.size(), b.errors.size());
        for (std::size_t f = 0; f < a.errors.size(); ++f) {
            EXPECT_EQ(a.errors[f].psnrDb, b.errors[f].psnrDb) << b.name << " frame " << f;
            EXPECT_EQ(a.errors[f].maxAbs, b.errors[f].maxAbs) << b.name << " frame " << f;
        }
        EXPECT_EQ(a.change, b.change) << b.name;
        EXPECT_EQ(a.events, b.events) << b.name;
        EXPECT_EQ(a.slabsCast, b.slabsCast) << b.name;
        EXPECT_GT(b.speedup, 0.0);
    }
    EXPECT_EQ(many.results[3].slabsRendered, 0.0) << "the reader found every image its writer cast";
    EXPECT_NE(benchMarkdown(many).find("passes along the path"), std::string::npos);
    EXPECT_EQ(benchMarkdown(one).find("passes along the path"), std::string::npos);
    o.configs.clear(); // no rows: the reference alone, in one pass
    const BenchReport none = runFlythroughBench(sc.asset, sc.sets, sc.cl.paths.at(0), o);
    EXPECT_TRUE(none.results.empty());
    EXPECT_EQ(none.passReferenceMedianMs.size(), 1u);
    EXPECT_GT(none.referenceMedianMs, 0.0);
    EXPECT_EQ(none.referenceChange, one.referenceChange);
}

TEST(FlythroughBench, WarmRowsTimeASecondFlightFromTheCaches)
{
    const BenchScene sc(48);
    BenchOptions o = plainMeshRun(6);
    for (const BenchConfig& w : benchSweep("warm")) o.configs.push_back(w);
    ASSERT_EQ(o.configs.size(), 6u);
    const SlabRenderOptions defaults;
    for (std::size_t k = 1; k < 4; ++k) { // the renderer's defaults
        EXPECT_EQ(o.configs[k].slab.deferredShading, defaults.deferredShading);
        EXPECT_EQ(o.configs[k].slab.holeFillAlpha, defaults.holeFillAlpha);
        EXPECT_EQ(o.configs[k].slab.switchBlendDegrees, defaults.switchBlendDegrees);
    }
    EXPECT_EQ(o.configs[1].slab.compositor, CompositorKind::Cpu);
    EXPECT_EQ(o.configs[2].slab.compositor, CompositorKind::Gl);
    EXPECT_EQ(o.configs[3].slab.compositor, CompositorKind::Cpu);
    EXPECT_EQ(o.configs[3].slab.meshPlanarToleranceVoxels, 0.0);
    for (std::size_t k = 4; k < 6; ++k) { // the paper's method
        EXPECT_FALSE(o.configs[k].slab.deferredShading);
        EXPECT_EQ(o.configs[k].slab.holeFillAlpha, 0.0f);
        EXPECT_EQ(o.configs[k].slab.switchBlendDegrees, 0.0);
    }
    EXPECT_EQ(o.configs[4].slab.compositor, CompositorKind::Cpu);
    EXPECT_EQ(o.configs[5].slab.compositor, CompositorKind::Gl);
    const BenchReport rep = runFlythroughBench(sc.asset, sc.sets, sc.cl.paths.at(0), o);
    ASSERT_EQ(rep.results.size(), 6u);
    const BenchResult &cold = rep.results[0], &warm = rep.results[1], &gl = rep.results[2],
                      &regular = rep.results[3], &paper = rep.results[4], &glPaper = rep.results[5];
    EXPECT_EQ(paper.slabsRendered, 0.0);
    EXPECT_EQ(paper.compositor, "cpu");
    EXPECT_GT(warm.psnrMedian, paper.psnrMedian) << "lit per fragment, holes cast: closer to the reference";
    EXPECT_GE(warm.psnrWorst, paper.psnrWorst);
    EXPECT_EQ(glPaper.slabsRendered, 0.0);
    EXPECT_GT(gl.psnrMedian, glPaper.psnrMedian);
    EXPECT_GT(cold.slabsRendered, 0.0);
    EXPECT_EQ(warm.slabsRendered, 0.0) << "the first flight cast every image the second needs";
    EXPECT_EQ(warm.hostHitRate, 1.0);
    // The same images as the cold row: the caches change the time, not the frame.
    for (std::size_t f = 0; f < cold.errors.size(); ++f)
        EXPECT_EQ(cold.errors[f].psnrDb, warm.errors[f].psnrDb) << "frame " << f;
    // The GL row runs GL where a context opens, else says that it ran the CPU path.
    if (gl.compositor.find("gl") == std::string::npos) {
        EXPECT_NE(gl.name.find("no GL here"), std::string::npos) << gl.name;
    }
    EXPECT_EQ(gl.slabsRendered, 0.0);
    EXPECT_EQ(regular.slabsRendered, 0.0);
    EXPECT_GT(regular.triangles, warm.triangles) << "merged planar blocks draw fewer triangles";
}

TEST(FlythroughBench, SweepFamilies)
{
    const std::vector<BenchConfig> all = benchSweep("all");
    std::set<std::string> names;
    for (const BenchConfig& c : all) EXPECT_TRUE(names.insert(c.name).second) << "twice: " << c.name;
    EXPECT_EQ(benchSweep("default").size(), defaultBenchConfigs().size());
    const std::vector<BenchConfig> t = benchSweep(" thickness , tolerance");
    ASSERT_EQ(t.size(), 6u);
    EXPECT_EQ(t[0].thicknessMm, 6.0);
    EXPECT_EQ(t[1].thicknessMm, kDefaultSlabThicknessMm);
    EXPECT_EQ(t[2].thicknessMm, 24.0);
    EXPECT_EQ(t[5].slab.toleranceDeg, 10.0);
    std::size_t steps = 0;
    for (const BenchConfig& c : benchSweep("step")) steps += c.stepVoxels == 0.25 ? 1 : 0;
    EXPECT_EQ(steps, 2u); // the reference and the slab renderer
    const std::vector<BenchConfig> grid = benchSweep("grid");
    ASSERT_EQ(grid.size(), 5u);
    EXPECT_EQ(grid[2].slab.meshGridPixels, 1);
    for (int k = 0; k < 3; ++k)
        EXPECT_EQ(grid[k].slab.meshPlanarToleranceVoxels, 0.0) << "the paper's regular grids";
    EXPECT_EQ(grid[3].slab.meshPlanarToleranceVoxels, SlabRenderOptions().meshPlanarToleranceVoxels);
    const std::vector<BenchConfig> pre = benchSweep("prefetch");
    ASSERT_EQ(pre.size(), 2u);
    EXPECT_EQ(pre[0].prefetchFrames, 8);
    EXPECT_EQ(pre[1].prefetchBudget, 4);
    const std::vector<BenchConfig> disk = benchSweep("disk");
    ASSERT_EQ(disk.size(), 2u);
    EXPECT_FALSE(disk[0].diskCache.empty());
    EXPECT_EQ(disk[0].diskCache, disk[1].diskCache) << "the second row reads the first row's database";
    const std::vector<BenchConfig> near = benchSweep("near");
    ASSERT_EQ(near.size(), 8u);
    EXPECT_EQ(near[0].slab.nearFieldMm, SlabRenderOptions{}.nearFieldMm) << "the defaults' row";
    EXPECT_EQ(near[1].slab.nearFieldMm, 0.0);
    EXPECT_EQ(near[4].slab.nearFieldMm, 40.0);
    EXPECT_EQ(near[6].slab.nearFieldPixelPitch, 2);
    EXPECT_EQ(benchSweep("default,near").size(), defaultBenchConfigs().size() + 7)
        << "the defaults' row once";
    const std::vector<BenchConfig> shading = benchSweep("shading");
    EXPECT_EQ(shading.back().slab.nearFieldMm, SlabRenderOptions{}.nearFieldMm)
        << "the last row: the defaults";
    EXPECT_EQ(shading.front().slab.nearFieldMm, 0.0) << "the first: the paper's method";
    EXPECT_GT(all.size(), defaultBenchConfigs().size() + 10);
    EXPECT_THROW(benchSweep("thickness,warp"), Error);
    EXPECT_THROW(benchSweep(" , "), Error);
}

TEST(FlythroughBench, FrameCountsFollowEachRowsSettings)
{
    // Per pixel: 40 for a reference row, 84 for a slab row without a near field, 20 more with exact
    // layers (no near field then), 6 more with a fade, 1, 2 or 5 with a near field at pitch 8 (the
    // default), 4 or 2 (FrameMemory.h); the reference's own frames 128.
    const int w = 100, h = 10;
    const std::vector<BenchConfig> rows = benchSweep("default,switch,near");
    std::uint64_t sum = 0, most = 0;
    for (const BenchConfig& c : rows) {
        const std::uint64_t perPixel = benchRowFrameBytes(c, w, h) / 1000;
        const std::uint64_t expected = c.reference ? 40
                                                   : 84 + (c.slab.exactLayers > 0 ? 20 : 0) +
                                                         (c.slab.switchFadeFrames > 0 ? 6 : 0) +
                                                         (c.slab.nearFieldMm > 0.0 && c.slab.exactLayers == 0
                                                              ? (c.slab.nearFieldPixelPitch == 4   ? 2
                                                                 : c.slab.nearFieldPixelPitch == 2 ? 5
                                                                                                   : 1)
                                                              : 0);
        EXPECT_EQ(perPixel, expected) << c.name;
        sum += perPixel, most = std::max(most, perPixel);
    }
    EXPECT_EQ(most, 104u); // an exact-layer row
    EXPECT_EQ(benchReferenceFrameBytes(w, h), 128000u);
    EXPECT_EQ(benchFrameBytes(rows, w, h), (128 + sum) * 1000 + kProcessBytes);
    EXPECT_EQ(benchLeastFrameBytes(rows, w, h), (128 + most) * 1000 + kProcessBytes);
    for (const char* sweep : {"default", "switch", "tolerance", "all"}) {
        const std::vector<BenchConfig> r = benchSweep(sweep);
        std::printf(
            "[frames] --sweep %s: %zu rows, %llu bytes a pixel side by side, %llu one row at a time\n", sweep,
            r.size(), (unsigned long long)((benchFrameBytes(r, w, h) - kProcessBytes) / 1000),
            (unsigned long long)((benchLeastFrameBytes(r, w, h) - kProcessBytes) / 1000));
    }
    EXPECT_THROW(checkBenchFrameMemory(rows, 4096, 4096, benchLeastFrameBytes(rows, 4096, 4096) - 1, "hint"),
                 ResourceError);
    EXPECT_NO_THROW(checkBenchFrameMemory(rows, 4096, 4096, benchLeastFrameBytes(rows, 4096, 4096), "hint"));
}

TEST(FlythroughBench, RejectsBadInput)
{
    Asset empty;
    EXPECT_THROW(runFlythroughBench(empty, nullptr, {}, {}), Error);
    const BenchScene sc(64);
    BenchOptions o;
    o.frames = 2, o.width = o.height = 16;
    o.preset = "no-such-preset";
    EXPECT_THROW(runFlythroughBench(sc.asset, sc.sets, sc.cl.paths.at(0), o), Error);
    // A stored centerline without paths (the JSON allows it): a clear error, not out_of_range.
    Asset noPath = sc.asset;
    storeCenterline(noPath, Centerline{});
    EXPECT_THROW(runFlythroughBench(noPath, BenchOptions{}), EmptyResultError);
}

TEST(FlythroughBench, TemporalStabilityFigures)
{
    // Seven frames, the reference changing by 0.1 each step; the configuration by 0.1 plus an
    // excess (in 1/255) of 1, 2, 8, 2, 3, 5 at frames 1-6, a plane crossing at frame 3 and a set
    // switch at frame 5.
    const std::vector<double> ref = {0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1};
    const double excess[] = {0.0, 1.0, 2.0, 8.0, 2.0, 3.0, 5.0};
    BenchResult r;
    for (std::size_t f = 0; f < ref.size(); ++f) r.change.push_back(f ? ref[f] + excess[f] / 255.0 : 0.0);
    r.events = {0, 0, 0, 1, 0, 2, 0};
    summarizeTemporalStability(r, ref);
    const double eps = 1e-9;
    EXPECT_NEAR(r.popMedian, 3.0, eps); // nearest rank of {1, 2, 2, 3, 5, 8}
    EXPECT_NEAR(r.popWorst, 8.0, eps);
    EXPECT_NEAR(r.popOrdinaryP95, 5.0, eps); // frames 1, 2, 4, 6
    EXPECT_NEAR(r.popOrdinaryP99, 5.0, eps);
    EXPECT_NEAR(r.popWorstAtCrossing, 8.0, eps);
    EXPECT_NEAR(r.popWorstAtSwitch, 3.0, eps);
    EXPECT_EQ(r.planeCrossings, 1);
    EXPECT_EQ(r.setSwitches, 1);
    // Beyond neighbours: 8 - (2 + 2) / 2 at the crossing; 3 - (2 + 5) / 2 at the switch.
    EXPECT_NEAR(r.popCrossingLocalMedian, 6.0, eps);
    EXPECT_NEAR(r.popCrossingLocalWorst, 6.0, eps);
    EXPECT_NEAR(r.popSwitchLocalMedian, -0.5, eps);
    EXPECT_NEAR(r.popSwitchLocalWorst, -0.5, eps);
    // An event on the last frame has no neighbour after it: counted as an event, not locally.
    r.events = {0, 0, 0, 0, 0, 0, 1};
    summarizeTemporalStability(r, ref);
    EXPECT_EQ(r.planeCrossings, 1);
    EXPECT_NEAR(r.popWorstAtCrossing, 5.0, eps);
    EXPECT_EQ(r.popCrossingLocalWorst, 0.0);
    r.events.pop_back();
    EXPECT_THROW(summarizeTemporalStability(r, ref), Error);
}

TEST(FlythroughBench, PlotLegendKeepsLongNamesInsideTheImage)
{
    // Names as long as the shading family's wrap inside the legend column instead of running
    // off the image's right edge.
    if (!std::filesystem::exists("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"))
        GTEST_SKIP() << "no DejaVuSans font (Debian fonts-dejavu-core): the plot draws no text";
    BenchReport rep;
    rep.frames = 3, rep.width = rep.height = 64;
    const std::string longName =
        "slab mesh, CPU compositor, deferred shading, sets blended within 10 deg of a "
        "set boundary, holes below opacity 0.5 cast exactly, and a few more words "
        "so that it needs three lines";
    for (const std::string& name : {std::string("reference exhaustive"), longName, longName + " again"}) {
        BenchResult r;
        r.name = name;
        r.medianMs = 10.0 * double(rep.results.size() + 1);
        r.psnrMedian = 20.0 + double(rep.results.size());
        rep.results.push_back(r);
    }
    const std::string path = test::outputPath("plot_legend.png");
    writeSpeedErrorPlot(rep, path);
    const Image img = readImage(path);
    const int W = img.width, H = img.height;
    int inkRight = 0, inkLegend = 0; // dark pixels in the last 8 columns / in the legend column
    for (int y = 0; y < H; ++y)
        for (int x = W - 400; x < W; ++x) {
            const float* p = img.pixel(x, y);
            const bool ink = p[0] + p[1] + p[2] < 2.4f;
            inkLegend += ink ? 1 : 0;
            inkRight += ink && x >= W - 8 ? 1 : 0;
        }
    EXPECT_GT(inkLegend, 500); // the legend is drawn
    EXPECT_EQ(inkRight, 0);    // and none of it reaches the edge
}
