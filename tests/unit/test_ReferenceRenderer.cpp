// Tests for vdbslab/render/ReferenceRenderer.h: the sampler, exact skipping against the
// exhaustive march, determinism, hard inputs, options and image output. Accuracy on analytic
// scenes is in test_ReferenceRendererAccuracy.cpp, the skip structure in test_SkipStructure.cpp.
#include <vdbslab/render/ImageMetrics.h>
#include <vdbslab/render/ReferenceRenderer.h>

#include "../../vdbslab/render/SkipStructure.h"    // internal
#include "../../vdbslab/render/TrilinearSampler.h" // internal, header-only
#include "../../vdbslab/render/Upsample.h"         // internal

#include "ReferenceScenes.h"
#include "TestSupport.h"

#include <openvdb/tools/Interpolation.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <random>

#if defined(__unix__)
#include <pthread.h>
#endif

using namespace vdbslab;
using namespace vdbslab::test_scenes;
using openvdb::math::Vec3d;

namespace {

bool bitIdentical(const Image& a, const Image& b)
{
    return a.rgba.size() == b.rgba.size() &&
           std::memcmp(a.rgba.data(), b.rgba.data(), a.rgba.size() * sizeof(float)) == 0 &&
           std::memcmp(a.depth.data(), b.depth.data(), a.depth.size() * sizeof(float)) == 0;
}

} // namespace

TEST(ReferenceRenderer, SamplerMatchesBoxSampler)
{
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-1000.0f, 500.0f);
    auto grid = makeGrid(openvdb::Coord(30, 30, 30), openvdb::math::Transform::createLinearTransform(1.0),
                         0.0f, [&](const Vec3d&) { return u(rng); });
    render_detail::TrilinearSampler sampler(grid->tree());
    auto acc = grid->getConstAccessor();
    std::uniform_real_distribution<double> p(-3.0, 33.0);
    for (int n = 0; n < 20000; ++n) {
        const double xz = p(rng), xy = p(rng), xx = p(rng); // sequenced (z, y, x as GCC drew them)
        const Vec3d x(xx, xy, xz);
        const float ref = openvdb::tools::BoxSampler::sample(acc, x);
        EXPECT_NEAR(sampler.sample(x[0], x[1], x[2]), ref, 1e-3f) << x;
    }
}

TEST(ReferenceRenderer, SkippingEqualsExhaustive)
{
    const TubeScene tube = makeTube(Vec3d(0.8, 0.8, 1.1), 25.0);
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(-1100.0f, 300.0f);
    std::bernoulli_distribution sparse(0.02);
    // Mostly air with scattered dense voxels: many bricks with partial support.
    auto speckle =
        makeGrid(openvdb::Coord(48, 48, 48), openvdb::math::Transform::createLinearTransform(0.9), -1000.0f,
                 [&](const Vec3d&) { return sparse(rng) ? u(rng) : -1000.0f + 20.0f * (u(rng) / 1400.0f); });
    struct Case
    {
        openvdb::FloatGrid::Ptr grid;
        std::string tf;
        Camera cam;
    };
    std::vector<Case> cases;
    cases.push_back({tube.grid, "ctc",
                     Camera::lookAt(Vec3d(0, 0, -15), Vec3d(0.3, 0.1, 10), Vec3d(0, 1, 0), 60, 64, 64)});
    cases.push_back({tube.grid, "soft-tissue",
                     Camera::lookAt(Vec3d(2, 1, 0), Vec3d(10, 3, 4), Vec3d(0, 0, 1), 90, 64, 64)});
    cases.push_back({speckle, "soft-tissue",
                     Camera::lookAt(Vec3d(-10, -5, -8), Vec3d(20, 21, 22), Vec3d(0, 0, 1), 50, 64, 64)});
    cases.push_back(
        {speckle, "ctc", Camera::lookAt(Vec3d(20, 20, 80), Vec3d(21, 22, 20), Vec3d(0, 1, 0), 40, 64, 64)});
    Camera ortho = Camera::lookAt(Vec3d(21.6, 21.6, -30), Vec3d(21.6, 21.6, 20), Vec3d(0, 1, 0), 60, 64, 64);
    ortho.orthographic = true; // axis-aligned rays: zero direction components in the DDA
    ortho.orthoHeightMm = 44.0;
    cases.push_back({speckle, "soft-tissue", ortho});
    for (const Case& c : cases) {
        const ReferenceRenderer r(c.grid, TransferFunction::preset(c.tf));
        ReferenceRenderOptions skipOpt, exOpt;
        exOpt.exhaustive = true;
        ReferenceRenderStats skipStats, exStats;
        const Image a = r.render(c.cam, skipOpt, &skipStats);
        const Image b = r.render(c.cam, exOpt, &exStats);
        EXPECT_LE(maxRgbaDifference(a, b), 1.0f / 255.0f) << c.tf;
        // Stronger than required: the same samples are composited, so the same bits.
        EXPECT_TRUE(bitIdentical(a, b)) << c.tf;
        EXPECT_EQ(skipStats.shadedSamples, exStats.shadedSamples);
        EXPECT_LE(skipStats.samples, exStats.samples);
    }
    // On the tube the skipping must actually skip most of the air.
    const ReferenceRenderer r(tube.grid, TransferFunction::preset("ctc"));
    ReferenceRenderOptions skipOpt, exOpt;
    exOpt.exhaustive = true;
    ReferenceRenderStats skipStats, exStats;
    r.render(cases[0].cam, skipOpt, &skipStats);
    r.render(cases[0].cam, exOpt, &exStats);
    EXPECT_LT(skipStats.samples * 2, exStats.samples);
    EXPECT_GT(skipStats.leaps, 0u);
}

