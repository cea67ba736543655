// vdbslab (internal): slab image projection and ray casting (see SlabImage.h).
#include "render/SlabImage.h"
#include "render/Upsample.h"

#include <vdbslab/util/Error.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <utility>

namespace vdbslab::render_detail {

namespace {

constexpr double kDegToRad = M_PI / 180.0;

int quantizeSlope(double slope, double stepDeg)
{
    const double maxAngle = std::atan(kMaxSlabSlope) / kDegToRad;
    const double angle = std::clamp(std::atan(slope) / kDegToRad, -maxAngle, maxAngle);
    return int(std::lround(angle / stepDeg));
}

double slopeOf(int index, double stepDeg)
{
    return std::clamp(std::tan(index * stepDeg * kDegToRad), -kMaxSlabSlope, kMaxSlabSlope);
}

std::uint32_t toByte(float x)
{
    return std::uint32_t(std::lround(std::clamp(x, 0.0f, 1.0f) * 255.0f));
}

/// Rays of one slab image: origins on the front face, one direction, clipped to the sub-volume.
class SlabRays final : public ReferenceRenderer::RaySource
{
public:
    SlabRays(const SlabProjection& p, const openvdb::math::Transform& xf) : mP(p)
    {
        mOrigin = xf.indexToWorld(p.point(0, 0, 0));
        mStepX = xf.indexToWorld(p.point(1, 0, 0)) - mOrigin;
        mStepY = xf.indexToWorld(p.point(0, 1, 0)) - mOrigin;
        const openvdb::Vec3d dw = xf.indexToWorld(p.point(0, 0, 1)) - mOrigin;
        mMmPerLambda = dw.length();
        mDir = dw / mMmPerLambda;
    }

    CameraRay ray(int x, int y) const override
    {
        CameraRay r;
        r.origin = mOrigin + double(x) * mStepX + double(y) * mStepY;
        r.direction = mDir;
        r.tLattice = 0.0;
        // Depth range inside the sub-volume: w gives [0, thickness]; u and v clip further.
        double l0 = 0.0, l1 = mP.thickness;
        const double pu = mP.u0 + x * mP.h, pv = mP.v0 + y * mP.h;
        clipAxis(pu, mP.qu, mP.clip.min()[mP.u], mP.clip.max()[mP.u], l0, l1);
        clipAxis(pv, mP.qv, mP.clip.min()[mP.v], mP.clip.max()[mP.v], l0, l1);
        if (l0 >= l1) l0 = l1 = 0.0; // misses the sub-volume: an empty interval
        r.tMin = l0 * mMmPerLambda;
        r.tMax = l1 * mMmPerLambda;
        return r;
    }

    double mmPerLambda() const { return mMmPerLambda; }

private:
    static void clipAxis(double p, double q, double lo, double hi, double& l0, double& l1)
    {
        if (q == 0.0) {
            if (p < lo || p > hi) l1 = l0 - 1.0;
            return;
        }
        double a = (lo - p) / q, b = (hi - p) / q;
        if (a > b) std::swap(a, b);
        l0 = std::max(l0, a), l1 = std::min(l1, b);
    }

