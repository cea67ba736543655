// Tests for vdbslab/render/HoleFill.h (internal): pixels the slabs left (nearly) transparent
// become the exactly cast pixel; every other pixel keeps its bits.
#include "../../vdbslab/render/HoleFill.h" // internal

#include "ReferenceScenes.h"

#include <vdbslab/render/TransferFunction.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>

#include <cstring>

using namespace vdbslab;

TEST(HoleFill, EmptyPixelsBecomeTheReferenceAndCoveredOnesKeepTheirBits)
{
    openvdb::initialize();
    const test_scenes::TubeScene tube = test_scenes::makeTube(openvdb::Vec3d(1.0), 0.0);
    const ReferenceRenderer ref(tube.grid, TransferFunction::preset("ctc"));
    // Inside the tube, looking along it and a little aside: every ray meets the wall.
    const Camera cam = Camera::lookAt(tube.axisPoint, tube.axisPoint + openvdb::Vec3d(0.3, 0.1, 1.0),
                                      {0, 1, 0}, 70.0, 37, 29);
    const ReferenceRenderOptions ro;
    const Image exact = ref.render(cam, ro);

    // Four kinds of pixel by index mod 4: empty (a hole), opaque, partly covered below the
    // threshold (replaced), partly covered above it (kept).
    Image frame(cam.width, cam.height);
    const std::size_t n = std::size_t(cam.width) * cam.height;
    const float alphaOf[4] = {0.0f, 1.0f, 0.3f, 0.6f};
    for (std::size_t i = 0; i < n; ++i) {
        const float a = alphaOf[i % 4];
        for (int c = 0; c < 3; ++c) frame.rgba[4 * i + c] = 0.5f * a;
        frame.rgba[4 * i + 3] = a;
        if (a > 0.0f) frame.depth[i] = 7.0f;
    }
    const Image before = frame;
    EXPECT_EQ(render_detail::fillHoles(ref, cam, ro, 0.0f, frame), 0u) << "0 turns it off";
    const std::size_t cast = render_detail::fillHoles(ref, cam, ro, 0.5f, frame);
    std::size_t expected = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const float* got = frame.rgba.data() + 4 * i;
        const float* was = before.rgba.data() + 4 * i;
        const float* ex = exact.rgba.data() + 4 * i;
        ASSERT_GT(ex[3], 0.99f) << "the wall closes every ray";
        switch (i % 4) {
        case 0: // a hole: exactly the reference
            ++expected;
            EXPECT_EQ(std::memcmp(got, ex, 4 * sizeof(float)), 0) << i;
            EXPECT_EQ(frame.depth[i], exact.depth[i]) << i;
            break;
        case 2: // 0.3 drawn, below the threshold: replaced by the exact ray (blending it under
                // would count twice what both saw), depth too
            ++expected;
            EXPECT_EQ(std::memcmp(got, ex, 4 * sizeof(float)), 0) << i;
            EXPECT_EQ(frame.depth[i], exact.depth[i]) << i;
            break;
        default:
            EXPECT_EQ(std::memcmp(got, was, 4 * sizeof(float)), 0) << i;
            EXPECT_EQ(frame.depth[i], 7.0f) << i;
        }
    }
    EXPECT_EQ(cast, expected);

    // Single-threaded: the same bits (the listed rays are independent of the schedule).
    Image serial = before;
    ReferenceRenderOptions one = ro;
    one.threaded = false;
    EXPECT_EQ(render_detail::fillHoles(ref, cam, one, 0.5f, serial), cast);
    EXPECT_EQ(serial.rgba, frame.rgba);
    EXPECT_EQ(serial.depth, frame.depth);

    // Two frames at once (a blended frame's sets): each gets the bits of its own fill, and the
    // pixels they share are cast once. The second frame's holes are shifted by one pixel kind, so
    // some are shared (kind 0 in one, kind 1 in the other: only one frame's) and some not.
    Image second(cam.width, cam.height);
    for (std::size_t i = 0; i < n; ++i) {
        const float a = alphaOf[(i + (i % 8 < 4 ? 0 : 1)) % 4];
        for (int c = 0; c < 3; ++c) second.rgba[4 * i + c] = 0.25f * a;
        second.rgba[4 * i + 3] = a;
        if (a > 0.0f) second.depth[i] = 9.0f;
    }
    Image alone = second;
    const std::size_t castSecond = render_detail::fillHoles(ref, cam, ro, 0.5f, alone);
    Image first = before, paired = second;
    std::size_t either = 0, both = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const bool a = before.rgba[4 * i + 3] < 0.5f, b = second.rgba[4 * i + 3] < 0.5f;
        either += a || b ? 1 : 0, both += a && b ? 1 : 0;
    }
    ASSERT_GT(both, 0u);
    ASSERT_LT(both, either);
    EXPECT_EQ(render_detail::fillHoles(ref, cam, ro, 0.5f, first, &paired), either)
        << "shared holes cast once";
    EXPECT_EQ(either, cast + castSecond - both);
    EXPECT_EQ(first.rgba, frame.rgba);
    EXPECT_EQ(first.depth, frame.depth);
    EXPECT_EQ(paired.rgba, alone.rgba);
    EXPECT_EQ(paired.depth, alone.depth);

    Image wrong(cam.width + 1, cam.height);
    EXPECT_THROW(render_detail::fillHoles(ref, cam, ro, 0.5f, wrong), Error);
    Image fine = before;
    EXPECT_THROW(render_detail::fillHoles(ref, cam, ro, 0.5f, fine, &wrong), Error);
}