TEST(ReferenceRenderer, ConstantTilesEqualTheTreePath)
{
    // Tissue stored as constant tiles (no leaves), as beyond an asset's stored band: the skipping
    // march takes the tile's value and a zero gradient (SkipStructure::uniformValue) instead of
    // the tree path. Translucent soft tissue lets the rays cross many such blocks; a few voxels
    // inside and the air around make leaves and mixed neighbourhoods, which keep the tree path.
    auto grid = openvdb::FloatGrid::create(-1000.0f);
    grid->tree().fill(openvdb::CoordBBox(openvdb::Coord(16), openvdb::Coord(111)), 40.0f, true);
    std::mt19937 rng(5);
    std::uniform_int_distribution<int> at(20, 107);
    for (int n = 0; n < 40; ++n) grid->tree().setValue(openvdb::Coord(at(rng), at(rng), at(rng)), 300.0f);
    ASSERT_GT(grid->tree().activeTileCount(), 0u);
    const ReferenceRenderer r(grid, TransferFunction::preset("soft-tissue"));
    int uniform = 0;
    for (const long b : {r.skipStructure().blockIndex(6, 6, 6), r.skipStructure().blockIndex(8, 7, 9)})
        uniform += std::isfinite(r.skipStructure().uniformValue(b)) ? 1 : 0;
    EXPECT_GT(uniform, 0) << "interior tile blocks are uniform";
    EXPECT_TRUE(std::isnan(r.skipStructure().uniformValue(r.skipStructure().blockIndex(2, 6, 6))))
        << "a block beside the air is not";
    for (const Camera& cam :
         {Camera::lookAt(Vec3d(-20, 30, 40), Vec3d(60, 64, 70), Vec3d(0, 0, 1), 50, 48, 40),
          Camera::lookAt(Vec3d(64, 64, 64), Vec3d(90, 70, 60), Vec3d(0, 0, 1), 70, 40, 40)}) { // inside
        ReferenceRenderOptions skipOpt, exOpt;
        exOpt.exhaustive = true;
        ReferenceRenderStats skipStats, exStats;
        const Image a = r.render(cam, skipOpt, &skipStats);
        const Image b = r.render(cam, exOpt, &exStats);
        EXPECT_TRUE(bitIdentical(a, b));
        EXPECT_EQ(skipStats.shadedSamples, exStats.shadedSamples);
        EXPECT_GT(exStats.shadedSamples, 20u * exStats.rays / 2) << "the rays cross the tissue";
    }
}

