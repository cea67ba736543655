// The slab renderer against the exact reference on phantom views (every warp mode, both
// compositors), cache correctness, determinism across thread counts, and hard cameras (the
// numerical-stability cases on synthetic tubes are in test_SlabRendererStability.cpp).
// Thresholds are the values measured when the test was written (printed by each test) minus a
// small margin; docs/slab-renderer.md lists them. Never loosen one to make a change pass.
#include "SlabRendererScene.h"
#include "TestSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/render/ImageMetrics.h>
#include <vdbslab/render/SlabRenderer.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include <gtest/gtest.h>

#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <array>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <set>

using namespace vdbslab;

using namespace vdbslab::test_slab;

TEST(SlabRenderer, EveryWarpModeApproximatesTheReference)
{
    struct Expect
    {
        WarpMode mode;
        double minPsnr, minSsim;
    };
    // Measured 2026-12-15 (worst of six views, 128^3 phantom, thickness 8, view-direction
    // projection): plane 12.42 dB / SSIM 0.325, portal 13.41 / 0.387, mesh 13.49 / 0.394, mipmesh
    // 13.49 / 0.394 (its level 0 is the mesh; at 128^2 no slab is far enough for a decimated level).
    double planePsnr = 0.0;
    for (const Expect& x : {Expect{WarpMode::Plane, 12.1, 0.31}, Expect{WarpMode::Portal, 13.1, 0.37},
                            Expect{WarpMode::Mesh, 13.2, 0.38}, Expect{WarpMode::MipMesh, 13.2, 0.38}}) {
        auto r = makeRenderer(cpuOptions(x.mode));
        const ImageError e = worstError(*r, toString(x.mode));
        EXPECT_GE(e.psnrDb, x.minPsnr) << toString(x.mode);
        EXPECT_GE(e.ssim, x.minSsim) << toString(x.mode);
        if (x.mode == WarpMode::Plane)
            planePsnr = e.psnrDb;
        else
            EXPECT_GT(e.psnrDb, planePsnr)
                << toString(x.mode) << " must warp better than a plane (paper Fig. 9)";
    }
}

TEST(SlabRenderer, DeferredShadingLightsFragmentsWithTheirOwnRays)
{
    // The paper bakes the headlight of the slab's projection direction into each slab image; the
    // reference lights each sample along its own perspective ray. Deferred shading lights the
    // fragments with their own rays, which removes most of the error along the path (measured
    // 2026-12-21 on these six 128^2 views: worst PSNR 13.49 -> 21.13 dB, mean 15.25 -> 23.05 dB).
    const Scene& s = scene();
    SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
    auto baked = makeRenderer(o);
    o.deferredShading = true;
    auto deferred = makeRenderer(o);
    double bakedSum = 0.0, deferredSum = 0.0;
    for (std::size_t i = 0; i < s.cameras.size(); ++i) {
        const Image a = baked->render(s.cameras[i]), b = deferred->render(s.cameras[i]);
        EXPECT_FALSE(hasNaN(b));
        // Lighting changes no coverage: the same depth and alpha, pixel for pixel.
        EXPECT_EQ(a.depth, b.depth);
        for (std::size_t p = 3; p < a.rgba.size(); p += 4) ASSERT_EQ(a.rgba[p], b.rgba[p]) << p;
        bakedSum += compareImages(a, s.reference[i]).psnrDb;
        deferredSum += compareImages(b, s.reference[i]).psnrDb;
    }
    const double n = double(s.cameras.size());
    std::printf("[ measured ] mean PSNR baked %.2f dB, deferred %.2f dB\n", bakedSum / n, deferredSum / n);
    EXPECT_GT(deferredSum / n, bakedSum / n + 5.0);
    const ImageError worst = worstError(*deferred, "deferred");
    EXPECT_GE(worst.psnrDb, 19.0);

    // Deterministic across thread counts, and the same bits from a cache as freshly cast.
    o.threaded = false;
    o.cache = CacheMode::None;
    auto serial = makeRenderer(o);
    Image one;
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
        one = serial->render(s.cameras[3]);
    }
    EXPECT_EQ(maxRgbaDifference(one, deferred->render(s.cameras[3])), 0.0f);

    // The GL compositor lights the fragments in its shader: the same frames up to rasterization
    // and single-precision differences, which the lighting amplifies at a few pixels (measured
    // 2026-12-21, llvmpipe: worst PSNR 35.5 dB, mean |d| 0.7 / 255, 0.56 % of the pixels
    // off by more than 4 / 255; the baked images agree within 51 dB).
    o = cpuOptions(WarpMode::Mesh);
    o.deferredShading = true;
    std::string why;
    const std::unique_ptr<SlabRenderer> gl = makeGlRenderer(o, why);
    if (!gl) GTEST_SKIP() << why;
    double worstPsnr = INFINITY, worstMean = 0, worstOff = 0;
    for (std::size_t i = 0; i < s.cameras.size(); ++i) {
        const Image a = deferred->render(s.cameras[i]), b = gl->render(s.cameras[i]);
        EXPECT_FALSE(hasNaN(b));
        const ImageError e = compareImages(b, a);
        worstPsnr = std::min(worstPsnr, e.psnrDb);
        worstOff = std::max(worstOff, e.fractionOff4);
        worstMean = std::max(worstMean, meanRgbaDifference(a, b));
    }
    std::printf(
        "[ measured ] deferred GL vs CPU worst PSNR %.2f dB, worst mean |d| %.5f, off > 4/255 %.3f %%\n",
        worstPsnr, worstMean, 100.0 * worstOff);
    EXPECT_GE(worstPsnr, 32.0);
    EXPECT_LE(worstMean, 2.0 / 255.0);
    EXPECT_LE(worstOff, 0.01);
}

