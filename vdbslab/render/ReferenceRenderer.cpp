// vdbslab: the exact reference ray caster (method in include/vdbslab/render/ReferenceRenderer.h).
//
// Emission-absorption front-to-back compositing (Levoy 1988) over 32x32 pixel tiles (TBB); the
// per-ray march, exact empty-space skipping by proximity-cloud leaps (Cohen & Sheffer 1994) and
// cell occupancy bits is in RayContext.h, the acceleration structure in SkipStructure.h, the
// 8x8 ray packets' set-up and common start (a beam through the air, Reshetov et al. 2005) in
// RayPacket.h and RayBeam.h, a tile's rays in ReferenceTile.h (built twice: here for the
// baseline, in ReferenceTileAvx2.cpp for AVX2, picked at run time). Why it is exact: skipping only decides
// which lattice samples to evaluate; every skipped sample is provably classified zero, so the composited sums
// are the same floats as `exhaustive`.
#include <vdbslab/render/ReferenceRenderer.h>

#include "render/FrameCheck.h"
#include "render/ReferenceTile.h"
#include "render/SkipStructure.h"
#include "render/Upsample.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

namespace vdbslab {

using render_detail::TrilinearSampler;

namespace {

/// The camera's pinhole or orthographic rays, one per pixel.
class CameraRays final : public ReferenceRenderer::RaySource
{
public:
    explicit CameraRays(const Camera& camera) : mGen(camera) {}
    CameraRay ray(int x, int y) const override { return mGen.generate(x + 0.5, y + 0.5); }
    void rayRow(int x0, int y, int n, CameraRay* out) const override
    {
        mGen.generateRow(x0 + 0.5, y + 0.5, n, out);
    }

private:
    RayGenerator mGen;
};

/// True where this build has the AVX2 march and the CPU (and the OS, for the AVX state) supports
/// AVX2.
bool avx2Tiles()
{
#if defined(VDBSLAB_HAVE_AVX2_TILES)
    static const bool has = [] {
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx2") != 0;
    }();
    return has;
#else
    return false;
#endif
}

} // namespace

#if defined(VDBSLAB_HAVE_AVX2_TILES)
// Instantiated in ReferenceTileAvx2.cpp only (under its AVX2 target), never here.
extern template void
ReferenceRenderer::renderTile<render_detail::Avx2Isa>(const RaySource&, const ReferenceRenderOptions&,
                                                      const SkipStructure*, int, int, int, int, Image&,
                                                      ReferenceRenderStats&, TileScratch&) const;
#endif

const char* ReferenceRenderer::marchInstructionSet()
{
    return avx2Tiles() ? "avx2" : "baseline";
}

ReferenceRenderer::ReferenceRenderer(openvdb::FloatGrid::ConstPtr density, TransferFunction transferFunction,
                                     ShadingParameters shading)
    : mGrid(std::move(density)), mTf(std::move(transferFunction)), mShading(shading)
{
    if (!mGrid) throw Error("reference renderer: no density grid");
    // NaN here would give NaN frames, seen only by the debug builds' frame check.
    for (const float k : {shading.ambient, shading.diffuse, shading.specular})
        if (!(k >= 0.0f && k <= 100.0f))
            throw Error("reference renderer: shading coefficients must be in [0, 100]");
    if (!(shading.shininess >= 0.0f && shading.shininess <= 1e4f))
        throw Error("reference renderer: shininess must be in [0, 10000]");
    const openvdb::math::Transform& xf = mGrid->transform();
    if (!xf.isLinear()) throw Error("reference renderer: density grid transform is not affine");
    mIndexToWorld = xf.baseMap()->getAffineMap()->getMat4();
    mWorldToIndex = mIndexToWorld.inverse();
    // Row-vector convention: index = world * W, so d f / d world_i = sum_j W(i, j) g_j.
    mGradientToWorld = mWorldToIndex.getMat3();
    const openvdb::Vec3d vs = xf.voxelSize();
    mVoxelMm = std::min({vs[0], vs[1], vs[2]});
    if (!(mVoxelMm > 0.0) || !std::isfinite(mVoxelMm))
        throw Error("reference renderer: degenerate voxel size");

    // Data bounds: every leaf and every tile whose value is not the background; the trilinear
    // interpolant differs from the background up to one voxel beyond them.
    const openvdb::FloatTree& tree = mGrid->tree();
    openvdb::CoordBBox bbox;
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) bbox.expand(leaf->getNodeBoundingBox());
    auto it = tree.cbeginValueAll();
    it.setMaxDepth(openvdb::FloatTree::RootNodeType::LEVEL - 1); // tiles only, not voxels
    const float bg = tree.background();
    for (; it; ++it) {
        const float v = it.getValue();
        if (!it.isVoxelValue() && !(v == bg)) bbox.expand(it.getBoundingBox());
    }
    if (!bbox.empty())
        mIndexBounds = openvdb::BBoxd(bbox.min().asVec3d() - openvdb::Vec3d(1.0),
                                      bbox.max().asVec3d() + openvdb::Vec3d(1.0));
}

ReferenceRenderer::~ReferenceRenderer() = default;

const ReferenceRenderer::SkipStructure& ReferenceRenderer::skipStructure() const
{
    std::call_once(mSkipOnce, [this] {
        mSkip = std::make_unique<SkipStructure>(mGrid->tree(), mTf, mIndexBounds, nullptr);
    });
    return *mSkip;
}