TEST(ReferenceRenderer, DeterministicForAnyThreadingAndTiles)
{
    const TubeScene s = makeTube(Vec3d(1.0, 1.0, 1.0), 30.0);
    const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
    const Camera cam = Camera::lookAt(Vec3d(0, 0, -20), Vec3d(1, 1, 10), Vec3d(0, 1, 0), 60, 70, 50);
    ReferenceRenderOptions base;
    const Image ref = r.render(cam, base);
    for (int tile : {1, 7, 16, 64}) {
        for (bool threaded : {false, true}) {
            ReferenceRenderOptions o;
            o.tileSize = tile;
            o.threaded = threaded;
            EXPECT_TRUE(bitIdentical(ref, r.render(cam, o))) << tile << " " << threaded;
        }
    }
}

TEST(ReferenceRenderer, Avx2MarchIsTheBaselineBitForBit)
{
    // cpuDispatch runs the march built for AVX2 where the CPU has it (ReferenceTileAvx2.cpp):
    // the same source without FMA, so every output and statistic must be the baseline march's
    // bits. Anisotropic noisy walls, both presets, normals on, pinhole and orthographic rays
    // (a partial packet at the 70x50 image's edge), skipping with and without beams, exhaustive.
    std::printf("[march] this CPU runs the %s march\n", ReferenceRenderer::marchInstructionSet());
    const TubeScene s = makeTube(Vec3d(0.7, 1.0, 1.3), 30.0);
    for (const char* preset : {"ctc", "soft-tissue"}) {
        const ReferenceRenderer r(s.grid, TransferFunction::preset(preset));
        Camera ortho = Camera::lookAt(Vec3d(0, 0, -20), Vec3d(0.2, 0.1, 10), Vec3d(0, 1, 0), 60, 70, 50);
        ortho.orthographic = true;
        ortho.orthoHeightMm = 30.0;
        for (const Camera& cam :
             {Camera::lookAt(Vec3d(0, 0, -20), Vec3d(1, 1, 10), Vec3d(0, 1, 0), 60, 70, 50), ortho})
            for (int mode = 0; mode < 3; ++mode) {
                ReferenceRenderOptions o;
                o.normals = true;
                o.exhaustive = mode == 2;
                o.beamSkipping = mode == 0;
                ReferenceRenderStats sa, sb;
                const Image a = r.render(cam, o, &sa);
                o.cpuDispatch = false;
                const Image b = r.render(cam, o, &sb);
                EXPECT_TRUE(bitIdentical(a, b)) << preset << " mode " << mode;
                EXPECT_EQ(std::memcmp(a.normal.data(), b.normal.data(), a.normal.size() * sizeof(float)), 0);
                EXPECT_EQ(sa.samples, sb.samples);
                EXPECT_EQ(sa.shadedSamples, sb.shadedSamples);
                EXPECT_EQ(sa.leaps, sb.leaps);
                EXPECT_EQ(sa.cellTests, sb.cellTests);
                EXPECT_GT(sa.shadedSamples, 0u);
            }
    }
}

#if defined(__unix__)
TEST(ReferenceRenderer, RendersUnthreadedOnASmallStack)
{
    // An embedder's thread with a small stack (musl's default is 128 KB) renders unthreaded, so
    // the tile renderer runs on it: its working set (the packet, 64 ray contexts and the lighting
    // batch, about 120 KB) must not be on the stack. 96 KB: the whole render fits with room to
    // spare, the old on-stack tile frame alone (101 KB) did not.
    const TubeScene s = makeTube(Vec3d(0.7, 1.0, 1.3), 30.0);
    const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
    const Camera cam = Camera::lookAt(Vec3d(0, 0, -20), Vec3d(1, 1, 10), Vec3d(0, 1, 0), 60, 70, 50);
    ReferenceRenderOptions o;
    o.normals = true;
    const Image expected = r.render(cam, o);
    o.threaded = false;
    struct Job
    {
        const ReferenceRenderer* r;
        const Camera* cam;
        const ReferenceRenderOptions* o;
        Image image;
    } job{&r, &cam, &o, {}};
    pthread_attr_t attr;
    ASSERT_EQ(pthread_attr_init(&attr), 0);
    ASSERT_EQ(pthread_attr_setstacksize(&attr, 96 * 1024), 0);
    pthread_t thread;
    ASSERT_EQ(pthread_create(
                  &thread, &attr,
                  [](void* p) -> void* {
                      Job& j = *static_cast<Job*>(p);
                      j.image = j.r->render(*j.cam, *j.o);
                      return nullptr;
                  },
                  &job),
              0);
    ASSERT_EQ(pthread_join(thread, nullptr), 0);
    pthread_attr_destroy(&attr);
    EXPECT_TRUE(bitIdentical(job.image, expected));
}
#endif