TEST(SlabRenderer, DefaultsBeatThePapersMethod)
{
    // The defaults (deferred shading, holes cast, sets blended near a set boundary) against the
    // paper's method, on the six views: what justifies them being the defaults.
    const Scene& s = scene();
    SlabRenderOptions defaults;
    defaults.compositor = CompositorKind::Cpu;
    EXPECT_TRUE(defaults.deferredShading);
    EXPECT_GT(defaults.holeFillAlpha, 0.0f);
    EXPECT_GT(defaults.switchBlendDegrees, 0.0);
    EXPECT_GT(defaults.nearFieldMm, 0.0);
    EXPECT_EQ(defaults.paperMethod().nearFieldMm, 0.0);
    auto ours = makeRenderer(defaults), paper = makeRenderer(defaults.paperMethod());
    double oursSum = 0.0, paperSum = 0.0, oursWorst = INFINITY, paperWorst = INFINITY;
    for (std::size_t i = 0; i < s.cameras.size(); ++i) {
        const Image a = ours->render(s.cameras[i]), b = paper->render(s.cameras[i]);
        EXPECT_TRUE(isValidFrame(a));
        const double pa = compareImages(a, s.reference[i]).psnrDb,
                     pb = compareImages(b, s.reference[i]).psnrDb;
        oursSum += pa, paperSum += pb;
        oursWorst = std::min(oursWorst, pa), paperWorst = std::min(paperWorst, pb);
    }
    const double n = double(s.cameras.size());
    std::printf(
        "[ measured ] PSNR mean / worst: defaults %.2f / %.2f dB, the paper's method %.2f / %.2f dB\n",
        oursSum / n, oursWorst, paperSum / n, paperWorst);
    EXPECT_GT(oursSum / n, paperSum / n + 5.0);
    EXPECT_GT(oursWorst, paperWorst + 5.0);
}

