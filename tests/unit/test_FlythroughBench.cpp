// The fly-through benchmark: figures are computed against the reference frame by frame (the
// reference itself and a slab renderer casting every layer exactly are identical to it), and the
// reports carry every configuration.
#include "TestSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/bench/FlythroughBench.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cmath>

using namespace vdbslab;

TEST(FlythroughBench, MeasuresEveryConfigurationAgainstTheReference)
{
    openvdb::initialize();
    PhantomOptions po;
    po.dims = openvdb::Coord(64);
    const Phantom ph = makePhantom(po);
    const Asset asset = buildAsset(ph.volume, segmentLumen(ph.volume));
    auto sets = std::make_shared<const SlabSets>(buildSlabSets(*asset.lumen));
    const Centerline cl = computeCenterline(*asset.lumen);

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
    ASSERT_EQ(rep.results.size(), 3u);
    EXPECT_TRUE(std::isinf(rep.results[0].psnrWorst)) << "exhaustive must equal skipping bit for bit";
    EXPECT_TRUE(std::isinf(rep.results[1].psnrWorst)) << "exact layers reproduce the reference";
    EXPECT_TRUE(std::isfinite(rep.results[2].psnrMedian));
    EXPECT_GT(rep.results[2].slabsVisible, 0.0);
    EXPECT_GT(rep.referenceMedianMs, 0.0);
    for (const BenchResult& r : rep.results) {
        EXPECT_EQ(r.ms.size(), 4u);
        EXPECT_GT(r.medianMs, 0.0);
    }
    const std::string csv = benchCsv(rep), json = benchJson(rep), md = benchMarkdown(rep);
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 4);
    for (const BenchResult& r : rep.results) {
        EXPECT_NE(csv.find(r.name), std::string::npos);
        EXPECT_NE(json.find(r.name), std::string::npos);
        EXPECT_NE(md.find(r.name), std::string::npos);
    }
    EXPECT_EQ(json.find("inf"), std::string::npos) << "JSON numbers must be finite (null for infinite PSNR)";
}

TEST(FlythroughBench, RejectsBadInput)
{
    Asset empty;
    EXPECT_THROW(runFlythroughBench(empty, nullptr, {}, {}), Error);
}
