// The slab renderer's exact casts against the reference on phantom views: the holes no slab
// covered, cast exactly (also in a blended frame), every layer cast exactly at a coarse pitch, and
// the exact near field in front of the slabs. Thresholds as in test_SlabRenderer.cpp: measured
// when written, less a small margin; never loosen one to make a change pass.
#include "SlabRendererScene.h"
#include "TestSupport.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>

using namespace vdbslab;
using namespace vdbslab::test_slab;

TEST(SlabRenderer, HolesAreCastExactlyAndNothingElseChanges)
{
    const Scene& s = scene();
    SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
    o.deferredShading = true;
    const auto plain = makeRenderer(o);
    o.holeFillAlpha = 0.5f;
    const auto filled = makeRenderer(o);
    std::uint64_t holes = 0;
    for (std::size_t i = 0; i < s.cameras.size(); ++i) {
        const Image a = plain->render(s.cameras[i]);
        SlabFrameStats st;
        const Image b = filled->render(s.cameras[i], &st);
        std::uint64_t below = 0;
        for (std::size_t p = 0; p < a.depth.size(); ++p) {
            if (a.rgba[4 * p + 3] < 0.5f) {
                ++below;
                EXPECT_GE(b.rgba[4 * p + 3], s.reference[i].rgba[4 * p + 3] - 1e-6f) << i << " " << p;
            } else {
                EXPECT_EQ(std::memcmp(a.rgba.data() + 4 * p, b.rgba.data() + 4 * p, 16), 0) << i << " " << p;
                EXPECT_EQ(a.depth[p], b.depth[p]);
            }
        }
        EXPECT_EQ(st.holePixels, below) << i;
        EXPECT_GE(compareImages(b, s.reference[i]).psnrDb, compareImages(a, s.reference[i]).psnrDb) << i;
        holes += below;
    }
    std::printf("[ measured ] %llu hole pixels over %zu frames of 128^2\n", (unsigned long long)holes,
                s.cameras.size());
}

TEST(SlabRenderer, BlendedFramesFillBothSetsHolesInOneCast)
{
    // In the blend band a frame draws two sets. Each set's holes are filled before the blend (in
    // one cast), so no pixel ends below the smaller of the threshold and the exact opacity, every
    // pixel the unfilled blend left below the threshold is cast, and threads change nothing.
    // The turn leaves few holes proper; a threshold near 1 also casts the walls' translucent rims.
    constexpr float kAlpha = 0.99f;
    const Scene& s = scene();
    const ReferenceRenderer ref(s.asset.density, TransferFunction::preset("ctc"));
    SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
    o.deferredShading = true;
    o.switchBlendDegrees = 18.0;
    const auto plain = makeRenderer(o);
    o.holeFillAlpha = kAlpha;
    const auto filled = makeRenderer(o);
    o.threaded = false;
    const auto serial = makeRenderer(o);
    std::size_t blended = 0, frames = 0;
    std::uint64_t cast = 0;
    for (const Camera& at : s.cameras) { // a turn in place at each scene camera
        const std::vector<Camera> turn = turnInPlace(at.eye);
        for (std::size_t f = 0; f < turn.size(); ++f, ++frames) {
            SlabFrameStats sa, sb;
            const Image a = plain->render(turn[f], &sa), b = filled->render(turn[f], &sb);
            EXPECT_EQ(sa.fadeAxis, sb.fadeAxis) << f;
            EXPECT_EQ(maxRgbaDifference(serial->render(turn[f]), b), 0.0f) << f;
            if (sb.fadeAxis < 0) continue;
            ++blended;
            const Image exact = ref.render(turn[f]);
            std::uint64_t below = 0;
            for (std::size_t p = 0; p < b.depth.size(); ++p) {
                EXPECT_GE(b.rgba[4 * p + 3], std::min(kAlpha, exact.rgba[4 * p + 3]) - 1e-6f)
                    << f << " " << p;
                below += a.rgba[4 * p + 3] < kAlpha ? 1 : 0;
            }
            EXPECT_GE(sb.holePixels, below) << f;
            EXPECT_LE(sb.holePixels, b.depth.size()) << f << ": a pixel is cast once";
            cast += sb.holePixels;
        }
    }
    std::printf("[ measured ] %zu blended frames of %zu, %llu pixels cast\n", blended, frames,
                (unsigned long long)cast);
    EXPECT_GT(blended, 0u);
    EXPECT_GT(cast, 0u);
}