TEST(ReferenceRenderer, RenderIntoIsRenderBitForBit)
{
    // A frame reused across cameras, sizes, presets and options (a viewer's frame buffer) must
    // hold exactly render()'s image each time: every value overwritten, including after a frame
    // full of NaN, and normals emptied or written as asked. A pitch above 1 assigns render()'s.
    const TubeScene s = makeTube(Vec3d(0.7, 1.0, 1.3), 30.0);
    Image frame(70, 50);
    std::fill(frame.rgba.begin(), frame.rgba.end(), NAN);
    std::fill(frame.depth.begin(), frame.depth.end(), NAN);
    int frames = 0;
    for (const char* preset : {"ctc", "soft-tissue"}) {
        const ReferenceRenderer r(s.grid, TransferFunction::preset(preset));
        for (int i = 0; i < 6; ++i) {
            const int w = i == 3 ? 41 : 70, h = i == 3 ? 33 : 50;
            const Camera cam =
                Camera::lookAt(Vec3d(0.5 * i, 0, -20), Vec3d(1, 1 - 0.3 * i, 10), Vec3d(0, 1, 0), 60, w, h);
            ReferenceRenderOptions o;
            o.normals = i == 1 || i == 3;
            o.shading = i != 4;
            o.exhaustive = i == 2;
            o.pixelPitch = i == 5 ? 2 : 1;
            ReferenceRenderStats sa, sb;
            const Image want = r.render(cam, o, &sa);
            r.renderInto(cam, o, frame, &sb);
            EXPECT_EQ(frame.width, w);
            EXPECT_EQ(frame.height, h);
            EXPECT_TRUE(bitIdentical(frame, want)) << preset << " " << i;
            ASSERT_EQ(frame.normal.size(), want.normal.size()) << preset << " " << i;
            if (!want.normal.empty()) { // memcmp must not see the null data() of empty vectors
                EXPECT_EQ(
                    std::memcmp(frame.normal.data(), want.normal.data(), want.normal.size() * sizeof(float)),
                    0);
            }
            EXPECT_EQ(sa.samples, sb.samples);
            EXPECT_TRUE(isValidFrame(frame));
            ++frames;
        }
    }
    EXPECT_EQ(frames, 12);
}