TEST(SlabRenderer, ReusedImagesEqualFreshlyRenderedOnes)
{
    // Frame 2 with warm caches (frames 0 and 1 rendered before) must equal frame 2 rendered by a
    // renderer without any cache: a cached slab image is the image of the same quantized view.
    const Scene& s = scene();
    SlabRenderOptions warmOpt = cpuOptions(WarpMode::Mesh);
    auto warm = makeRenderer(warmOpt);
    SlabRenderOptions coldOpt = warmOpt;
    coldOpt.cache = CacheMode::None;
    auto cold = makeRenderer(coldOpt);
    SlabFrameStats st;
    for (int i = 0; i < 3; ++i) warm->render(s.cameras[2], &st);
    EXPECT_EQ(st.slabsRendered, 0u) << "the same view again must reuse every slab image";
    EXPECT_EQ(st.slabsReused + st.slabsExact, st.slabsVisible); // exact ones are cast every frame
    EXPECT_GT(st.hostHits, 0u);
    const Image a = warm->render(s.cameras[2]);
    SlabFrameStats coldStats;
    const Image b = cold->render(s.cameras[2], &coldStats);
    EXPECT_EQ(coldStats.slabsRendered + coldStats.slabsExact, coldStats.slabsVisible);
    EXPECT_EQ(maxRgbaDifference(a, b), 0.0f);
}

TEST(SlabRenderer, InterruptStopsAColdFrameAndLeavesTheCachesWhole)
{
    // An interrupter that says stop after a few polls: the cold frame (every slab image cast,
    // holes cast) throws InterruptedError part way; the same renderer's next frame, with the
    // interrupter gone, equals a fresh renderer's (nothing half made stayed in a cache).
    struct StopAfter : Interrupter
    {
        std::atomic<int> polls{0};
        int limit = 3;
        bool wasInterrupted(int) override { return ++polls > limit; }
    } stop;
    const Scene& s = scene();
    SlabRenderOptions o; // the defaults: deferred shading, holes, blends
    o.compositor = CompositorKind::Cpu;
    o.interrupter = &stop;
    auto r = makeRenderer(o);
    EXPECT_THROW(r->render(s.cameras[1]), InterruptedError);
    EXPECT_GT(stop.polls.load(), stop.limit);
    r->setInterrupter(nullptr);
    const Image after = r->render(s.cameras[1]);
    o.interrupter = nullptr;
    EXPECT_EQ(maxRgbaDifference(after, makeRenderer(o)->render(s.cameras[1])), 0.0f);
    // Polled all through a frame that is let finish: every cast polls it.
    StopAfter never;
    never.limit = 1 << 30;
    o.interrupter = &never;
    makeRenderer(o)->render(s.cameras[2]);
    EXPECT_GT(never.polls.load(), 10);
}

TEST(SlabRenderer, DeterministicAcrossThreadCounts)
{
    const Scene& s = scene();
    for (WarpMode mode : {WarpMode::Portal, WarpMode::MipMesh}) {
        SlabRenderOptions o = cpuOptions(mode);
        auto threaded = makeRenderer(o);
        o.threaded = false;
        auto serial = makeRenderer(o);
        Image one;
        {
            tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
            one = serial->render(s.cameras[3]);
        }
        const Image many = threaded->render(s.cameras[3]);
        EXPECT_EQ(maxRgbaDifference(one, many), 0.0f) << toString(mode);
    }
}

