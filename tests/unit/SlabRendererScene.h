// The slab renderer's test scene and helpers (test_SlabRenderer*.cpp, one executable): the 128^3
// phantom with six views along its centerline and their exact frames, built once.
#pragma once

#include "TestSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/render/ImageMetrics.h>
#include <vdbslab/render/SlabRenderer.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include <gtest/gtest.h>

#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

namespace vdbslab::test_slab {

struct Scene
{
    Asset asset;
    std::shared_ptr<const SlabSets> sets;
    std::vector<Camera> cameras;
    std::vector<Image> reference;
};

/// The 128^3 phantom, its slab sets, six cameras along its centerline and their exact frames.
inline const Scene& scene()
{
    static const std::unique_ptr<Scene> s = [] {
        openvdb::initialize();
        auto sc = std::make_unique<Scene>();
        PhantomOptions po;
        po.dims = openvdb::Coord(128);
        const Phantom ph = makePhantom(po);
        sc->asset = buildAsset(ph.volume, segmentLumen(ph.volume));
        SlabOptions so;
        so.thickness = 8;
        sc->sets = std::make_shared<const SlabSets>(buildSlabSets(*sc->asset.lumen, so));
        const Centerline cl = computeCenterline(*sc->asset.lumen);
        const std::vector<CameraPathPoint> path = cl.paths.at(0);
        // Skip the path's very ends (the camera would face the closing wall from 1 mm).
        std::vector<CameraPathPoint> inner(path.begin() + std::ptrdiff_t(path.size() / 10),
                                           path.end() - std::ptrdiff_t(path.size() / 10));
        for (const CameraPathPoint& p : resamplePath(inner, 6))
            sc->cameras.push_back(Camera::lookAt(p.position, p.position + p.direction, p.up, 60.0, 128, 128));
        ReferenceRenderer ref(sc->asset.density, TransferFunction::preset("ctc"));
        for (const Camera& c : sc->cameras) sc->reference.push_back(ref.render(c));
        return sc;
    }();
    return *s;
}

/// The paper's method on the CPU compositor: what the tests of one feature start from.
inline SlabRenderOptions cpuOptions(WarpMode warp)
{
    SlabRenderOptions o = SlabRenderOptions{}.paperMethod();
    o.warp = warp;
    o.compositor = CompositorKind::Cpu;
    return o;
}

inline std::unique_ptr<SlabRenderer> makeRenderer(const SlabRenderOptions& o)
{
    const Scene& s = scene();
    return std::make_unique<SlabRenderer>(s.asset.density, s.asset.lumen, s.sets,
                                          TransferFunction::preset("ctc"), o);
}

/// The renderer of `o` on the GL compositor, or null where no OpenGL 3.3 context opens (`why`
/// then says so, for the test's skip message).
inline std::unique_ptr<SlabRenderer> makeGlRenderer(SlabRenderOptions o, std::string& why)
{
    o.compositor = CompositorKind::Gl;
    try {
        return makeRenderer(o);
    } catch (const Error& e) {
        why = std::string("no OpenGL 3.3 context here: ") + e.what();
        return nullptr;
    }
}

/// Worst PSNR and SSIM over the scene's cameras.
inline ImageError worstError(SlabRenderer& r, const char* name)
{
    const Scene& s = scene();
    ImageError worst{INFINITY, 1.0, 0.0, 0.0};
    for (std::size_t i = 0; i < s.cameras.size(); ++i) {
        const Image img = r.render(s.cameras[i]);
        EXPECT_FALSE(hasNaN(img));
        const ImageError e = compareImages(img, s.reference[i]);
        worst.psnrDb = std::min(worst.psnrDb, e.psnrDb);
        worst.ssim = std::min(worst.ssim, e.ssim);
        worst.maxAbs = std::max(worst.maxAbs, e.maxAbs);
        worst.fractionOff4 = std::max(worst.fractionOff4, e.fractionOff4);
    }
    std::printf("[ measured ] %-8s worst PSNR %.2f dB, worst SSIM %.4f, max |d| %.3f, off>4/255 %.1f %%\n",
                name, worst.psnrDb, worst.ssim, worst.maxAbs, 100.0 * worst.fractionOff4);
    return worst;
}

/// 48^2 cameras at `eye` turning from +z to +x in 5 degree steps: the slab set switches once,
/// past 45 + 8 degrees.
inline std::vector<Camera> turnInPlace(const openvdb::Vec3d& eye)
{
    std::vector<Camera> turn;
    for (int deg = 0; deg <= 90; deg += 5) {
        const double a = deg * M_PI / 180.0;
        turn.push_back(
            Camera::lookAt(eye, eye + openvdb::Vec3d(std::sin(a), 0, std::cos(a)), {0, 1, 0}, 60, 48, 48));
    }
    return turn;
}

/// The in-place turn at the third scene camera, a plain CPU mesh renderer and one whose options
/// `change` alters.
struct TurnComparison
{
    std::vector<Camera> turn;
    std::unique_ptr<SlabRenderer> plain, changed;
};

template <class Change> TurnComparison turnComparison(Change change)
{
    SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
    TurnComparison c{turnInPlace(scene().cameras[2].eye), makeRenderer(o), nullptr};
    change(o);
    c.changed = makeRenderer(o);
    return c;
}

} // namespace vdbslab::test_slab
