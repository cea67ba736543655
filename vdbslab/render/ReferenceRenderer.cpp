// vdbslab: the exact reference ray caster (method in include/vdbslab/render/ReferenceRenderer.h).
//
// Emission-absorption front-to-back compositing (Levoy 1988) over 32x32 pixel tiles (TBB); the
// per-ray march, exact empty-space skipping by proximity-cloud leaps (Cohen & Sheffer 1994) and
// cell occupancy bits is in RayContext.h, the acceleration structure in SkipStructure.h, the
// 8x8 ray packets' set-up and common start (a beam through the air, Reshetov et al. 2005) in
// RayPacket.h and RayBeam.h. Why it
// is exact: skipping only decides which lattice samples to evaluate; every skipped sample is
// provably classified zero, so the composited sums are the same floats as `exhaustive`.
#include <vdbslab/render/ReferenceRenderer.h>

#include "render/FrameCheck.h"
#include "render/RayContext.h"
#include "render/RayPacket.h"
#include "render/SkipStructure.h"
#include "render/Upsample.h"

#include <tbb/blocked_range.h>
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

} // namespace

ReferenceRenderer::ReferenceRenderer(openvdb::FloatGrid::ConstPtr density, TransferFunction transferFunction,
                                     ShadingParameters shading)
    : mGrid(std::move(density)), mTf(std::move(transferFunction)), mShading(shading)
{
    if (!mGrid) throw Error("reference renderer: no density grid");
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

void ReferenceRenderer::renderTile(const RaySource& rays, const ReferenceRenderOptions& opt,
                                   const SkipStructure* skip, int tx0, int ty0, int tx1, int ty1,
                                   Image& image, ReferenceRenderStats& stats) const
{
    TrilinearSampler sampler(mGrid->tree());
    const double step = opt.stepVoxels * mVoxelMm;
    const float stepRatio = float(opt.stepVoxels / mTf.referenceStepVoxels());
    const bool beams = skip && opt.beamSkipping;
    // One packet of 8 x 8 rays at a time (RayPacket.h): set up, given a common start by its
    // beams, then each ray marched on its own from its leaf's start.
    using render_detail::RayPacket;
    RayPacket packet;
    for (int py = ty0; py < ty1; py += RayPacket::kSide) {
        for (int px = tx0; px < tx1; px += RayPacket::kSide) {
            packet.setUp(rays, px, py, std::min(tx1, px + RayPacket::kSide),
                         std::min(ty1, py + RayPacket::kSide), mWorldToIndex, mIndexBounds, step);
            const int n = packet.n;
            if (beams) packet.startFromBeams(*skip);
            // The march: rays in the arrays' order (k), two at a time where both are inside and
            // skipping (RayContext::marchSkippingPair); each ray's result is its own.
            auto context = [&](int k) {
                const RayPacket::Ray& r = packet.at(k);
                return RayContext(*this, sampler, skip, r.o, r.d, r.ray.direction, r.tNear, step, r.ray.tMin,
                                  stepRatio, opt.terminationAlpha, opt.shading);
            };
            auto place = [&](RayContext& rc, int k) {
                const RayPacket::Ray& r = packet.at(k);
                rc.normals = opt.normals;
                rc.tClip0 = r.t0;
                for (int a = 0; a < 3; ++a)
                    rc.a[a] = packet.la[a][k], rc.s[a] = packet.ls[a][k], rc.invS[a] = packet.li[a][k];
                rc.kBegin = r.kBegin;
                rc.kEnd = r.kEnd;
                // One sample before the beam's end as well: its rounding never skips one.
                if (r.tBeam > r.tFirst)
                    rc.kBegin =
                        std::max(rc.kBegin, render_detail::ceilToLong((r.tBeam - rc.tNear) / step) - 1);
            };
            auto finish = [&](RayContext& rc, int k) {
                rc.lightPending();
                const int x = px + packet.slot[k] % RayPacket::kSide,
                          y = py + packet.slot[k] / RayPacket::kSide;
                float* out = image.pixel(x, y);
                out[0] = rc.rgb[0], out[1] = rc.rgb[1], out[2] = rc.rgb[2], out[3] = rc.alpha;
                image.depth[image.index(x, y)] = rc.depth;
                if (opt.normals) std::copy(rc.nsum, rc.nsum + 3, image.normal.data() + 3 * image.index(x, y));
                ++stats.rays;
                stats.samples += rc.samples;
                stats.shadedSamples += rc.shaded;
                stats.terminatedRays += rc.terminated ? 1 : 0;
                stats.leaps += rc.leaps;
                stats.cellTests += rc.cellTests;
            };
            int waiting = -1; // an inside ray waiting for a second one
            for (int k = 0; k < n; ++k) {
                RayContext rc = context(k);
                if (!packet.at(k).inside) { // nothing to march: the empty pixel
                    finish(rc, k);
                    continue;
                }
                place(rc, k);
                if (!skip) {
                    rc.marchExhaustive();
                    finish(rc, k);
                } else if (waiting < 0) {
                    waiting = k;
                } else {
                    RayContext first = context(waiting);
                    place(first, waiting);
                    RayContext::marchSkippingPair(first, rc);
                    finish(first, waiting), finish(rc, k);
                    waiting = -1;
                }
            }
            if (waiting >= 0) {
                RayContext rc = context(waiting);
                place(rc, waiting);
                rc.marchSkipping();
                finish(rc, waiting);
            }
        }
    }
}

void ReferenceRenderOptions::validate() const
{
    if (!(stepVoxels > 0.0) || !std::isfinite(stepVoxels) || stepVoxels > 1e3)
        throw Error("reference renderer: step must be in (0, 1000] voxels");
    if (tileSize < 1) throw Error("reference renderer: tile size must be >= 1");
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

Image ReferenceRenderer::renderRays(int width, int height, const RaySource& rays,
                                    const ReferenceRenderOptions& opt, ReferenceRenderStats* stats) const
{
    if (width < 1 || height < 1 || width > 65536 || height > 65536)
        throw Error("reference renderer: image size must be in 1..65536");
    opt.validate();
    const SkipStructure* skip = opt.exhaustive || mIndexBounds.empty() ? nullptr : &skipStructure();
    checkInterrupt(opt.interrupter);

    Image image(width, height);
    if (opt.normals) image.normal.assign(std::size_t(width) * std::size_t(height) * 3, 0.0f);
    const int ts = opt.tileSize;
    const int ntx = (width + ts - 1) / ts, nty = (height + ts - 1) / ts;
    const int ntiles = ntx * nty;
    // Per-tile statistics summed in tile order afterwards: nothing depends on scheduling.
    std::vector<ReferenceRenderStats> tileStats(static_cast<std::size_t>(ntiles));
    std::mutex interruptMutex;
    auto body = [&](int tile) {
        if (opt.interrupter) {
            std::lock_guard<std::mutex> lock(interruptMutex); // interrupters need not be thread-safe
            checkInterrupt(opt.interrupter);
        }
        const int tx = tile % ntx, ty = tile / ntx;
        renderTile(rays, opt, skip, tx * ts, ty * ts, std::min(width, (tx + 1) * ts),
                   std::min(height, (ty + 1) * ts), image, tileStats[std::size_t(tile)]);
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
    return image;
}

} // namespace vdbslab
