// Slab set choice and portal-frustum culling (Li, Kaufman, Kreeger 2001, section 5).
//
// The paper projects the image window onto the first portal plane, takes its bounding rectangle
// and intersects it incrementally with the portals from near to far. We keep the same idea in a
// form that needs no per-plane projection: a pyramid of rays from the eye through a rectangle on
// an axis-aligned plane is a rectangle of slopes (du/dw, dv/dw), the same on every parallel plane,
// and a portal at distance h is the slope rectangle (portal - eye) / h. So the frustum is rounded
// up once (the bounding slope rectangle), each portal crossing is one rectangle intersection, and
// the rays that reach a slab through several portals are merged into their bounding rectangle.
//
// Conservativeness: a straight ray moves monotonically along the axis, so a ray that leaves the
// eye's layer upwards never comes back: the frustum splits into its rays with dw > 0 (swept up the
// slab graph) and dw < 0 (swept down); rays with dw = 0 stay in the eye's slab. Within a layer a
// ray through the lumen stays in one region, and it changes layer through a 6-connected lumen
// voxel pair, which lies in a portal's rectangle. Frustums wider than 180 degrees along the axis
// (wide fov, oblique views) simply contribute to both sweeps. Slopes are clamped to +-kSlopeMax
// (no infinities), planes closer than kMinDistance to the eye accept every slope (no division by 0).
//
// Wall slabs: a ray stops in the lumen sense where it leaves the lumen, but a renderer keeps
// gathering the wall's opacity there, and when it left by crossing a layer plane that wall lies in
// the next layer. The rays reaching slab s cross the plane beyond it inside the footprint of its
// slope rectangle (eye + slope * h, one rectangle) and, the wall being opaque within the margin
// (the renderer pads slab boxes by as much for the same reason), within the margin of s's box; so
// every next-layer slab whose padded box meets both is listed. They are not swept on from.
#include <vdbslab/slab/Visibility.h>

#include <algorithm>
#include <cmath>