TEST(SlabRenderer, RenderingIntoAUsedImageEqualsAFreshFrame)
{
    // A frame rendered into a caller's image of the right size reuses its storage: every pixel
    // must still be rewritten (each CPU tile clears or copies the exact eye layer into its own
    // pixels). The used image is filled with NaN; two renderers with the same history must give
    // the same bits, RGBA and depth, with and without an exact eye layer (the compositor's
    // `front`), and for a used image of another size.
    const Scene& s = scene();
    for (const CompositorKind kind : {CompositorKind::Cpu, CompositorKind::Gl}) {
        for (const int exactLayers : {0, 1}) {
            SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
            o.compositor = kind;
            o.exactLayers = exactLayers;
            std::unique_ptr<SlabRenderer> fresh, reusing;
            try {
                fresh = makeRenderer(o), reusing = makeRenderer(o);
            } catch (const Error& e) {
                GTEST_SKIP() << "no OpenGL 3.3 context here: " << e.what();
            }
            Image used;
            for (std::size_t i = 0; i < s.cameras.size(); ++i) {
                SCOPED_TRACE(testing::Message() << reusing->compositorName() << ", exact layers "
                                                << exactLayers << ", camera " << i);
                std::fill(used.rgba.begin(), used.rgba.end(), NAN);
                std::fill(used.depth.begin(), used.depth.end(), NAN);
                if (i == 3) used = Image(7, 5); // another size: replaced
                SlabFrameStats st;
                reusing->render(s.cameras[i], used, &st);
                const Image want = fresh->render(s.cameras[i]);
                ASSERT_EQ(used.width, want.width);
                ASSERT_EQ(used.height, want.height);
                EXPECT_EQ(std::memcmp(used.rgba.data(), want.rgba.data(), want.rgba.size() * sizeof(float)),
                          0);
                EXPECT_EQ(
                    std::memcmp(used.depth.data(), want.depth.data(), want.depth.size() * sizeof(float)), 0);
                if (exactLayers > 0) {
                    EXPECT_GT(st.slabsExact, 0u);
                }
            }
        }
    }
}

TEST(SlabRenderer, GlAndCpuCompositorsAgree)
{
    const Scene& s = scene();
    for (WarpMode mode : {WarpMode::Plane, WarpMode::Portal, WarpMode::Mesh, WarpMode::MipMesh}) {
        const SlabRenderOptions o = cpuOptions(mode);
        auto cpu = makeRenderer(o);
        std::string why;
        const std::unique_ptr<SlabRenderer> gl = makeGlRenderer(o, why);
        if (!gl) GTEST_SKIP() << why;
        ASSERT_NE(gl->compositorName().find("gl"), std::string::npos);
        double worstPsnr = INFINITY, worstMean = 0;
        for (std::size_t i = 0; i < s.cameras.size(); ++i) {
            SlabFrameStats st;
            const Image a = cpu->render(s.cameras[i]);
            const Image b = gl->render(s.cameras[i], &st);
            EXPECT_FALSE(hasNaN(b));
            EXPECT_GT(st.bytesUploaded, 0u);
            worstPsnr = std::min(worstPsnr, compareImages(b, a).psnrDb);
            worstMean = std::max(worstMean, meanRgbaDifference(a, b));
        }
        std::printf("[ measured ] %-8s GL vs CPU worst PSNR %.2f dB, worst mean |d| %.5f\n", toString(mode),
                    worstPsnr, worstMean);
        // Rasterization rules differ only on exact edge ties and in the CPU's early stop at
        // alpha 0.99 (<= 0.01 per pixel): documented tolerance, docs/slab-renderer.md.
        EXPECT_GE(worstPsnr, 40.0) << toString(mode);
        EXPECT_LE(worstMean, 2.0 / 255.0) << toString(mode);
    }
}

TEST(SlabRenderer, HeadlessGlRendererRefusesAHostFramebuffer)
{
    std::string why;
    const std::unique_ptr<SlabRenderer> gl = makeGlRenderer(cpuOptions(WarpMode::Mesh), why);
    if (!gl) GTEST_SKIP() << why;
    // Its own context has no framebuffer of the host's: the name would draw nowhere.
    EXPECT_THROW(gl->renderToFramebuffer(scene().cameras[0], 1), Error);
}

TEST(SlabRenderer, TextureCacheKeepsGlUploadsDown)
{
    const Scene& s = scene();
    SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
    std::string why;
    const std::unique_ptr<SlabRenderer> withL1 = makeGlRenderer(o, why);
    if (!withL1) GTEST_SKIP() << why;
    o.cache = CacheMode::Host;
    const std::unique_ptr<SlabRenderer> hostOnly = makeGlRenderer(o, why);
    SlabFrameStats a, b;
    for (int i = 0; i < 2; ++i) withL1->render(s.cameras[1], &a), hostOnly->render(s.cameras[1], &b);
    EXPECT_EQ(a.textureMisses, 0u);
    EXPECT_EQ(b.textureHits, 0u);
    EXPECT_LT(a.bytesUploaded, b.bytesUploaded); // with L1 only the draw order is uploaded
}