TEST(SlabRenderer, CoarseExactLayersStayCloseToTheExactImage)
{
    // Every layer exact at one ray per pitch^2 pixels: the reference's own rays on a coarser grid
    // of the same image plane, upsampled. Pitch 1 is the reference bit for bit (stability suite);
    // coarser pitches lose only detail finer than the grid. Thresholds: measured worst PSNR over
    // the six views minus 0.3 dB (measured when written, 128x128 frames: 40.46 and 36.42 dB).
    const Scene& s = scene();
    const double threshold[] = {0.0, 0.0, 40.1, 36.1};
    for (int pitch : {2, 3}) {
        SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
        o.exactLayers = 1 << 20;
        o.exactPixelPitch = pitch;
        auto r = makeRenderer(o);
        double worst = INFINITY;
        for (std::size_t i = 0; i < s.cameras.size(); ++i) {
            const Image img = r->render(s.cameras[i]);
            ASSERT_TRUE(isValidFrame(img));
            worst = std::min(worst, compareImages(img, s.reference[i]).psnrDb);
        }
        std::printf("[ measured ] every layer exact at pitch %d: worst PSNR %.2f dB\n", pitch, worst);
        EXPECT_GE(worst, threshold[pitch]) << pitch;
        o.threaded = false;
        auto single = makeRenderer(o);
        EXPECT_EQ(maxRgbaDifference(single->render(s.cameras[2]), r->render(s.cameras[2])), 0.0f)
            << "pitch " << pitch << ": deterministic across thread counts";
    }
}

TEST(SlabRenderer, NearFieldPutsTheExactRaysInFrontOfTheSlabs)
{
    // The defaults with and without an exact near field. Without a limit to its reach (pitch 1)
    // it is the reference's own rays over the slab frame: where a reference ray is opaque, the
    // slabs behind it add at most its remaining transparency.
    const Scene& s = scene();
    SlabRenderOptions o;
    o.compositor = CompositorKind::Cpu;
    EXPECT_GT(o.nearFieldMm, 0.0) << "a default";
    o.nearFieldMm = 0.0;
    const auto plain = makeRenderer(o);
    o.nearFieldMm = 1e6;
    o.nearFieldPixelPitch = 1;
    const auto unlimited = makeRenderer(o);
    o.nearFieldMm = 30.0; // about 10 voxels of this phantom
    o.nearFieldPixelPitch = 4;
    const auto coarse = makeRenderer(o);
    double plainSum = 0.0, coarseSum = 0.0;
    for (std::size_t i = 0; i < s.cameras.size(); ++i) {
        const Camera& cam = s.cameras[i];
        const Image& ref = s.reference[i];
        SlabFrameStats st;
        const Image a = plain->render(cam, &st);
        EXPECT_EQ(st.nearFieldRays, 0u);
        const Image b = unlimited->render(cam, &st);
        EXPECT_EQ(st.nearFieldRays, std::uint64_t(cam.width) * cam.height);
        const Image c = coarse->render(cam, &st);
        EXPECT_EQ(st.nearFieldRays, std::uint64_t((cam.width + 3) / 4) * ((cam.height + 3) / 4));
        EXPECT_TRUE(isValidFrame(b) && isValidFrame(c)) << i;
        std::size_t opaque = 0;
        for (std::size_t p = 0; p < ref.depth.size(); ++p) {
            const float alpha = ref.rgba[4 * p + 3];
            if (alpha < 0.99f) continue;
            ++opaque;
            for (int k = 0; k < 4; ++k)
                ASSERT_LE(std::abs(b.rgba[4 * p + k] - ref.rgba[4 * p + k]), (1.0f - alpha) + 1e-6f)
                    << i << " " << p;
            ASSERT_EQ(b.depth[p], ref.depth[p]) << i << " " << p;
        }
        EXPECT_GT(opaque, ref.depth.size() / 2) << i;
        plainSum += compareImages(a, ref).psnrDb, coarseSum += compareImages(c, ref).psnrDb;
    }
    const double n = double(s.cameras.size());
    std::printf(
        "[ measured ] PSNR mean: defaults %.2f dB, with a 30 mm near field at 1 ray per 4x4 px %.2f dB\n",
        plainSum / n, coarseSum / n);
    EXPECT_GT(coarseSum / n, plainSum / n + 0.5);
}
