// vdbslab: the exact reference ray caster (method in include/vdbslab/render/ReferenceRenderer.h).
//
// Emission-absorption front-to-back compositing (Levoy 1988) over 32x32 pixel tiles (TBB); the
// per-ray march, exact empty-space skipping by proximity-cloud leaps (Cohen & Sheffer 1994) and
// cell occupancy bits is in RayContext.h, the acceleration structure in SkipStructure.h, the
// packets' common start (a beam through the air, Reshetov et al. 2005) in RayBeam.h. Why it
// is exact: skipping only decides which lattice samples to evaluate; every skipped sample is
// provably classified zero, so the composited sums are the same floats as `exhaustive`.
#include <vdbslab/render/ReferenceRenderer.h>

#include "render/FrameCheck.h"
#include "render/RayBeam.h"
#include "render/RayContext.h"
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
    // One packet of kPacket x kPacket rays at a time: set up and clipped, then a common start
    // found by their beam (RayBeam.h), refined by the beams of its quarters down to kLeaf x
    // kLeaf rays, and down to 2 x 2 where a beam grew too wide; then each ray is marched on its
    // own from its leaf's start.
    constexpr int kPacket = 8, kLeaf = 4;
    struct PacketRay
    {
        CameraRay ray;
        openvdb::Vec3d o, d;
        double tNear = 0, t0 = 0, t1 = 0; ///< lattice origin, clipped range
        long kBegin = 0, kEnd = 0;        ///< lattice samples in the range
        double tFirst = 0;                ///< its depth
        double tBeam = -INFINITY;         ///< every sample of the ray before it is transparent
        bool inside = false;
    };
    PacketRay pr[kPacket * kPacket];
    // Beams of the square [x0, x0 + size) x [y0, y0 + size) of the packet (local, clipped to
    // w x h), each from where its parent's ended.
    auto refine = [&](auto& self, int x0, int y0, int size, int w, int h, double tFrom) -> void {
        openvdb::Vec3d bo[kPacket * kPacket], bd[kPacket * kPacket];
        int inside = 0;
        double tStart = INFINITY, tEnd = -INFINITY;
        for (int y = y0; y < std::min(h, y0 + size); ++y)
            for (int x = x0; x < std::min(w, x0 + size); ++x) {
                const PacketRay& r = pr[y * kPacket + x];
                if (!r.inside) continue;
                bo[inside] = r.o, bd[inside] = r.d, ++inside;
                tStart = std::min(tStart, r.tFirst), tEnd = std::max(tEnd, r.t1);
            }
        if (inside == 0) return;
        const double t0 = std::max(tFrom, tStart);
        double t = t0;
        bool tooWide = false;
        if (inside > 1)
            t = render_detail::RayBeam::around(bo, bd, inside).transparentUntil(*skip, t0, tEnd, &tooWide);
        // Narrower beams where this one grew too wide on the way; one too wide from its start
        // (parallel rays spread over more than a cell) is left to the rays.
        if (size > kLeaf || (tooWide && t > t0 && size > 2)) {
            const int half = size / 2;
            for (int q = 0; q < 4; ++q) self(self, x0 + (q & 1) * half, y0 + (q >> 1) * half, half, w, h, t);
            return;
        }
        for (int y = y0; y < std::min(h, y0 + size); ++y)
            for (int x = x0; x < std::min(w, x0 + size); ++x) pr[y * kPacket + x].tBeam = t;
    };
    openvdb::Vec3d lastOrigin(NAN), lastO(NAN);
    for (int py = ty0; py < ty1; py += kPacket) {
        for (int px = tx0; px < tx1; px += kPacket) {
            const int x1 = std::min(tx1, px + kPacket), y1 = std::min(ty1, py + kPacket);
            // Set-up: each ray, its index-space line, its clip to the data bounds (Kay-Kajiya slabs)
            // and its lattice range. The clip and the range run in loops over the packet that the
            // compiler vectorizes (their 8 divisions per ray two per instruction: a third of the
            // set-up, which was a fifth of a frame), each value by the same operations as one
            // ray at a time, so the bits do not change.
            constexpr int kRays = kPacket * kPacket;
            int n = 0, slot[kRays];
            alignas(16) double O[3][kRays], W[3][kRays], D[3][kRays], T0[kRays], T1[kRays], TN[kRays],
                miss[kRays];
            for (int y = py; y < y1; ++y) {
                CameraRay row[kPacket];
                rays.rayRow(px, y, x1 - px, row);
                for (int x = px; x < x1; ++x, ++n) {
                    PacketRay& r = pr[(y - py) * kPacket + (x - px)];
                    r.ray = row[x - px];
                    // A pinhole's rays share their origin: its transform is the previous ray's
                    // when the bits are the same.
                    if (std::memcmp(&r.ray.origin, &lastOrigin, sizeof(lastOrigin)) != 0)
                        lastOrigin = r.ray.origin, lastO = mWorldToIndex.transform(r.ray.origin);
                    r.o = lastO;
                    r.tBeam = -INFINITY;
                    r.tNear = std::isnan(r.ray.tLattice) ? r.ray.tMin : r.ray.tLattice;
                    slot[n] = (y - py) * kPacket + (x - px);
                    for (int a = 0; a < 3; ++a) O[a][n] = r.o[a], W[a][n] = r.ray.direction[a];
                    T0[n] = r.ray.tMin, T1[n] = r.ray.tMax, TN[n] = r.tNear, miss[n] = 0.0;
                }
            }
            // Index-space directions: Mat4d::transform3x3's sums, in its order.
            const double* m = mWorldToIndex.asPointer();
            for (int a = 0; a < 3; ++a)
                for (int k = 0; k < n; ++k)
                    D[a][k] = W[0][k] * m[a] + W[1][k] * m[4 + a] + W[2][k] * m[8 + a];
            for (int k = 0; k < n; ++k) pr[slot[k]].d = openvdb::Vec3d(D[0][k], D[1][k], D[2][k]);
            const bool bounded = !mIndexBounds.empty();
            if (bounded)
                for (int a = 0; a < 3; ++a) {
                    const double lo = mIndexBounds.min()[a], hi = mIndexBounds.max()[a];
                    for (int k = 0; k < n; ++k) {
                        // An axis the ray is parallel to (d = 0: ta, tb infinite or NaN, unused)
                        // only tells whether it misses.
                        const double o = O[a][k], d = D[a][k];
                        const double ta = (lo - o) / d, tb = (hi - o) / d;
                        const double tIn = ta > tb ? tb : ta, tOut = ta > tb ? ta : tb;
                        // Bitwise, not short-circuit: every comparison is made, so the loop has
                        // no branches to keep it from vectorizing.
                        const bool flat = d == 0.0;
                        miss[k] = (flat & ((o < lo) | (o > hi))) ? 1.0 : miss[k];
                        T0[k] = (!flat & (T0[k] < tIn)) ? tIn : T0[k];   // std::max(t0, tIn)
                        T1[k] = (!flat & (tOut < T1[k])) ? tOut : T1[k]; // std::min(t1, tOut)
                    }
                }
            alignas(16) double QB[kRays], QE[kRays];
            for (int k = 0; k < n; ++k) QB[k] = (T0[k] - TN[k]) / step, QE[k] = (T1[k] - TN[k]) / step;
            // The lattice of each ray (RayContext::a, s, invS): a = o + tNear d, s = step d.
            alignas(16) double LA[3][kRays], LS[3][kRays], LI[3][kRays];
            for (int a = 0; a < 3; ++a) {
                for (int k = 0; k < n; ++k)
                    LA[a][k] = O[a][k] + TN[k] * D[a][k], LS[a][k] = step * D[a][k],
                    LI[a][k] = 1.0 / LS[a][k];
                for (int k = 0; k < n; ++k) LI[a][k] = LS[a][k] != 0.0 ? LI[a][k] : 0.0;
            }
            for (int k = 0; k < n; ++k) {
                PacketRay& r = pr[slot[k]];
                r.t0 = T0[k], r.t1 = T1[k];
                r.inside = bounded && miss[k] == 0.0 && T0[k] < T1[k];
                if (!r.inside) continue;
                r.kBegin = render_detail::ceilToLong(QB[k]);
                r.kEnd = std::max(r.kBegin, render_detail::ceilToLong(QE[k]));
                r.tFirst = r.tNear + double(r.kBegin) * step;
            }
            if (beams) refine(refine, 0, 0, kPacket, x1 - px, y1 - py, -INFINITY);
            // The march: rays in the arrays' order (k), two at a time where both are inside and
            // skipping (RayContext::marchSkippingPair); each ray's result is its own.
            auto context = [&](int k) {
                const PacketRay& r = pr[slot[k]];
                return RayContext(*this, sampler, skip, r.o, r.d, r.ray.direction, r.tNear, step, r.ray.tMin,
                                  stepRatio, opt.terminationAlpha, opt.shading);
            };
            auto place = [&](RayContext& rc, int k) {
                const PacketRay& r = pr[slot[k]];
                rc.normals = opt.normals;
                rc.tClip0 = r.t0;
                for (int a = 0; a < 3; ++a) rc.a[a] = LA[a][k], rc.s[a] = LS[a][k], rc.invS[a] = LI[a][k];
                rc.kBegin = r.kBegin;
                rc.kEnd = r.kEnd;
                // One sample before the beam's end as well: its rounding never skips one.
                if (r.tBeam > r.tFirst)
                    rc.kBegin =
                        std::max(rc.kBegin, render_detail::ceilToLong((r.tBeam - rc.tNear) / step) - 1);
            };
            auto finish = [&](RayContext& rc, int k) {
                rc.lightPending();
                const int x = px + slot[k] % kPacket, y = py + slot[k] / kPacket;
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
                if (!pr[slot[k]].inside) { // nothing to march: the empty pixel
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
