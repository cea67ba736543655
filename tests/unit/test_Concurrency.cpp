// Concurrency contract (docs/reliability.md): one asset, its slab sets and one ReferenceRenderer
// may be shared by any number of threads; a SlabRenderer (its caches are per-renderer state) is
// used by one thread at a time, and may change threads between calls (also on the GL compositor).
// Two threads rendering side by side must give the images one thread
// gives alone. Built and run under ThreadSanitizer too (scripts/sanitize.sh, VDBSLAB_SANITIZE=thread),
// with TBB held to one worker per thread: Debian's libtbb is not instrumented, so TSan cannot see
// its task hand-offs, while what is tested here - the lazy skip-structure build, asset reading,
// shared read-only grids - crosses std::threads only.
#include "TestSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/render/SlabRenderer.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/slab/SlabSet.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <memory>
#include <thread>

using namespace vdbslab;

namespace {

#if defined(__SANITIZE_THREAD__)
constexpr bool kThreadSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
constexpr bool kThreadSanitizer = true;
#else
constexpr bool kThreadSanitizer = false;
#endif
#else
constexpr bool kThreadSanitizer = false;
#endif

/// Under TSan: TBB runs each parallel loop on its calling thread (see the file comment).
std::unique_ptr<tbb::global_control> tbbForSanitizer()
{
    if (!kThreadSanitizer) return nullptr;
    return std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, 1);
}

struct Scene
{
    std::string assetPath;
    Asset asset;
    std::vector<Camera> cameras;
};

/// A 64^3 phantom written to disk (for the reading test) and four cameras along its centerline.
const Scene& scene()
{
    // Held until after the scene is destroyed at exit (statics die in reverse order): the
    // grids' destructors run parallel loops too (Tree::clear), after every test's own limit.
    static const std::unique_ptr<tbb::global_control> exitLimit = tbbForSanitizer();
    static const std::unique_ptr<Scene> s = [] {
        openvdb::initialize();
        auto sc = std::make_unique<Scene>();
        PhantomOptions po;
        po.dims = openvdb::Coord(64);
        const Phantom ph = makePhantom(po);
        sc->asset = buildAsset(ph.volume, segmentLumen(ph.volume));
        sc->assetPath = test::outputPath("concurrency.vdb");
        writeAsset(sc->asset, sc->assetPath);
        const std::vector<CameraPathPoint> path = computeCenterline(*sc->asset.lumen).paths.at(0);
        const std::vector<CameraPathPoint> inner(path.begin() + std::ptrdiff_t(path.size() / 8),
                                                 path.end() - std::ptrdiff_t(path.size() / 8));
        for (const CameraPathPoint& p : resamplePath(inner, 4))
            sc->cameras.push_back(Camera::lookAt(p.position, p.position + p.direction, p.up, 60.0, 48, 48));
        return sc;
    }();
    return *s;
}

void expectSameImages(const std::vector<Image>& a, const std::vector<Image>& b)
{
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
        EXPECT_EQ(a[i].rgba, b[i].rgba) << "frame " << i;
        EXPECT_EQ(a[i].depth, b[i].depth) << "frame " << i;
    }
}

} // namespace

TEST(Concurrency, SharedReferenceRendererInTwoThreads)
{
    const auto tbbLimit = tbbForSanitizer();
    const Scene& s = scene();
    const TransferFunction tf = TransferFunction::preset("ctc");
    std::vector<Image> alone;
    {
        ReferenceRenderer r(s.asset.density, tf);
        for (const Camera& c : s.cameras) alone.push_back(r.render(c));
    }
    // A fresh renderer: both threads race to build its skip structure (std::call_once).
    ReferenceRenderer shared(s.asset.density, tf);
    std::vector<Image> first, second;
    std::thread t1([&] {
        for (const Camera& c : s.cameras) first.push_back(shared.render(c));
    });
    std::thread t2([&] {
        for (auto it = s.cameras.rbegin(); it != s.cameras.rend(); ++it)
            second.insert(second.begin(), shared.render(*it));
    });
    t1.join();
    t2.join();
    expectSameImages(alone, first);
    expectSameImages(alone, second);
}