TEST(SlabRenderer, HardCamerasGiveFiniteImages)
{
    const Scene& s = scene();
    auto r = makeRenderer(cpuOptions(WarpMode::MipMesh));
    SlabRenderOptions lit = cpuOptions(WarpMode::Mesh);
    lit.deferredShading = true; // the per-fragment lighting on the same cameras (ortho included)
    auto deferred = makeRenderer(lit);
    lit.holeFillAlpha = 0.5f; // and the holes cast exactly (far outside: every pixel)
    auto filled = makeRenderer(lit);
    const openvdb::Vec3d c = s.cameras[2].eye;
    std::vector<Camera> hard;
    hard.push_back(Camera::lookAt(c, c + openvdb::Vec3d(1, 1, 0), {0, 0, 1}, 60, 64, 48));  // 45 degrees
    hard.push_back(Camera::lookAt(c, c + openvdb::Vec3d(1, 1, 1), {0, 0, 1}, 60, 64, 48));  // diagonal
    hard.push_back(Camera::lookAt(c, c + openvdb::Vec3d(0, 0, 1), {0, 1, 0}, 10, 64, 48));  // narrow
    hard.push_back(Camera::lookAt(c, c + openvdb::Vec3d(0, 1, 0), {0, 0, 1}, 120, 64, 48)); // wide
    hard.push_back(Camera::lookAt({-1e4, 0, 0}, {0, 0, 0}, {0, 0, 1}, 60, 64, 48));         // far outside
    Camera ortho = Camera::lookAt(c, c + openvdb::Vec3d(0, 0, 1), {0, 1, 0}, 60, 64, 48);
    ortho.orthographic = true;
    hard.push_back(ortho);
    for (const Camera& cam : hard) {
        SlabFrameStats st;
        EXPECT_TRUE(isValidFrame(r->render(cam, &st)));
        EXPECT_TRUE(isValidFrame(deferred->render(cam)));
        EXPECT_TRUE(isValidFrame(filled->render(cam)));
    }
}

TEST(SlabRenderer, SetSwitchCrossFades)
{
    // Turn in place: the set switches once.
    auto [turn, plain, fading] = turnComparison([](SlabRenderOptions& o) { o.switchFadeFrames = 3; });
    SlabRenderOptions both = cpuOptions(WarpMode::Mesh);
    both.switchFadeFrames = 3;
    both.switchBlendDegrees = SlabRenderOptions{}.switchBlendDegrees;
    EXPECT_THROW(makeRenderer(both), Error) << "alternatives: the default blend would hide the fade";
    const SlabRenderOptions faded = SlabRenderOptions{}.withSwitchFade(3),
                            unfaded = SlabRenderOptions{}.withSwitchFade(0);
    EXPECT_EQ(faded.switchFadeFrames, 3);
    EXPECT_EQ(faded.switchBlendDegrees, 0.0) << "the fade in place of the default blend";
    EXPECT_EQ(unfaded.switchBlendDegrees, SlabRenderOptions{}.switchBlendDegrees)
        << "no fade: the blend stays";
    EXPECT_NO_THROW(makeRenderer(cpuOptions(WarpMode::Mesh).withSwitchFade(3)));
    int switchFrame = -1;
    std::vector<float> weights;
    for (std::size_t f = 0; f < turn.size(); ++f) {
        SlabFrameStats a, b;
        const Image ia = plain->render(turn[f], &a), ib = fading->render(turn[f], &b);
        EXPECT_TRUE(isValidFrame(ib));
        EXPECT_EQ(a.axis, b.axis) << "fading does not change the set choice";
        if (f > 0 && switchFrame < 0 && b.fadeAxis >= 0) switchFrame = int(f);
        if (b.fadeAxis >= 0) {
            weights.push_back(b.fadeWeight);
            EXPECT_NE(b.fadeAxis, b.axis);
            EXPECT_GT(maxRgbaDifference(ia, ib), 0.0f) << "frame " << f << " blends the old set in";
        } else {
            EXPECT_EQ(maxRgbaDifference(ia, ib), 0.0f) << "frame " << f << ": no fade, the same image";
        }
    }
    ASSERT_GT(switchFrame, 0) << "the turn must switch sets";
    EXPECT_EQ(weights, (std::vector<float>{0.75f, 0.5f, 0.25f}));
}