double ReferenceRenderer::occupiedBrickFraction() const
{
    return skipStructure().occupiedFraction();
}

std::size_t ReferenceRenderer::accelerationBytes() const
{
    return skipStructure().bytes();
}

void ReferenceRenderOptions::validate() const
{
    if (!(stepVoxels > 0.0) || !std::isfinite(stepVoxels) || stepVoxels > 1e3)
        throw Error("reference renderer: step must be in (0, 1000] voxels");
    if (tileSize < 1 || tileSize > 4096) throw Error("reference renderer: tile size must be in 1..4096");
    if (!(terminationAlpha > 0.0f && terminationAlpha <= 1.0f))
        throw Error("reference renderer: termination alpha must be in (0, 1]");
    if (pixelPitch < 1 || pixelPitch > 16) throw Error("reference renderer: pixel pitch must be in 1..16");
    if (!(refineThreshold >= 0.0f && refineThreshold <= 1.0f))
        throw Error("reference renderer: refine threshold must be in [0, 1]");
}

Image ReferenceRenderer::render(const Camera& camera, const ReferenceRenderOptions& opt,
                                ReferenceRenderStats* stats) const
{
    camera.validate();
    opt.validate();
    if (opt.normals && opt.pixelPitch != 1)
        throw Error("reference renderer: normals are written at pixel pitch 1 only");
    if (opt.pixelPitch == 1) return renderRays(camera.width, camera.height, CameraRays(camera), opt, stats);
    const RayGenerator gen(camera);
    return render_detail::renderPitched(
        *this, camera.width, camera.height, opt.pixelPitch,
        [&gen](double px, double py) { return gen.generate(px, py); }, opt, stats);
}

void ReferenceRenderer::renderInto(const Camera& camera, const ReferenceRenderOptions& opt, Image& frame,
                                   ReferenceRenderStats* stats) const
{
    camera.validate();
    opt.validate();
    if (opt.pixelPitch != 1) {
        frame = render(camera, opt, stats);
        return;
    }
    renderRaysInto(camera.width, camera.height, CameraRays(camera), opt, stats, frame);
}

Image ReferenceRenderer::renderRays(int width, int height, const RaySource& rays,
                                    const ReferenceRenderOptions& opt, ReferenceRenderStats* stats) const
{
    Image image;
    renderRaysInto(width, height, rays, opt, stats, image);
    return image;
}

void ReferenceRenderer::renderRaysInto(int width, int height, const RaySource& rays,
                                       const ReferenceRenderOptions& opt, ReferenceRenderStats* stats,
                                       Image& image) const
{
    if (width < 1 || height < 1 || width > 65536 || height > 65536)
        throw Error("reference renderer: image size must be in 1..65536");
    opt.validate();
    const SkipStructure* skip = opt.exhaustive || mIndexBounds.empty() ? nullptr : &skipStructure();
    checkInterrupt(opt.interrupter);

    // Every pixel's rgba and depth (and normal) is written by its tile: a reused image needs no
    // clearing.
    const std::size_t pixels = std::size_t(width) * std::size_t(height);
    if (image.width != width || image.height != height || image.rgba.size() != 4 * pixels ||
        image.depth.size() != pixels)
        image = Image(width, height);
    if (opt.normals)
        image.normal.resize(3 * pixels);
    else
        image.normal.clear();
    auto tileRenderer = &ReferenceRenderer::renderTile<render_detail::BaselineIsa>;
#if defined(VDBSLAB_HAVE_AVX2_TILES)
    if (opt.cpuDispatch && avx2Tiles()) tileRenderer = &ReferenceRenderer::renderTile<render_detail::Avx2Isa>;
#endif
    const int ts = opt.tileSize;
    const int ntx = (width + ts - 1) / ts, nty = (height + ts - 1) / ts;
    const int ntiles = ntx * nty;
    // Per-tile statistics summed in tile order afterwards: nothing depends on scheduling.
    std::vector<ReferenceRenderStats> tileStats(static_cast<std::size_t>(ntiles));
    std::mutex interruptMutex;
    tbb::enumerable_thread_specific<TileScratch> scratch; // one per thread of this call
    auto body = [&](int tile) {
        if (opt.interrupter) {
            std::lock_guard<std::mutex> lock(interruptMutex); // interrupters need not be thread-safe
            checkInterrupt(opt.interrupter);
        }
        const int tx = tile % ntx, ty = tile / ntx;
        (this->*tileRenderer)(rays, opt, skip, tx * ts, ty * ts, std::min(width, (tx + 1) * ts),
                              std::min(height, (ty + 1) * ts), image, tileStats[std::size_t(tile)],
                              scratch.local());
    };
    if (opt.threaded) {
        tbb::parallel_for(tbb::blocked_range<int>(0, ntiles, 1), [&](const tbb::blocked_range<int>& r) {
            for (int t = r.begin(); t != r.end(); ++t) body(t);
        });
    } else {
        for (int t = 0; t < ntiles; ++t) body(t);
    }
    if (stats) {
        *stats = {};
        for (const ReferenceRenderStats& s : tileStats) *stats += s;
    }
    render_detail::checkFrame(image, "reference renderer");
}

} // namespace vdbslab
