// Tests of the frame counts (render/FrameMemory.h): what they count, and that a size over the
// budget is refused with one message naming the size, the renderer, the need and the budget. That
// the counts hold the measured peaks is tests/cli/test_memory_budget.cpp's.
#include <vdbslab/asset/Asset.h>
#include <vdbslab/render/FrameMemory.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>

#include <string>

using namespace vdbslab;

namespace {

Asset smallAsset()
{
    openvdb::initialize();
    Asset a;
    a.density = openvdb::FloatGrid::create(-1000.0f);
    a.lumen = openvdb::BoolGrid::create(false);
    for (int i = 0; i < 40; ++i) {
        a.density->tree().setValue(openvdb::Coord(8 * i, 0, 0), 40.0f);
        a.lumen->tree().setValue(openvdb::Coord(8 * i, 1, 0), true);
    }
    return a;
}

} // namespace

TEST(FrameMemory, CountsPixelsTheAssetsGridsAndTheProcess)
{
    const Asset empty;
    const Asset asset = smallAsset();
    const std::uint64_t grids = asset.density->memUsage() + asset.lumen->memUsage();
    ASSERT_GT(grids, 40u * 512u); // 40 leaves of each grid

    EXPECT_EQ(frameBytes(RendererKind::Reference, 0, 0, empty), kProcessBytes);
    EXPECT_EQ(frameBytes(RendererKind::Reference, 300, 200, empty), 300u * 200u * 38u + kProcessBytes);
    EXPECT_EQ(frameBytes(RendererKind::Slab, 300, 200, asset), 300u * 200u * 58u + grids + kProcessBytes);
    EXPECT_EQ(frameBytes(RendererKind::Slab, 300, 200, asset, true),
              300u * 200u * 62u + grids + kProcessBytes);
    // The largest camera (65536^2) at the largest count stays inside 64 bits.
    EXPECT_EQ(frameBytes(RendererKind::Slab, 65536, 65536, empty, true),
              std::uint64_t(65536) * 65536 * 62 + kProcessBytes);
}

TEST(FrameMemory, RefusesOverTheBudgetWithOneMessage)
{
    const Asset asset = smallAsset();
    const std::uint64_t need = frameBytes(RendererKind::Slab, 4096, 2048, asset);
    EXPECT_NO_THROW(checkFrameMemory(RendererKind::Slab, 4096, 2048, asset, need, "hint"));
    try {
        checkFrameMemory(RendererKind::Slab, 4096, 2048, asset, need - 1,
                         "raise it with --memory-budget GiB");
        FAIL() << "a frame one byte over the budget was not refused";
    } catch (const ResourceError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("4096x2048"), std::string::npos) << m;
        EXPECT_NE(m.find("slab renderer"), std::string::npos) << m;
        EXPECT_NE(m.find("58 bytes a pixel"), std::string::npos) << m;
        EXPECT_NE(m.find("memory budget of 0.7"), std::string::npos) << m; // 0.7 GiB
        EXPECT_NE(m.find("(raise it with --memory-budget GiB)"), std::string::npos) << m;
        EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
    // The reference's frame is smaller: the same budget holds it.
    EXPECT_NO_THROW(checkFrameMemory(RendererKind::Reference, 4096, 2048, asset, need - 1, "hint"));
}