TEST(SlabRenderer, SetsBlendByViewAngleWithContinuousWeights)
{
    // Turn in place, 5 degrees a frame, from +z to +x: the set boundary is at 45 degrees, and an
    // 18 degree band blends at 40, 45 and 50 degrees (the two axes 10, 0 and 10 degrees apart).
    // A frame's step moves the axes' gap by 10 degrees, so no weight may move by more than
    // 1/2 x 10 / 18.
    auto [turn, plain, blending] = turnComparison([](SlabRenderOptions& o) { o.switchBlendDegrees = 18.0; });
    std::array<float, 3> before{};
    int blended = 0, sameAsPlain = 0;
    float heaviest = 0.0f;
    std::set<int> primaries;
    for (std::size_t f = 0; f < turn.size(); ++f) {
        SlabFrameStats a, b;
        const Image ia = plain->render(turn[f], &a), ib = blending->render(turn[f], &b);
        ASSERT_TRUE(isValidFrame(ib)) << "frame " << f;
        primaries.insert(b.axis);
        std::array<float, 3> weight{};
        weight[std::size_t(b.axis)] = 1.0f;
        if (b.fadeAxis >= 0) {
            ASSERT_NE(b.fadeAxis, b.axis);
            EXPECT_GT(b.fadeWeight, 0.0f);
            EXPECT_LE(b.fadeWeight, 0.5f);
            weight[std::size_t(b.axis)] -= b.fadeWeight, weight[std::size_t(b.fadeAxis)] = b.fadeWeight;
            heaviest = std::max(heaviest, b.fadeWeight);
            ++blended;
        } else if (a.axis == b.axis) {
            EXPECT_EQ(maxRgbaDifference(ia, ib), 0.0f) << "frame " << f << ": one set, the same image";
            ++sameAsPlain;
        }
        for (int k = 0; f > 0 && k < 3; ++k) {
            EXPECT_LE(std::abs(weight[std::size_t(k)] - before[std::size_t(k)]), 0.5f * 10.0f / 18.0f + 1e-4f)
                << "frame " << f << ", axis " << k << ": the weights are continuous in the direction";
        }
        before = weight;
    }
    EXPECT_EQ(primaries, (std::set<int>{0, 2})) << "the turn crosses the boundary";
    EXPECT_EQ(blended, 3);
    EXPECT_GT(heaviest, 0.49f) << "half and half on the boundary";
    EXPECT_GE(sameAsPlain, int(turn.size()) - 4);
}