    SlabProjection mP;
    openvdb::Vec3d mOrigin, mStepX, mStepY, mDir;
    double mMmPerLambda = 1.0;
};

/// A camera ray restricted to an index-space box; the lattice stays where the camera puts it.
CameraRay clipRay(CameraRay r, const openvdb::math::Transform& xf, const openvdb::BBoxd& clip)
{
    r.tLattice = r.tMin;
    const openvdb::Vec3d o = xf.worldToIndex(r.origin);
    const openvdb::Vec3d d = xf.worldToIndex(r.origin + r.direction) - o; // affine: t is kept
    double t0 = r.tMin, t1 = r.tMax;
    for (int a = 0; a < 3 && t0 < t1; ++a) {
        if (d[a] == 0.0) {
            if (o[a] < clip.min()[a] || o[a] > clip.max()[a]) t1 = t0;
            continue;
        }
        double ta = (clip.min()[a] - o[a]) / d[a], tb = (clip.max()[a] - o[a]) / d[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta), t1 = std::min(t1, tb);
    }
    r.tMin = t0;
    r.tMax = std::max(t0, t1);
    return r;
}

/// Does the union of the next layer's slab boxes (towards `side`), grown by `margin` in-plane,
/// hold every column of slab s's region? Then the wall beyond s's face is in their sub-volumes.
bool faceCovered(const SlabSet& set, std::uint32_t s, int side, int margin)
{
    const Slab& slab = set.slabs[s];
    const std::int64_t next = std::int64_t(slab.layer) + side - set.firstLayer;
    if (next < 0 || next >= set.layerCount()) return false;
    const int w = set.axis, u = slabAxisU(w), v = slabAxisV(w);
    // The next layer's slice next to the plane; a box further from it than the margin leaves the
    // wall at the plane outside its sub-volume.
    const std::int64_t nearSlice = side > 0 ? (std::int64_t(slab.layer) + 1) * set.thickness
                                            : std::int64_t(slab.layer) * set.thickness - 1;
    const std::uint32_t b0 = set.layerBegin[std::size_t(next)], b1 = set.layerBegin[std::size_t(next) + 1];
    std::vector<std::pair<std::int64_t, std::int64_t>> spans; // padded boxes crossing one row
    for (std::uint32_t r = slab.firstRun; r < slab.firstRun + slab.runCount; ++r) {
        const SlabRun& run = set.runs[r];
        spans.clear();
        for (std::uint32_t t = b0; t < b1; ++t) {
            const openvdb::CoordBBox& b = set.slabs[t].box;
            if (std::abs((side > 0 ? b.min()[w] : b.max()[w]) - nearSlice) > margin) continue;
            if (std::int64_t(b.min()[v]) - margin <= run.v && run.v <= std::int64_t(b.max()[v]) + margin)
                spans.emplace_back(std::int64_t(b.min()[u]) - margin, std::int64_t(b.max()[u]) + margin);
        }
        std::sort(spans.begin(), spans.end());
        std::int64_t covered = std::int64_t(run.u0) - 1; // columns up to here are covered
        for (const auto& sp : spans) {
            if (sp.first > covered + 1) break;
            covered = std::max(covered, sp.second);
        }
        if (covered < run.u1) return false;
    }
    return true;
}

} // namespace

Image renderClipped(const ReferenceRenderer& caster, const Camera& camera, const openvdb::BBoxd& clip,
                    const ReferenceRenderOptions& options, int pixelPitch)
{
    const RayGenerator gen(camera);
    const openvdb::math::Transform& xf = caster.grid().transform();
    return renderPitched(
        caster, camera.width, camera.height, pixelPitch,
        [&](double px, double py) { return clipRay(gen.generate(px, py), xf, clip); }, options);
}

SlabDirection quantizeDirection(const openvdb::Vec3d& d, int axis, double stepDeg)
{
    SlabDirection q;
    const double dw = d[axis];
    q.sigma = dw >= 0.0 ? 1 : -1;
    // |dw| tiny: the slope clamps (a slab seen side-on), never divides by zero.
    const double aw =
        std::max(std::abs(dw), 1e-12 * (std::abs(d[0]) + std::abs(d[1]) + std::abs(d[2])) + 1e-300);
    q.iu = quantizeSlope(d[slabAxisU(axis)] / aw, stepDeg);
    q.iv = quantizeSlope(d[slabAxisV(axis)] / aw, stepDeg);
    return q;
}

openvdb::BBoxd slabSubVolume(const SlabSet& set, std::uint32_t s, int margin)
{
    const Slab& slab = set.slabs[s];
    const int w = set.axis, u = slabAxisU(w), v = slabAxisV(w);
    openvdb::Vec3d lo = slab.box.min().asVec3d() - openvdb::Vec3d(0.5);
    openvdb::Vec3d hi = slab.box.max().asVec3d() + openvdb::Vec3d(0.5);
    lo[u] -= margin, lo[v] -= margin, hi[u] += margin, hi[v] += margin;
    // Along w the layers tile space: grow only where the wall beyond the face may be nobody's,
    // i.e. the box stops inside its layer (a colon end, whose closing wall lies beyond the last
    // lumen voxel) or some of its columns lie outside every padded box of the next layer (a colon
    // end exactly on a plane, always so at thickness 1).
    const double layerLo = double(slab.layer) * set.thickness - 0.5, layerHi = layerLo + set.thickness;
    if (lo[w] > layerLo + 0.25 || !faceCovered(set, s, -1, margin)) lo[w] -= margin;
    if (hi[w] < layerHi - 0.25 || !faceCovered(set, s, +1, margin)) hi[w] += margin;
    return openvdb::BBoxd(lo, hi);
}

SlabProjection makeProjection(const SlabSet& set, std::uint32_t s, const SlabDirection& dir, double stepDeg,
                              double pixelSpacing, int margin)
{
    SlabProjection p;
    p.axis = set.axis, p.u = slabAxisU(set.axis), p.v = slabAxisV(set.axis);
    p.sigma = dir.sigma;
    p.qu = slopeOf(dir.iu, stepDeg), p.qv = slopeOf(dir.iv, stepDeg);
    p.h = pixelSpacing;

    const openvdb::BBoxd sub = slabSubVolume(set, s, margin);
    openvdb::Vec3d lo = sub.min(), hi = sub.max();
    if (dir.front2 != SlabDirection::kNoFront) {
        // Cut at the eye, keeping at least half a voxel so the image stays well defined.
        const double front = 0.5 * dir.front2;
        if (p.sigma > 0)
            lo[p.axis] = std::min(std::max(lo[p.axis], front), hi[p.axis] - 0.5);
        else
            hi[p.axis] = std::max(std::min(hi[p.axis], front), lo[p.axis] + 0.5);
    }
    p.clip = openvdb::BBoxd(lo, hi);
    p.thickness = hi[p.axis] - lo[p.axis];
    p.wFront = p.sigma > 0 ? lo[p.axis] : hi[p.axis];

    // The sub-volume's shadow on the front face: a point at depth lambda maps to u - lambda qu.
    const double T = p.thickness;
    const double fu0 = lo[p.u] - std::max(0.0, T * p.qu), fu1 = hi[p.u] - std::min(0.0, T * p.qu);
    const double fv0 = lo[p.v] - std::max(0.0, T * p.qv), fv1 = hi[p.v] - std::min(0.0, T * p.qv);
    p.width = std::max(1, int(std::ceil((fu1 - fu0) / p.h)));
    p.height = std::max(1, int(std::ceil((fv1 - fv0) / p.h)));
    p.u0 = fu0 + 0.5 * p.h, p.v0 = fv0 + 0.5 * p.h;
    return p;
}

SlabImage renderSlabImage(const ReferenceRenderer& caster, const SlabProjection& proj,
                          const ReferenceRenderOptions& options)
{
    const SlabRays rays(proj, caster.grid().transform());
    ReferenceRenderStats stats;
    const Image img = caster.renderRays(proj.width, proj.height, rays, options, &stats);
    SlabImage out;
    out.proj = proj;
    out.samples = stats.samples;
    const std::size_t n = std::size_t(proj.width) * proj.height;
    std::vector<std::uint32_t> rgba(n);
    out.depth.resize(n);
    const double invMm = 1.0 / rays.mmPerLambda();
    for (std::size_t i = 0; i < n; ++i) {
        const float* px = img.rgba.data() + 4 * i;
        rgba[i] = toByte(px[0]) | toByte(px[1]) << 8 | toByte(px[2]) << 16 | toByte(px[3]) << 24;
        const float t = img.depth[i];
        out.depth[i] = t == Image::kNoHit ? Image::kNoHit : float(double(t) * invMm);
    }
    out.rgba = BorderedTexels(proj.width, proj.height, rgba.data());
    if (options.normals) {
        const float* nsum = img.normal.data();
        // 128 + 127 c: a zero sum (no oriented sample) stays exactly zero through the bilinear fetch.
        auto biased = [](float c) {
            return std::uint32_t(128 + std::lround(127.0f * std::clamp(c, -1.0f, 1.0f)));
        };
        for (std::size_t i = 0; i < n; ++i, nsum += 3)
            rgba[i] =
                biased(nsum[0]) | biased(nsum[1]) << 8 | biased(nsum[2]) << 16 | (rgba[i] & 0xff000000u);
        out.normal = BorderedTexels(proj.width, proj.height, rgba.data());
    }
    return out;
}

BorderedTexels::BorderedTexels(int width, int height, const std::uint32_t* texels)
{
    if (width < 1 || height < 1) return;
    // The compositor's fetch offsets are 32-bit.
    if (double(width + 3) * double(height + 3) > double(INT32_MAX))
        throw Error("slab image of " + std::to_string(width) + " x " + std::to_string(height) +
                    " texels is too large");
    mWidth = width, mHeight = height;
    const std::size_t w = std::size_t(width);
    mTexels.resize(std::size_t(stride()) * std::size_t(height + 3));
    for (int y = -1; y <= height + 1; ++y) {
        const std::uint32_t* src = texels + std::size_t(std::clamp(y, 0, height - 1)) * w;
        std::uint32_t* dst = mTexels.data() + std::size_t(y + 1) * std::size_t(stride());
        dst[0] = src[0];
        std::memcpy(dst + 1, src, sizeof(std::uint32_t) * w);
        dst[w + 1] = dst[w + 2] = src[w - 1];
    }
}

std::vector<std::uint32_t> BorderedTexels::unbordered() const
{
    std::vector<std::uint32_t> out(std::size_t(mWidth) * std::size_t(mHeight));
    for (int y = 0; y < mHeight; ++y)
        std::memcpy(out.data() + std::size_t(y) * std::size_t(mWidth), at(0, y),
                    sizeof(std::uint32_t) * std::size_t(mWidth));
    return out;
}

} // namespace vdbslab::render_detail