TEST(Concurrency, TwoSlabRenderersOnOneAssetInTwoThreads)
{
    const auto tbbLimit = tbbForSanitizer();
    const Scene& s = scene();
    SlabOptions so;
    so.thickness = 8;
    const auto sets = std::make_shared<const SlabSets>(buildSlabSets(*s.asset.lumen, so));
    SlabRenderOptions o;
    o.compositor = CompositorKind::Cpu; // GL contexts are per thread; the CPU path is the shared code
    o.warp = WarpMode::Mesh;
    auto make = [&] {
        return std::make_unique<SlabRenderer>(s.asset.density, s.asset.lumen, sets,
                                              TransferFunction::preset("ctc"), o);
    };
    std::vector<Image> alone;
    {
        auto r = make();
        for (const Camera& c : s.cameras) alone.push_back(r->render(c));
    }
    auto r1 = make(), r2 = make();
    std::vector<Image> first, second;
    std::thread t1([&] {
        for (const Camera& c : s.cameras) first.push_back(r1->render(c));
    });
    std::thread t2([&] {
        for (const Camera& c : s.cameras) second.push_back(r2->render(c));
    });
    t1.join();
    t2.join();
    expectSameImages(alone, first);
    expectSameImages(alone, second);
}

TEST(Concurrency, GlSlabRendererMovesBetweenThreads)
{
    // Mesa's llvmpipe is not instrumented either, and its own worker threads would be reported.
    if (kThreadSanitizer) GTEST_SKIP() << "the GL driver is not instrumented for ThreadSanitizer";
    const Scene& s = scene();
    SlabOptions so;
    so.thickness = 8;
    const auto sets = std::make_shared<const SlabSets>(buildSlabSets(*s.asset.lumen, so));
    SlabRenderOptions o;
    o.compositor = CompositorKind::Gl;
    auto make = [&] {
        return std::make_unique<SlabRenderer>(s.asset.density, s.asset.lumen, sets,
                                              TransferFunction::preset("ctc"), o);
    };
    std::unique_ptr<SlabRenderer> r;
    try {
        r = make();
    } catch (const Error& e) {
        GTEST_SKIP() << "no OpenGL 3.3 context here: " << e.what();
    }
    std::vector<Image> alone;
    for (const Camera& c : s.cameras) alone.push_back(r->render(c));
    // Made and first used on this thread, then two frames on each of two other threads in turn
    // (a thread pool's workers), then destroyed on a third: each call makes the headless context
    // current only while it runs. Before 2026-12-23 the second thread failed in eglMakeCurrent.
    std::vector<Image> moved(s.cameras.size());
    for (std::size_t i = 0; i < s.cameras.size(); ++i)
        std::thread([&] { moved[i] = r->render(s.cameras[i]); }).join();
    std::thread([&] { r.reset(); }).join();
    expectSameImages(alone, moved);

    // Two GL renderers side by side, each with its own context.
    auto r1 = make(), r2 = make();
    std::vector<Image> first, second;
    std::thread t1([&] {
        for (const Camera& c : s.cameras) first.push_back(r1->render(c));
    });
    std::thread t2([&] {
        for (auto it = s.cameras.rbegin(); it != s.cameras.rend(); ++it)
            second.insert(second.begin(), r2->render(*it));
    });
    t1.join();
    t2.join();
    expectSameImages(alone, first);
    expectSameImages(alone, second);
}

TEST(Concurrency, ReadAssetInTwoThreads)
{
    const auto tbbLimit = tbbForSanitizer();
    const Scene& s = scene();
    Asset a, b;
    std::thread t1([&] { a = readAsset(s.assetPath); });
    std::thread t2([&] { b = readAsset(s.assetPath); });
    t1.join();
    t2.join();
    for (const Asset* x : {&a, &b}) {
        ASSERT_TRUE(x->density && x->lumen);
        EXPECT_EQ(x->lumen->activeVoxelCount(), s.asset.lumen->activeVoxelCount());
        EXPECT_EQ(x->density->activeVoxelCount(), s.asset.density->activeVoxelCount());
        EXPECT_EQ(x->segments.size(), s.asset.segments.size());
    }
    // Same images from both copies and from the asset in memory.
    const TransferFunction tf = TransferFunction::preset("ctc");
    const Image fromMemory = ReferenceRenderer(s.asset.density, tf).render(s.cameras[0]);
    const Image fromA = ReferenceRenderer(a.density, tf).render(s.cameras[0]);
    const Image fromB = ReferenceRenderer(b.density, tf).render(s.cameras[0]);
    EXPECT_EQ(fromA.rgba, fromB.rgba);
    // The asset stores density as half floats: equal to memory within half precision's effect.
    EXPECT_LE(maxRgbaDifference(fromMemory, fromA), 2.0f / 255.0f);
}