namespace vdbslab {

namespace {

constexpr double kSlopeMax = 1e12;    // stands for infinity: no portal is 1e6 voxels off at h 1e-6
constexpr double kMinDistance = 1e-6; // voxels
constexpr double kParallelEps = 1e-9; // |dw| / |r| below this: the ray is treated as parallel
constexpr double kPortalPad = 1e-6;   // voxels, absorbs rounding at exact voxel boundaries
constexpr std::uint8_t kReached = 1;  // mMark: swept (its mRect holds the rays reaching it)
constexpr std::uint8_t kWall = 2;     // mMark: listed for the wall beyond a plane only

struct Basis
{
    openvdb::Vec3d f, right, up;
    double tanY, tanX;
};

Basis cameraBasis(const ViewFrustum& c)
{
    auto finite = [](const openvdb::Vec3d& v) {
        return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
    };
    if (!finite(c.eye) || !finite(c.direction) || !finite(c.up) || !(c.fovYDeg > 0.0 && c.fovYDeg < 180.0) ||
        !(c.aspect > 0.0 && std::isfinite(c.aspect)))
        throw Error("view frustum: non-finite vectors, fov outside (0, 180) or aspect <= 0");
    Basis b;
    const double len = c.direction.length();
    if (!(len > 0.0)) throw Error("view frustum: zero view direction");
    b.f = c.direction / len;
    openvdb::Vec3d r = b.f.cross(c.up);
    if (r.length() < 1e-9 * std::max(1.0, c.up.length())) { // up parallel to direction: any up
        const int k = std::fabs(b.f[0]) < 0.5 ? 0 : (std::fabs(b.f[1]) < 0.5 ? 1 : 2);
        openvdb::Vec3d e(0.0);
        e[k] = 1.0;
        r = b.f.cross(e);
    }
    b.right = r / r.length();
    b.up = b.right.cross(b.f);
    b.tanY = std::tan(0.5 * c.fovYDeg * M_PI / 180.0);
    b.tanX = b.tanY * c.aspect;
    return b;
}

} // namespace

SlabVisibility::SlabVisibility(const SlabSets& sets, const openvdb::BoolGrid& lumen,
                               const VisibilityOptions& options)
    : mSets(sets), mXform(lumen.transform().copy()), mLumen(lumen.getConstAccessor()), mOptions(options)
{
    if (!mXform->isLinear()) throw Error("slab visibility: the lumen transform is not affine");
    if (!std::isfinite(options.wallMarginVoxels) || options.wallMarginVoxels > 1e6)
        throw Error("slab visibility: wall margin must be finite and at most 1e6 voxels");
}

void SlabVisibility::frustumInIndexSpace(const ViewFrustum& camera, openvdb::Vec3d& eye,
                                         openvdb::Vec3d corners[4]) const
{
    const Basis b = cameraBasis(camera);
    eye = mXform->worldToIndex(camera.eye);
    const double sx[4] = {-1, 1, 1, -1}, sy[4] = {-1, -1, 1, 1};
    for (int k = 0; k < 4; ++k) {
        const openvdb::Vec3d w = b.f + b.right * (sx[k] * b.tanX) + b.up * (sy[k] * b.tanY);
        corners[k] = mXform->worldToIndex(camera.eye + w) - eye; // affine: directions map linearly
    }
}

namespace {

/// The view direction in index space, unit length (the transform is affine).
openvdb::Vec3d indexViewDirection(const openvdb::math::Transform& xf, const ViewFrustum& camera)
{
    const Basis b = cameraBasis(camera);
    openvdb::Vec3d d = xf.worldToIndex(camera.eye + b.f) - xf.worldToIndex(camera.eye);
    d.normalize();
    return d;
}

double degreesOffAxis(const openvdb::Vec3d& d, int axis)
{
    return std::acos(std::min(1.0, std::fabs(d[axis]))) * 180.0 / M_PI;
}

} // namespace

int SlabVisibility::chooseAxis(const ViewFrustum& camera, int previousAxis) const
{
    const openvdb::Vec3d d = indexViewDirection(*mXform, camera);
    int best = 0;
    for (int a = 1; a < 3; ++a)
        if (std::fabs(d[a]) > std::fabs(d[best])) best = a;
    if (previousAxis < 0 || previousAxis > 2 || previousAxis == best) return best;
    return degreesOffAxis(d, previousAxis) - degreesOffAxis(d, best) < mOptions.hysteresisDeg ? previousAxis
                                                                                              : best;
}

SlabVisibility::NearestAxes SlabVisibility::nearestAxes(const ViewFrustum& camera) const
{
    const openvdb::Vec3d d = indexViewDirection(*mXform, camera);
    int axes[3] = {0, 1, 2}; // ties go to the lower axis, as in chooseAxis
    std::sort(axes, axes + 3, [&](int p, int q) {
        return std::fabs(d[p]) != std::fabs(d[q]) ? std::fabs(d[p]) > std::fabs(d[q]) : p < q;
    });
    return {axes[0], axes[1], degreesOffAxis(d, axes[1]) - degreesOffAxis(d, axes[0])};
}

void SlabVisibility::query(const ViewFrustum& camera, int axis, VisibleSet& out)
{
    if (axis < 0 || axis > 2) throw Error("slab visibility: axis must be 0, 1 or 2");
    const SlabSet& set = mSets[axis];
    out.axis = axis;
    out.slabs.clear();
    out.eyeInLumen = false;
    out.eyeSlab = -1;
    out.portalsTested = 0;
    out.wallSlabs = 0;
    openvdb::Vec3d eye, corners[4];
    frustumInIndexSpace(camera, eye, corners);
    if (mMark.size() != set.slabs.size()) {
        mMark.assign(set.slabs.size(), 0);
        mRect.resize(set.slabs.size());
    }

    bool inside = std::fabs(eye[0]) < 1e9 && std::fabs(eye[1]) < 1e9 && std::fabs(eye[2]) < 1e9;
    openvdb::Coord ev;
    if (inside) {
        for (int k = 0; k < 3; ++k) ev[k] = int(std::floor(eye[k] + 0.5));
        inside = mLumen.isValueOn(ev);
    }
    const std::int64_t s0 = inside ? set.slabAt(ev) : -1;
    if (s0 < 0) {
        fallback(set, eye, corners, out);
        return;
    }
    out.eyeInLumen = true;
    out.eyeSlab = s0;
    mTouched.clear();
    mMark[std::size_t(s0)] = kReached;
    mTouched.push_back(std::uint32_t(s0));
    out.slabs.push_back(std::uint32_t(s0));
    sweep(set, eye, corners, std::uint32_t(s0), +1, out);
    sweep(set, eye, corners, std::uint32_t(s0), -1, out);
    for (std::uint32_t s : mTouched) mMark[s] = 0;
    std::sort(out.slabs.begin(), out.slabs.end());
}

void SlabVisibility::sweep(const SlabSet& set, const openvdb::Vec3d& eye, const openvdb::Vec3d corners[4],
                           std::uint32_t start, int sign, VisibleSet& out)
{
    const int aw = set.axis, au = slabAxisU(aw), av = slabAxisV(aw);
    // Clip the window polygon (corner rays) to sign * dw >= 0, Sutherland-Hodgman.
    openvdb::Vec3d poly[8];
    int n = 0;
    for (int k = 0; k < 4; ++k) {
        const openvdb::Vec3d& a = corners[k];
        const openvdb::Vec3d& b = corners[(k + 1) % 4];
        const double ga = sign * a[aw], gb = sign * b[aw];
        if (ga >= 0.0) poly[n++] = a;
        if ((ga >= 0.0) != (gb >= 0.0)) {
            const double t = ga / (ga - gb);
            openvdb::Vec3d p = a + (b - a) * t;
            p[aw] = 0.0;
            poly[n++] = p;
        }
    }
    if (n == 0) return; // no frustum ray goes this way
    SlopeRect F{{kSlopeMax, kSlopeMax}, {-kSlopeMax, -kSlopeMax}};
    for (int k = 0; k < n; ++k) {
        const openvdb::Vec3d& r = poly[k];
        const double len = r.length();
        const double g = sign * r[aw];
        const bool parallel = !(g > kParallelEps * len);
        const double gg = parallel ? kParallelEps * len : g;
        const double s[2] = {r[au] / gg, r[av] / gg};
        const double c[2] = {r[au], r[av]};
        for (int i = 0; i < 2; ++i) {
            F.lo[i] = std::min(F.lo[i], std::max(-kSlopeMax, s[i]));
            F.hi[i] = std::max(F.hi[i], std::min(kSlopeMax, s[i]));
            // A (nearly) parallel ray is a point at infinity: the true slope is further out.
            if (parallel && c[i] > 0.0) F.hi[i] = kSlopeMax;
            if (parallel && c[i] < 0.0) F.lo[i] = -kSlopeMax;
        }
    }
    for (int i = 0; i < 2; ++i) { // rounding of the corner rays themselves
        F.lo[i] -= 1e-9 * (1.0 + std::fabs(F.lo[i]));
        F.hi[i] += 1e-9 * (1.0 + std::fabs(F.hi[i]));
    }
    mRect[start] = F;

    const std::vector<std::uint32_t>& begin = sign > 0 ? set.upBegin : set.downBegin;
    const std::vector<std::uint32_t>& list = sign > 0 ? set.upPortals : set.downPortals;
    mFrontier.assign(1, start);
    const double eu = eye[au], ev = eye[av], ew = eye[aw];
    while (!mFrontier.empty()) { // one layer per round, near to far
        mNext.clear();
        for (std::uint32_t s : mFrontier) {
            const SlopeRect R = mRect[s];
            for (std::uint32_t k = begin[s]; k < begin[s + 1]; ++k) {
                const Portal& p = set.portals[list[k]];
                ++out.portalsTested;
                const double h = sign * ((p.plane - 0.5) - ew);
                SlopeRect X = R;
                if (h > kMinDistance) {
                    const double lo[2] = {(p.u0 - 0.5 - kPortalPad - eu) / h,
                                          (p.v0 - 0.5 - kPortalPad - ev) / h};
                    const double hi[2] = {(p.u1 + 0.5 + kPortalPad - eu) / h,
                                          (p.v1 + 0.5 + kPortalPad - ev) / h};
                    for (int i = 0; i < 2; ++i)
                        X.lo[i] = std::max(X.lo[i], lo[i]), X.hi[i] = std::min(X.hi[i], hi[i]);
                }
                if (X.lo[0] > X.hi[0] || X.lo[1] > X.hi[1]) continue; // the rays miss this portal
                const std::uint32_t t = sign > 0 ? p.upper : p.lower;
                if (mMark[t] != kReached) { // a wall slab reached through a portal is swept on
                    if (mMark[t] == kWall) {
                        --out.wallSlabs;
                    } else {
                        mTouched.push_back(t);
                        out.slabs.push_back(t);
                    }
                    mMark[t] = kReached;
                    mNext.push_back(t);
                    mRect[t] = X;
                } else {
                    SlopeRect& T = mRect[t];
                    for (int i = 0; i < 2; ++i)
                        T.lo[i] = std::min(T.lo[i], X.lo[i]), T.hi[i] = std::max(T.hi[i], X.hi[i]);
                }
            }
            addWallSlabs(set, eye, s, sign, out);
        }
        std::swap(mFrontier, mNext);
    }
}

void SlabVisibility::addWallSlabs(const SlabSet& set, const openvdb::Vec3d& eye, std::uint32_t s, int sign,
                                  VisibleSet& out)
{
    const double margin = mOptions.wallMarginVoxels;
    if (margin < 0.0) return;
    const std::int64_t layer = set.slabs[s].layer;
    const std::int64_t next = layer + sign - set.firstLayer;
    if (next < 0 || next >= set.layerCount()) return;
    const int aw = set.axis, au = slabAxisU(aw), av = slabAxisV(aw);
    // The plane between the layers; the eye is at or before it along the sweep (h >= 0 up to
    // rounding), and |slope| <= ~1e12 times |h| <~ 1e10 stays finite.
    const double plane = double(sign > 0 ? layer + 1 : layer) * set.thickness - 0.5;
    const double h = std::max(0.0, sign * (plane - eye[aw]));
    const SlopeRect& R = mRect[s];
    const double pad = 0.5 + margin + kPortalPad; // voxel half-width, margin, rounding
    // The crossing point is also within the margin of s's box: the ray left the lumen in s and,
    // as the renderer's padding assumes, the wall is opaque within the margin.
    const openvdb::CoordBBox& own = set.slabs[s].box;
    const double lo[2] = {std::max(eye[au] + R.lo[0] * h, own.min()[au] - pad),
                          std::max(eye[av] + R.lo[1] * h, own.min()[av] - pad)};
    const double hi[2] = {std::min(eye[au] + R.hi[0] * h, own.max()[au] + pad),
                          std::min(eye[av] + R.hi[1] * h, own.max()[av] + pad)};
    if (lo[0] > hi[0] || lo[1] > hi[1]) return;
    for (std::uint32_t t = set.layerBegin[std::size_t(next)]; t < set.layerBegin[std::size_t(next) + 1];
         ++t) {
        if (mMark[t]) continue;
        const openvdb::CoordBBox& b = set.slabs[t].box;
        if (b.min()[au] - pad > hi[0] || b.max()[au] + pad < lo[0] || b.min()[av] - pad > hi[1] ||
            b.max()[av] + pad < lo[1])
            continue;
        mMark[t] = kWall;
        mTouched.push_back(t);
        out.slabs.push_back(t);
        ++out.wallSlabs;
    }
}

void SlabVisibility::fallback(const SlabSet& set, const openvdb::Vec3d& eye, const openvdb::Vec3d corners[4],
                              VisibleSet& out)
{
    // The eye is not in the lumen: keep every slab whose box the frustum's four side planes do not
    // reject (conservative: a box outside the cone is always rejected by one of them or kept).
    openvdb::Vec3d normals[4];
    const openvdb::Vec3d centre = corners[0] + corners[1] + corners[2] + corners[3];
    for (int k = 0; k < 4; ++k) {
        normals[k] = corners[k].cross(corners[(k + 1) % 4]);
        if (normals[k].dot(centre) < 0.0) normals[k] = -normals[k];
    }
    for (std::uint32_t s = 0; s < set.slabs.size(); ++s) {
        const openvdb::CoordBBox& b = set.slabs[s].box;
        bool keep = true;
        for (int k = 0; k < 4 && keep; ++k) {
            double dot = 0.0;
            for (int i = 0; i < 3; ++i) {
                const double c = normals[k][i] >= 0.0 ? b.max()[i] + 0.5 : b.min()[i] - 0.5;
                dot += normals[k][i] * (c - eye[i]);
            }
            keep = dot >= -1e-9 * normals[k].length();
        }
        if (keep) out.slabs.push_back(s);
    }
}

std::vector<std::uint32_t> referenceVisibleSlabs(const SlabSet& set, const openvdb::BoolGrid& lumen,
                                                 const ViewFrustum& camera, int raysX, int raysY)
{
    SlabSets holder; // only for the index-space frustum of the query object
    SlabVisibility vis(holder, lumen);
    openvdb::Vec3d eye, c[4];
    vis.frustumInIndexSpace(camera, eye, c);
    const openvdb::CoordBBox bb = lumen.evalActiveVoxelBoundingBox();
    std::vector<std::uint8_t> seen(set.slabs.size(), 0);
    if (bb.empty()) return {};
    auto acc = lumen.getConstAccessor();
    const openvdb::Vec3d lo = bb.min().asVec3d() - openvdb::Vec3d(1.5),
                         hi = bb.max().asVec3d() + openvdb::Vec3d(1.5);
    for (int iy = 0; iy < raysY; ++iy)
        for (int ix = 0; ix < raysX; ++ix) {
            const double a = raysX > 1 ? double(ix) / (raysX - 1) : 0.5,
                         b = raysY > 1 ? double(iy) / (raysY - 1) : 0.5;
            const openvdb::Vec3d r =
                c[0] * ((1 - a) * (1 - b)) + c[1] * (a * (1 - b)) + c[2] * (a * b) + c[3] * ((1 - a) * b);
            // Clip the ray to the lumen's box (slab test); nothing outside it is lumen.
            double t0 = 0.0, t1 = 1e300;
            for (int k = 0; k < 3; ++k) {
                if (r[k] == 0.0) {
                    if (eye[k] < lo[k] || eye[k] > hi[k]) t1 = -1.0;
                    continue;
                }
                double ta = (lo[k] - eye[k]) / r[k], tb = (hi[k] - eye[k]) / r[k];
                if (ta > tb) std::swap(ta, tb);
                t0 = std::max(t0, ta), t1 = std::min(t1, tb);
            }
            if (t0 > t1) continue;
            // 3D DDA over unit cells of q = p + 0.5 (voxel c covers [c - 0.5, c + 0.5]).
            const openvdb::Vec3d q = eye + r * t0 + openvdb::Vec3d(0.5);
            openvdb::Coord v;
            double tMax[3], tDelta[3];
            int step[3];
            for (int k = 0; k < 3; ++k) {
                v[k] = int(std::floor(q[k]));
                step[k] = r[k] > 0 ? 1 : (r[k] < 0 ? -1 : 0);
                tDelta[k] = step[k] ? 1.0 / std::fabs(r[k]) : 1e300;
                tMax[k] = step[k] > 0 ? t0 + (v[k] + 1 - q[k]) / r[k]
                                      : (step[k] < 0 ? t0 + (v[k] - q[k]) / r[k] : 1e300);
            }
            bool entered = false;
            std::int64_t last = -1;
            for (double t = t0; t <= t1;) {
                if (acc.isValueOn(v)) {
                    entered = true;
                    if (last < 0 || !set.slabs[std::size_t(last)].box.isInside(v) ||
                        !set.regionContains(std::uint32_t(last), v[slabAxisU(set.axis)],
                                            v[slabAxisV(set.axis)]))
                        last = set.slabAt(v);
                    if (last >= 0) seen[std::size_t(last)] = 1;
                } else if (entered) {
                    break; // the wall: opaque
                }
                const int k = tMax[0] < tMax[1] ? (tMax[0] < tMax[2] ? 0 : 2) : (tMax[1] < tMax[2] ? 1 : 2);
                t = tMax[k];
                tMax[k] += tDelta[k];
                v[k] += step[k];
            }
        }
    std::vector<std::uint32_t> out;
    for (std::uint32_t s = 0; s < seen.size(); ++s)
        if (seen[s]) out.push_back(s);
    return out;
}

} // namespace vdbslab