TEST(SlabRenderer, PrefetchCastsTheNextFramesImagesAheadWithoutChangingThem)
{
    // Turn in place (one set switch); after each frame, prefetch the next three. With the set
    // switch faded or blended, the frames draw a second set, and prefetch casts it too.
    const Scene& s = scene();
    const std::vector<Camera> turn = turnInPlace(s.cameras[2].eye);
    SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
    for (const char* mode : {"plain", "fade", "blend"}) {
        SlabRenderOptions m = o;
        if (mode == std::string("fade")) m.switchFadeFrames = 4;
        if (mode == std::string("blend")) m.switchBlendDegrees = 18.0;
        auto plain = makeRenderer(m), ahead = makeRenderer(m);
        std::size_t prefetched = 0, prefetchHits = 0, plainCasts = 0, aheadCasts = 0, blended = 0;
        for (std::size_t f = 0; f < turn.size(); ++f) {
            SlabFrameStats a, b;
            const Image ia = plain->render(turn[f], &a), ib = ahead->render(turn[f], &b);
            EXPECT_EQ(a.axis, b.axis) << "prefetch leaves the set choice alone";
            EXPECT_EQ(maxRgbaDifference(ia, ib), 0.0f) << mode << " frame " << f;
            if (f > 0) {
                EXPECT_EQ(b.slabsRendered, 0u) << mode << " frame " << f << " was prefetched in full";
            }
            blended += a.fadeAxis >= 0 ? 1 : 0;
            plainCasts += a.slabsRendered;
            aheadCasts += b.slabsRendered;
            prefetchHits += b.prefetchHits;
            const std::vector<Camera> next =
                camerasAhead(f, 3, turn.size(), [&](std::size_t g) { return turn.at(g); });
            ASSERT_EQ(next.size(), std::min<std::size_t>(3, turn.size() - 1 - f))
                << "fewer at the path's end";
            if (!next.empty()) {
                EXPECT_EQ(next.front().eye, turn[f + 1].eye);
                EXPECT_EQ(next.back().eye, turn[f + next.size()].eye);
            }
            prefetched += ahead->prefetch(next, 1000);
        }
        std::printf(
            "[ measured ] %s: %zu frames (%zu with two sets): %zu casts without prefetch; with it %zu "
            "in frames + %zu ahead, %zu prefetch hits\n",
            mode, turn.size(), blended, plainCasts, aheadCasts, prefetched, prefetchHits);
        EXPECT_GT(prefetched, 0u);
        EXPECT_EQ(blended > 0, mode != std::string("plain")) << mode;
        EXPECT_EQ(aheadCasts + prefetched, plainCasts) << mode << ": the same casts, earlier";
        if (mode == std::string("plain")) { // the blended set's first hits are counted by its frame
            EXPECT_EQ(prefetchHits, prefetched) << "every image cast ahead is used by a later frame";
        }
    }

    // The budget holds; nothing is cast twice, for an empty list, or without a host cache.
    auto budget = makeRenderer(o);
    budget->render(turn[0]);
    EXPECT_EQ(budget->prefetch({turn[18]}, 1), 1u);
    const std::size_t rest = budget->prefetch({turn[18]}, 1000);
    EXPECT_EQ(budget->prefetch({turn[18]}, 1000), 0u);
    EXPECT_EQ(budget->prefetch({}, 1000), 0u);
    SlabFrameStats st;
    budget->render(turn[18], &st);
    EXPECT_EQ(st.hostMisses, 0u);
    EXPECT_EQ(st.prefetchHits, 1u + rest);
    o.cache = CacheMode::None;
    EXPECT_EQ(makeRenderer(o)->prefetch({turn[1]}, 1000), 0u);
    Camera bad = turn[1];
    bad.width = 0;
    EXPECT_THROW(makeRenderer(cpuOptions(WarpMode::Mesh))->prefetch({bad}, 1), Error);
}