TEST(ReferenceRenderer, NormalsAreTheWallsAndChangeNothingElse)
{
    // Per pixel the opacity-weighted sum of unit world normals (the slab renderer's deferred
    // shading): on a noise-free tube along z, seen from its axis, the wall's normal is radial,
    // so the sum must point along the hit point's radius (or against it) with a length near the
    // pixel's alpha (away from the tube's far end, where the data stop); every other output is the same bits
    // as without it. Anisotropic voxels, so the index -> world gradient transform is exercised.
    const TubeScene s = makeTube(Vec3d(0.6, 1.0, 1.3), 0.0);
    const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
    const Camera cam = Camera::lookAt(Vec3d(0, 0, -15), Vec3d(0, 0, 10), Vec3d(0, 1, 0), 90, 48, 40);
    for (const bool shading : {true, false}) {
        ReferenceRenderOptions o;
        o.shading = shading;
        const Image plain = r.render(cam, o);
        o.normals = true;
        const Image img = r.render(cam, o);
        ASSERT_EQ(img.normal.size(), 3 * img.depth.size());
        EXPECT_EQ(plain.rgba, img.rgba);
        EXPECT_EQ(plain.depth, img.depth);
        EXPECT_TRUE(plain.normal.empty());
        const RayGenerator gen(cam);
        int checked = 0;
        for (int y = 0; y < cam.height; ++y)
            for (int x = 0; x < cam.width; ++x) {
                const std::size_t i = img.index(x, y);
                const float* n = img.normal.data() + 3 * i;
                const float alpha = img.rgba[4 * i + 3];
                const double len = std::sqrt(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2]);
                EXPECT_LE(len, alpha + 1e-5);
                if (img.depth[i] == Image::kNoHit || alpha < 0.9f) continue;
                const CameraRay ray = gen.generate(x + 0.5, y + 0.5);
                const Vec3d hit = ray.origin + ray.direction * double(img.depth[i]);
                if (std::abs(hit.z()) > 25.0) continue; // the tube's far end: the grid stops there
                const Vec3d radial = Vec3d(hit.x(), hit.y(), 0.0).unitSafe();
                const double cosine = std::abs(n[0] * radial.x() + n[1] * radial.y() + n[2] * 0.0) / len;
                EXPECT_GT(len, 0.9 * alpha) << x << ", " << y;
                EXPECT_GT(cosine, 0.99) << x << ", " << y;
                ++checked;
            }
        EXPECT_GT(checked, cam.width * cam.height / 2);
    }
    ReferenceRenderOptions pitched;
    pitched.normals = true, pitched.pixelPitch = 2;
    EXPECT_THROW(r.render(cam, pitched), Error);
}

TEST(ReferenceRenderer, BeamsChangeNoPixelAndNoSample)
{
    // Packets of rays leap through the air together (RayBeam.h): the same bits and the same
    // classified samples as every ray on its own, over perspective, orthographic and parallel
    // slab-like rays, a wall 0.1 voxel ahead, a wide fov, a far origin and odd tile sizes.
    const TubeScene aniso = makeTube(Vec3d(0.6, 0.6, 2.5), 25.0);
    const TubeScene iso = makeTube(Vec3d(1.0, 1.0, 1.0), 10.0);
    openvdb::math::Mat4d far = openvdb::math::Mat4d::identity();
    far.postTranslate(Vec3d(1e5, 1e5, 1e5));
    const TubeScene shifted = makeTube(Vec3d(1.0, 1.0, 1.0), 10.0);
    shifted.grid->transform().postMult(far);
    struct Case
    {
        openvdb::FloatGrid::Ptr grid;
        Camera cam;
        int tile;
    };
    std::vector<Case> cases;
    cases.push_back(
        {iso.grid, Camera::lookAt(Vec3d(0, 0, -20), Vec3d(1, 1, 10), Vec3d(0, 1, 0), 60, 96, 80), 32});
    cases.push_back(
        {aniso.grid, Camera::lookAt(Vec3d(2, 1, -10), Vec3d(8, 3, 20), Vec3d(0, 1, 0), 60, 72, 72), 7});
    // The ctc edge of the tube is at r = 10.58 mm: the eye 0.1 voxel from it, looking at it.
    cases.push_back(
        {iso.grid, Camera::lookAt(Vec3d(10.48, 0, 0), Vec3d(20, 0, 0), Vec3d(0, 0, 1), 60, 64, 64), 32});
    cases.push_back(
        {iso.grid, Camera::lookAt(Vec3d(0, 3, -25), Vec3d(0, 3, 10), Vec3d(0, 1, 0), 120, 64, 48), 16});
    cases.push_back(
        {shifted.grid,
         Camera::lookAt(Vec3d(1e5, 1e5, 1e5 - 20), Vec3d(1e5 + 1, 1e5, 1e5), Vec3d(0, 1, 0), 60, 64, 64),
         32});
    Camera ortho = Camera::lookAt(Vec3d(0, 0, -25), Vec3d(0.2, 0.1, 10), Vec3d(0, 1, 0), 60, 64, 64);
    ortho.orthographic = true;
    ortho.orthoHeightMm = 18.0;
    cases.push_back({iso.grid, ortho, 32});
    for (std::size_t i = 0; i < cases.size(); ++i) {
        const Case& c = cases[i];
        const ReferenceRenderer r(c.grid, TransferFunction::preset("ctc"));
        ReferenceRenderOptions on, off;
        on.tileSize = off.tileSize = c.tile;
        off.beamSkipping = false;
        ReferenceRenderStats a, b;
        EXPECT_TRUE(bitIdentical(r.render(c.cam, on, &a), r.render(c.cam, off, &b))) << "case " << i;
        EXPECT_EQ(a.samples, b.samples) << "case " << i;
        EXPECT_EQ(a.shadedSamples, b.shadedSamples) << "case " << i;
        EXPECT_LE(a.leaps + a.cellTests, b.leaps + b.cellTests) << "case " << i;
        if (i == 0) {
            EXPECT_LT(2 * a.leaps, b.leaps) << "the beams should take most leaps";
        }
    }
    // Parallel rays clipped to a box with their lattice before it, as the slab images cast them
    // (half a voxel apart, their packets are wider than a cell: left to the rays).
    class SlabRays final : public ReferenceRenderer::RaySource
    {
    public:
        CameraRay ray(int x, int y) const override
        {
            CameraRay ray;
            ray.origin = Vec3d(-8.0 + 0.5 * x, -8.0 + 0.5 * y, -25.0);
            ray.direction = Vec3d(0.1, 0.05, 1.0).unit();
            ray.tLattice = 0.0;
            ray.tMin = 3.3, ray.tMax = 40.0;
            return ray;
        }
    };
    const ReferenceRenderer r(iso.grid, TransferFunction::preset("ctc"));
    ReferenceRenderOptions on, off;
    off.beamSkipping = false;
    ReferenceRenderStats a, b;
    EXPECT_TRUE(
        bitIdentical(r.renderRays(40, 40, SlabRays(), on, &a), r.renderRays(40, 40, SlabRays(), off, &b)));
    EXPECT_EQ(a.samples, b.samples);
    EXPECT_LE(a.leaps, b.leaps);
}

