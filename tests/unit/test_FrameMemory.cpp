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

    const FrameCost reference = referenceFrameCost(), slab = slabFrameCost(SlabRenderOptions{});
    EXPECT_EQ(reference.renderer, "reference");
    EXPECT_EQ(slab.renderer, "slab");
    EXPECT_EQ(frameBytes(reference, 0, 0, empty), kProcessBytes);
    EXPECT_EQ(frameBytes(reference, 300, 200, empty), 300u * 200u * reference.bytesPerPixel + kProcessBytes);
    EXPECT_EQ(frameBytes(slab, 300, 200, asset), 300u * 200u * slab.bytesPerPixel + grids + kProcessBytes);
    // The largest camera (65536^2) at the largest count stays inside 64 bits.
    SlabRenderOptions most;
    most.exactLayers = 2, most.switchFadeFrames = 4, most.switchBlendDegrees = 0;
    const FrameCost largest = slabFrameCost(most, true);
    EXPECT_EQ(frameBytes(largest, 65536, 65536, empty),
              std::uint64_t(65536) * 65536 * largest.bytesPerPixel + kProcessBytes);
}

TEST(FrameMemory, EachBufferASettingAddsIsCounted)
{
    // The renderer's own buffers, its frame included: the reference's frame alone; the slab
    // renderer's composited frame beside it and the near field's coarse grid; an exact layers'
    // frame (no near field then); a fade's old frame share.
    EXPECT_EQ(referenceRenderBytesPerPixel(), 20u);
    SlabRenderOptions o;
    EXPECT_EQ(slabRenderBytesPerPixel(o), 45u);
    for (const auto& [pitch, bytes] : {std::pair{1, 64u}, std::pair{2, 49u}, std::pair{4, 46u}}) {
        SlabRenderOptions p;
        p.nearFieldPixelPitch = pitch;
        EXPECT_EQ(slabRenderBytesPerPixel(p), bytes) << pitch;
    }
    EXPECT_EQ(slabRenderBytesPerPixel(o.paperMethod()), 44u);
    o.exactLayers = 1;
    EXPECT_EQ(slabRenderBytesPerPixel(o), 64u);
    o.exactLayers = 0, o = o.withSwitchFade(4);
    EXPECT_EQ(slabRenderBytesPerPixel(o), 51u);
    o.exactLayers = 2;
    EXPECT_EQ(slabRenderBytesPerPixel(o), 70u);
    // A caller holds or writes one more frame, and an EXR its float channels.
    EXPECT_EQ(referenceFrameCost().bytesPerPixel, 42u);
    EXPECT_EQ(referenceFrameCost(true).bytesPerPixel, 46u);
    EXPECT_EQ(slabFrameCost(SlabRenderOptions{}).bytesPerPixel, 67u);
    EXPECT_EQ(slabFrameCost(o, true).bytesPerPixel, 96u);
}

TEST(FrameMemory, RefusesOverTheBudgetWithOneMessage)
{
    const Asset asset = smallAsset();
    const FrameCost slab = slabFrameCost(SlabRenderOptions{});
    const std::uint64_t need = frameBytes(slab, 4096, 2048, asset);
    EXPECT_NO_THROW(checkFrameMemory(slab, 4096, 2048, asset, need, "hint"));
    try {
        checkFrameMemory(slab, 4096, 2048, asset, need - 1, "raise it with --memory-budget GiB");
        FAIL() << "a frame one byte over the budget was not refused";
    } catch (const ResourceError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("4096x2048"), std::string::npos) << m;
        EXPECT_NE(m.find("slab renderer"), std::string::npos) << m;
        EXPECT_NE(m.find("67 bytes a pixel"), std::string::npos) << m;
        EXPECT_NE(m.find("memory budget of 0.7"), std::string::npos) << m; // 0.7 GiB
        EXPECT_NE(m.find("(raise it with --memory-budget GiB)"), std::string::npos) << m;
        EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
    // The reference's frame is smaller: the same budget holds it.
    EXPECT_NO_THROW(checkFrameMemory(referenceFrameCost(), 4096, 2048, asset, need - 1, "hint"));
}