TEST(SlabRenderer, DiskCacheServesALaterRendererTheSameImages)
{
    const Scene& s = scene();
    const std::string db = test::outputPath("slab-l3");
    std::filesystem::remove_all(db);
    SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
    o.diskCachePath = db;
    SlabFrameStats first, later;
    const Image a = makeRenderer(o)->render(s.cameras[1], &first);
    EXPECT_EQ(first.diskHits, 0u);
    EXPECT_EQ(first.diskWrites, first.slabsRendered);
    ASSERT_GT(first.slabsRendered, 0u);
    auto fresh = makeRenderer(o); // another session: empty L2, the same folder
    const Image b = fresh->render(s.cameras[1], &later);
    EXPECT_EQ(later.slabsRendered, 0u) << "every image comes from the disk";
    EXPECT_EQ(later.diskHits, later.hostMisses);
    EXPECT_EQ(maxRgbaDifference(a, b), 0.0f);
    EXPECT_EQ(fresh->prefetch({s.cameras[1]}, 100), 0u) << "all in L2 now";
    // Prefetch reads the database too, and says so in the stats it is given.
    SlabFrameStats ahead;
    const std::size_t prefetched = makeRenderer(o)->prefetch({s.cameras[1]}, 100, &ahead);
    EXPECT_EQ(prefetched, later.diskHits);
    EXPECT_EQ(ahead.diskHits, prefetched);
    EXPECT_EQ(ahead.diskWrites, 0u);
    // A changed input reads another folder: nothing stale is served.
    o.toleranceDeg = 4.0;
    auto changed = makeRenderer(o);
    EXPECT_NE(changed->diskCacheFolder(), fresh->diskCacheFolder());
    SlabFrameStats st;
    changed->render(s.cameras[1], &st);
    EXPECT_EQ(st.diskHits, 0u);
    EXPECT_GT(st.slabsRendered, 0u);
    // Over budget: the least recently used images go, and the frames do not change.
    o.toleranceDeg = 3.0;
    o.diskCacheBytes = fresh->options().diskCacheBytes;
    SlabRenderOptions small = o;
    small.diskCacheBytes = 1; // no image fits: nothing is kept, everything is cast
    auto bounded = makeRenderer(small);
    const Image c = bounded->render(s.cameras[1], &st);
    EXPECT_EQ(st.diskWrites, 0u);
    EXPECT_EQ(st.diskCacheBytes, 0u);
    EXPECT_EQ(test::countFilesContaining(bounded->diskCacheFolder(), ".slab"), 0)
        << "the images of the runs above, over the budget, were deleted when it opened";
    EXPECT_EQ(maxRgbaDifference(a, c), 0.0f);
    // Without any cache there is no disk database either.
    o.cache = CacheMode::None;
    EXPECT_EQ(makeRenderer(o)->diskCacheFolder(), "");
}

TEST(SlabRenderer, RejectsBadOptions)
{
    SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
    o.toleranceDeg = 0.0;
    EXPECT_THROW(makeRenderer(o), Error);
    o = cpuOptions(WarpMode::Mesh);
    o.pixelSpacingVoxels = -1;
    EXPECT_THROW(makeRenderer(o), Error);
    o = cpuOptions(WarpMode::Mesh);
    o.switchFadeFrames = -1;
    EXPECT_THROW(makeRenderer(o), Error);
    for (double band : {-1.0, 46.0, double(NAN)}) {
        o = cpuOptions(WarpMode::Mesh);
        o.switchBlendDegrees = band;
        EXPECT_THROW(makeRenderer(o), Error) << band;
    }
    for (int pitch : {0, 17}) {
        o = cpuOptions(WarpMode::Mesh);
        o.exactPixelPitch = pitch;
        EXPECT_THROW(makeRenderer(o), Error) << pitch;
    }
    for (float alpha : {-0.1f, 1.5f, float(NAN)}) {
        o = cpuOptions(WarpMode::Mesh);
        o.holeFillAlpha = alpha;
        EXPECT_THROW(makeRenderer(o), Error) << alpha;
        o = cpuOptions(WarpMode::Mesh);
        o.terminationAlpha = alpha;
        EXPECT_THROW(makeRenderer(o), Error) << alpha;
    }
    for (double mm : {-1.0, double(NAN), 2e6}) {
        o = cpuOptions(WarpMode::Mesh);
        o.nearFieldMm = mm;
        EXPECT_THROW(makeRenderer(o), Error) << mm;
    }
    for (int pitch : {0, 17}) {
        o = cpuOptions(WarpMode::Mesh);
        o.nearFieldPixelPitch = pitch;
        EXPECT_THROW(makeRenderer(o), Error) << pitch;
    }
    for (double step : {0.0, double(NAN), 2e3}) { // at construction, not at the first cast
        o = cpuOptions(WarpMode::Mesh);
        o.stepVoxels = step;
        EXPECT_THROW(makeRenderer(o), Error) << step;
    }
    EXPECT_THROW(parseWarpMode("warp"), Error);
    EXPECT_THROW(parseCacheMode("l3"), Error);
}