TEST(ReferenceRenderer, NeverProducesNaN)
{
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    std::mt19937 rng(5);
    std::uniform_int_distribution<int> pick(0, 9);
    auto grid = makeGrid(openvdb::Coord(24, 24, 24), openvdb::math::Transform::createLinearTransform(1.0),
                         0.0f, [&](const Vec3d&) {
                             switch (pick(rng)) {
                             case 0:
                                 return nan;
                             case 1:
                                 return inf;
                             case 2:
                                 return -inf;
                             case 3:
                                 return 3e38f;
                             case 4:
                                 return -3e38f;
                             case 5:
                                 return 40.0f;
                             default:
                                 return -1000.0f;
                             }
                         });
    for (const std::string& tf : TransferFunction::presetNames()) {
        const ReferenceRenderer r(grid, TransferFunction::preset(tf));
        for (const bool exhaustive : {false, true})
            for (const bool ortho : {false, true}) {
                Camera cam =
                    Camera::lookAt(Vec3d(12, 12, 12), Vec3d(30, 12.5, 13), Vec3d(0, 0, 1), 120, 32, 32);
                cam.orthographic = ortho;
                ReferenceRenderOptions o;
                o.exhaustive = exhaustive;
                EXPECT_FALSE(hasNaN(r.render(cam, o))) << tf;
            }
    }
    // An empty grid renders transparent with no hits.
    const ReferenceRenderer empty(openvdb::FloatGrid::create(-1000.0f), TransferFunction::preset("ctc"));
    const Image img = empty.render(Camera::lookAt(Vec3d(0, 0, 0), Vec3d(1, 0, 0), Vec3d(0, 0, 1), 60, 8, 8));
    for (float v : img.rgba) EXPECT_EQ(v, 0.0f);
    for (float d : img.depth) EXPECT_EQ(d, Image::kNoHit);
}

TEST(ReferenceRenderer, RejectsBadOptions)
{
    const ReferenceRenderer r(makeTube(Vec3d(2, 2, 2), 0).grid, TransferFunction::preset("ctc"));
    ReferenceRenderOptions o;
    o.stepVoxels = 0.0;
    const Camera cam = Camera::lookAt(Vec3d(0, 0, 0), Vec3d(1, 0, 0), Vec3d(0, 0, 1), 60, 8, 8);
    EXPECT_THROW(r.render(cam, o), Error);
    o.stepVoxels = NAN;
    EXPECT_THROW(r.render(cam, o), Error);
    for (int pitch : {0, 17}) {
        o = ReferenceRenderOptions{};
        o.pixelPitch = pitch;
        EXPECT_THROW(r.render(cam, o), Error) << pitch;
    }
    for (float threshold : {-0.1f, 1.5f, NAN}) {
        o = ReferenceRenderOptions{};
        o.pixelPitch = 2;
        o.refineThreshold = threshold;
        EXPECT_THROW(r.render(cam, o), Error) << threshold;
    }
    // validate() itself, for callers that keep options to render with later (the Python class).
    EXPECT_NO_THROW(ReferenceRenderOptions{}.validate());
    for (double step : {0.0, -1.0, double(NAN), double(INFINITY), 2e3}) {
        o = ReferenceRenderOptions{};
        o.stepVoxels = step;
        EXPECT_THROW(o.validate(), Error) << step;
    }
    for (float alpha : {0.0f, 1.5f, NAN}) {
        o = ReferenceRenderOptions{};
        o.terminationAlpha = alpha;
        EXPECT_THROW(o.validate(), Error) << alpha;
    }
    for (const int tile : {0, 4097, std::numeric_limits<int>::max()}) { // width + tile - 1 overflowed
        o = ReferenceRenderOptions{};
        o.tileSize = tile;
        EXPECT_THROW(o.validate(), Error) << tile;
    }
    // Shading: NaN or absurd coefficients would give NaN frames (seen only in debug builds).
    for (const float k : {-0.1f, float(NAN), 1e6f}) {
        for (int field = 0; field < 4; ++field) {
            ShadingParameters sp;
            (field == 0 ? sp.ambient : field == 1 ? sp.diffuse : field == 2 ? sp.specular : sp.shininess) = k;
            EXPECT_THROW(
                ReferenceRenderer(makeTube(Vec3d(2, 2, 2), 0).grid, TransferFunction::preset("ctc"), sp),
                Error)
                << field << " " << k;
        }
    }
}

TEST(ReferenceRenderer, CoarsePitchIsTheCoarseCameraUpsampled)
{
    // One ray per 2x2 pixels of a 64x48 frame: exactly the 32x24 camera's frame (same frustum),
    // upsampled; every pixel stays a convex combination of its four coarse neighbours.
    const TubeScene tube = makeTube(Vec3d(0.9, 0.9, 1.2), 25.0);
    const ReferenceRenderer r(tube.grid, TransferFunction::preset("ctc"));
    const Camera fine = Camera::lookAt(Vec3d(0, 0, -20), Vec3d(0, 0.3, 10), Vec3d(0, 1, 0), 70, 64, 48);
    Camera coarse = fine;
    coarse.width = 32, coarse.height = 24;
    ReferenceRenderOptions o;
    o.pixelPitch = 2;
    const Image img = r.render(fine, o);
    const Image low = r.render(coarse);
    ASSERT_EQ(img.width, 64);
    ASSERT_EQ(img.height, 48);
    EXPECT_LE(maxRgbaDifference(img, render_detail::upsample(low, 64, 48, false)), 1e-6f);
    EXPECT_FALSE(hasNaN(img));
    // Pitch 3 on a size it does not divide: ceil(64 / 3) x ceil(48 / 3) rays, still finite, and
    // the same for one and many threads.
    o.pixelPitch = 3;
    ReferenceRenderOptions single = o;
    single.threaded = false;
    EXPECT_TRUE(bitIdentical(r.render(fine, o), r.render(fine, single)));
}

TEST(ReferenceRenderer, RefinementCastsWhereTheCoarseGridBends)
{
    // A smooth tube seen along its axis and off-centre: the far opening is a silhouette, the
    // wall's shading bends towards it. Refinement (pitch 4 -> 2 -> 1) casts rays only near them;
    // the pixels cast at the last level are the exact frame's bits (depth too), the rest are
    // interpolated. Measured when written: 29.16 dB plain; refined at 8/255, 54.05 dB with 764
    // rays beyond the plain grid's 432 for 6912 pixels, 520 of them bit-exact (thresholds: 0.3
    // dB below, a quarter of the pixels).
    const TubeScene tube = makeTube(Vec3d(1.0, 1.0, 1.0), 0.0);
    const ReferenceRenderer r(tube.grid, TransferFunction::preset("ctc"));
    const Camera cam = Camera::lookAt(Vec3d(-3, 2, -24), Vec3d(0, 0.5, 10), Vec3d(0, 1, 0), 70, 96, 72);
    const Image exact = r.render(cam);
    ReferenceRenderOptions o;
    o.pixelPitch = 4;
    ReferenceRenderStats plainStats, refinedStats;
    const Image plain = r.render(cam, o, &plainStats);
    o.refineThreshold = 8.0f / 255.0f;
    const Image refined = r.render(cam, o, &refinedStats);
    ASSERT_EQ(plainStats.rays, 24u * 18u);
    auto exactPixels = [&](const Image& img) {
        std::uint64_t n = 0;
        for (std::size_t i = 0; i < img.depth.size(); ++i)
            n += std::memcmp(&img.rgba[4 * i], &exact.rgba[4 * i], 16) == 0 &&
                 std::memcmp(&img.depth[i], &exact.depth[i], 4) == 0;
        return n;
    };
    const std::uint64_t refinedRays = refinedStats.rays - plainStats.rays, bitExact = exactPixels(refined);
    const double plainDb = compareImages(plain, exact).psnrDb,
                 refinedDb = compareImages(refined, exact).psnrDb;
    std::printf(
        "[ measured ] pitch 4: %.2f dB plain, %.2f dB refined at 8/255 (%llu more rays for %d pixels, "
        "%llu pixels bit-exact)\n",
        plainDb, refinedDb, static_cast<unsigned long long>(refinedRays), cam.width * cam.height,
        static_cast<unsigned long long>(bitExact));
    EXPECT_GT(bitExact, exactPixels(plain) + 100);
    EXPECT_LT(refinedRays, std::uint64_t(cam.width) * cam.height / 4); // selective
    EXPECT_GE(refinedDb, 53.75);
    EXPECT_FALSE(hasNaN(refined));
    // Threads do not change it; threshold 0 is the plain frame; pitch 3 (3 -> 2 -> 1) works on
    // sizes it does not divide.
    ReferenceRenderOptions single = o;
    single.threaded = false;
    EXPECT_TRUE(bitIdentical(refined, r.render(cam, single)));
    o.refineThreshold = 0.0f;
    EXPECT_TRUE(bitIdentical(plain, r.render(cam, o)));
    o.pixelPitch = 3, o.refineThreshold = 8.0f / 255.0f;
    EXPECT_GT(compareImages(r.render(cam, o), exact).psnrDb, plainDb + 20.0);
}

TEST(ReferenceRenderer, WritesPngAndExr)
{
    const TubeScene s = makeTube(Vec3d(1, 1, 1), 0.0);
    const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
    ReferenceRenderOptions o;
    o.terminationAlpha = 1.0f; // fully opaque pixels: 8-bit round trip within 1/255
    const Image img =
        r.render(Camera::lookAt(Vec3d(0, 0, 0), Vec3d(1, 0, 0.2), Vec3d(0, 0, 1), 60, 32, 24), o);
    const std::string png = test::outputPath("reference.png"), exr = test::outputPath("reference.exr");
    writeImage(img, png);
    writeImage(img, exr);
    writeDepth(img, test::outputPath("reference-depth.exr"));
    writeDepth(img, test::outputPath("reference-depth.png"));
    const Image back = readImage(png);
    ASSERT_EQ(back.width, 32);
    ASSERT_EQ(back.height, 24);
    EXPECT_LE(maxRgbaDifference(img, back), 1.01f / 255.0f);
    EXPECT_LE(maxRgbaDifference(img, readImage(exr)), 2e-3f); // half float
    EXPECT_THROW(writeImage(img, "/nonexistent-dir/x.png"), OutputError);
}
