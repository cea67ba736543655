// vdbslab: the built-in CT colonography phantom.
//
// The anatomy (ColonPath.h for the colon; body, organs, bones and lungs below) is defined in a
// 380 mm "anatomy" cube and mapped to world space with one uniform scale, so a seed gives the same
// anatomy at every resolution. The volume is painted slice by slice (each z-slice independently,
// in parallel), then blurred (separable Gaussian, partial volume) and given noise seeded per slice
// from (seed, k), so the result does not depend on the number of threads.
#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/util/Error.h>

#include "ColonPath.h"

#include <nlohmann/json.hpp>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace vdbslab {

namespace {

using phantom_detail::ColonModel;
using phantom_detail::mixSeed;
using phantom_detail::Rng;
using phantom_detail::Vec3d;

constexpr double kFovMm = 380.0;
constexpr double kAnatomyZCentre = 190.0;
constexpr double kCarveMm = 4.0; // fat kept around the colon wall (mesocolon)

namespace hu = phantom_hu;
constexpr float kVisceralFat = -90.0f;
constexpr float kMuscle = 50.0f;
constexpr float kCancellous = 380.0f;

double smoothstep(double t)
{
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

/// Anatomy mm <-> voxel index (axis aligned; anatomy = (world - centre) / scale + (0, 0, 190)).
struct Frame
{
    Vec3d spacing, origin, centre;
    double scale = 1.0;
    double anatomyOffset(int a) const { return a == 2 ? kAnatomyZCentre : 0.0; }
    double toAnatomy(int a, double index) const
    {
        return (origin[a] + index * spacing[a] - centre[a]) / scale + anatomyOffset(a);
    }
    double toIndex(int a, double anatomy) const
    {
        return ((anatomy - anatomyOffset(a)) * scale + centre[a] - origin[a]) / spacing[a];
    }
    Vec3d toWorld(const Vec3d& p) const
    {
        return Vec3d(p.x() * scale + centre.x(), p.y() * scale + centre.y(),
                     (p.z() - kAnatomyZCentre) * scale + centre.z());
    }
};

struct Ellipsoid
{
    Vec3d c, semi;
    float hu;
};

/// One z-slice being painted.
struct Slice
{
    float* hu;
    int nx, ny;
    double z; // anatomy z of the slice
    const Frame* frame;
    const std::vector<double>* ax; // anatomy x per i
    const std::vector<double>* ay; // anatomy y per j

    void ellipse(double cx, double cy, double a, double b, float value)
    {
        if (!(a > 0.0) || !(b > 0.0)) return;
        const double ic = frame->toIndex(0, cx), jc = frame->toIndex(1, cy);
        const double ai = a * frame->scale / frame->spacing[0], bj = b * frame->scale / frame->spacing[1];
        const int j0 = std::max(0, int(std::ceil(jc - bj))), j1 = std::min(ny - 1, int(std::floor(jc + bj)));
        for (int j = j0; j <= j1; ++j) {
            const double dy = (double(j) - jc) / bj, h = 1.0 - dy * dy;
            if (h < 0.0) continue;
            const double half = ai * std::sqrt(h);
            const int i0 = std::max(0, int(std::ceil(ic - half))),
                      i1 = std::min(nx - 1, int(std::floor(ic + half)));
            float* row = hu + std::size_t(j) * std::size_t(nx);
            for (int i = i0; i <= i1; ++i) row[i] = value;
        }
    }
    void ellipsoid(const Vec3d& c, const Vec3d& semi, float value)
    {
        const double dz = (z - c.z()) / semi.z();
        if (std::abs(dz) >= 1.0) return;
        const double f = std::sqrt(1.0 - dz * dz);
        ellipse(c.x(), c.y(), semi.x() * f, semi.y() * f, value);
    }
};

/// The fixed (seeded) non-colon anatomy.
struct Body
{
    std::vector<Ellipsoid> soft;  // muscles and organs, painted in order
    std::vector<Ellipsoid> bones; // cortical ellipsoid; cancellous inside
    std::vector<Ellipsoid> lungs;
};

Body makeBody(std::uint32_t seed)
{
    Body b;
    for (double side : {-1.0, 1.0}) {
        b.soft.push_back({{side * 42.0, -66.0, 175.0}, {16.0, 15.0, 95.0}, kMuscle}); // psoas
        b.soft.push_back({{side * 72.0, -55.0, 215.0}, {25.0, 20.0, 48.0}, 35.0f});   // kidneys
    }
    b.soft.push_back({{65.0, 5.0, 300.0}, {75.0, 75.0, 60.0}, 60.0f});     // liver
    b.soft.push_back({{-88.0, -55.0, 270.0}, {28.0, 22.0, 40.0}, 50.0f});  // spleen
    b.soft.push_back({{0.0, 35.0, 45.0}, {40.0, 30.0, 28.0}, 10.0f});      // bladder (urine)
    b.soft.push_back({{-15.0, -45.0, 270.0}, {11.0, 11.0, 165.0}, 45.0f}); // aorta
    b.soft.push_back({{20.0, -45.0, 270.0}, {12.0, 10.0, 165.0}, 45.0f});  // inferior vena cava
    Rng rng(mixSeed(seed, 0xB0D7ull));
    for (int n = 0; n < 14; ++n) { // fluid-filled small bowel loops (no gas: it must not be picked)
        // Drawn z, y, x (see ColonPath.cpp: sequenced in the order GCC used, seeds keep their anatomy).
        const double cz = rng.uniform(110.0, 200.0), cy = rng.uniform(-25.0, 55.0),
                     cx = rng.uniform(-60.0, 65.0);
        const Vec3d c(cx, cy, cz);
        const double r = rng.uniform(11.0, 16.0);
        b.soft.push_back({c, {r, r * rng.uniform(0.8, 1.0), r * rng.uniform(0.8, 1.2)}, 25.0f});
    }
    for (double side : {-1.0, 1.0}) {
        b.bones.push_back({{side * 100.0, -60.0, 115.0}, {30.0, 10.0, 45.0}, hu::kBone}); // iliac wings
        b.bones.push_back({{side * 90.0, -30.0, 30.0}, {22.0, 22.0, 22.0}, hu::kBone});   // femoral heads
        b.lungs.push_back({{side * 80.0, -15.0, 333.0}, {55.0, 60.0, 38.0}, hu::kLung});
    }
    return b;
}

double spineY(double z)
{
    return -72.0 - 20.0 * smoothstep((130.0 - z) / 130.0);
}

void paintBody(Slice& sl, const Body& body)
{
    const double z = sl.z;
    std::fill(sl.hu, sl.hu + std::size_t(sl.nx) * std::size_t(sl.ny), hu::kAir);
    // elliptic-cylinder body: skin, subcutaneous fat, abdominal wall muscle, visceral fat
    sl.ellipse(0.0, 0.0, 170.0, 130.0, hu::kSoftTissue);
    sl.ellipse(0.0, 0.0, 167.5, 127.5, hu::kFat);
    sl.ellipse(0.0, 0.0, 149.5, 109.5, kMuscle);
    sl.ellipse(0.0, 0.0, 139.5, 99.5, kVisceralFat);
    const double ys = spineY(z);
    for (double side : {-1.0, 1.0}) sl.ellipse(side * 35.0, ys - 36.0, 24.0, 17.0, kMuscle); // paraspinal
    for (const Ellipsoid& e : body.soft) sl.ellipsoid(e.c, e.semi, e.hu);
    for (const Ellipsoid& e : body.bones) {
        sl.ellipsoid(e.c, e.semi, e.hu);
        sl.ellipsoid(e.c, e.semi - Vec3d(3.0), kCancellous);
    }
    // spine: vertebral bodies with discs, posterior arch around the canal, spinous process
    const bool disc = std::fmod(z + 1000.0, 34.0) < 7.0;
    sl.ellipse(0.0, ys, 20.0, 16.0, disc ? 90.0f : hu::kBone);
    if (!disc) sl.ellipse(0.0, ys, 17.0, 13.0, kCancellous);
    sl.ellipse(0.0, ys - 24.0, 13.0, 12.0, hu::kBone);
    sl.ellipse(0.0, ys - 24.0, 7.5, 7.0, 10.0f);
    sl.ellipse(0.0, ys - 42.0, 4.0, 9.0, hu::kBone);
    // lungs behind a diaphragm/pleura shell
    for (const Ellipsoid& e : body.lungs) sl.ellipsoid(e.c, e.semi + Vec3d(4.0), hu::kSoftTissue);
    for (const Ellipsoid& e : body.lungs) sl.ellipsoid(e.c, e.semi, e.hu);
}

struct SampleHit
{
    std::size_t s;      // colon sample
    int i0, i1, j0, j1; // pixel box of its ball in the slice
};

/// Per-thread buffers reused across slices.
struct ColonScratch
{
    std::vector<float> inner, outer; // min over samples of |p - c| - rl and |p - c| - ro
    std::vector<int> nearest;        // sample giving `inner`
    std::vector<SampleHit> hits;
};

/// Paints colon wall, lumen air, tagged fluid and polyps; returns {air, fluid} voxel counts.
std::pair<std::uint64_t, std::uint64_t> paintColon(Slice& sl, const ColonModel& colon, ColonScratch& scratch)
{
    const std::size_t n = std::size_t(sl.nx) * std::size_t(sl.ny);
    const Frame& F = *sl.frame;
    const std::vector<double>& ax = *sl.ax;
    const std::vector<double>& ay = *sl.ay;
    // samples whose ball (outer wall plus the fat margin) meets this slice, and their pixel boxes
    std::vector<SampleHit>& hits = scratch.hits;
    hits.clear();
    int bi0 = sl.nx, bi1 = -1, bj0 = sl.ny, bj1 = -1; // touched box
    for (std::size_t s = 0; s < colon.samples.size(); ++s) {
        const auto& c = colon.samples[s];
        const double reach = c.ro + kCarveMm, dz = sl.z - c.p.z();
        if (std::abs(dz) >= reach) continue;
        const double rho = std::sqrt(reach * reach - dz * dz);
        SampleHit h{s, std::max(0, int(std::ceil(F.toIndex(0, c.p.x() - rho)))),
                    std::min(sl.nx - 1, int(std::floor(F.toIndex(0, c.p.x() + rho)))),
                    std::max(0, int(std::ceil(F.toIndex(1, c.p.y() - rho)))),
                    std::min(sl.ny - 1, int(std::floor(F.toIndex(1, c.p.y() + rho))))};
        if (h.i0 > h.i1 || h.j0 > h.j1) continue;
        bi0 = std::min(bi0, h.i0), bi1 = std::max(bi1, h.i1), bj0 = std::min(bj0, h.j0),
        bj1 = std::max(bj1, h.j1);
        hits.push_back(h);
    }
    if (bi1 < 0) return {0, 0};
    if (scratch.inner.size() < n) {
        scratch.inner.resize(n);
        scratch.outer.resize(n);
        scratch.nearest.resize(n);
    }
    for (int j = bj0; j <= bj1; ++j) {
        const std::size_t o = std::size_t(j) * std::size_t(sl.nx) + std::size_t(bi0),
                          len = std::size_t(bi1 - bi0 + 1);
        std::fill_n(scratch.inner.begin() + std::ptrdiff_t(o), len, std::numeric_limits<float>::max());
        std::fill_n(scratch.outer.begin() + std::ptrdiff_t(o), len, std::numeric_limits<float>::max());
    }
    const double xStep = F.spacing[0] / F.scale; // anatomy mm per voxel along i
    for (const SampleHit& h : hits) {
        const auto& c = colon.samples[h.s];
        const double reach = c.ro + kCarveMm, dz = sl.z - c.p.z(), reach2 = reach * reach;
        const float rl = float(c.rl), ro = float(c.ro);
        const double ic = F.toIndex(0, c.p.x());
        for (int j = h.j0; j <= h.j1; ++j) {
            const double dy = ay[std::size_t(j)] - c.p.y(), dyz2 = dy * dy + dz * dz;
            if (dyz2 >= reach2) continue;
            const std::size_t rowOff = std::size_t(j) * std::size_t(sl.nx);
            const double half = std::sqrt(reach2 - dyz2) / xStep; // chord of the disc on this row
            const int i0 = std::max(h.i0, int(std::ceil(ic - half))),
                      i1 = std::min(h.i1, int(std::floor(ic + half)));
            for (int i = i0; i <= i1; ++i) {
                const double dx = ax[std::size_t(i)] - c.p.x(), d2 = dx * dx + dyz2;
                const float d = float(std::sqrt(d2));
                const std::size_t o = rowOff + std::size_t(i);
                scratch.outer[o] = std::min(scratch.outer[o], d - ro);
                if (d - rl < scratch.inner[o]) {
                    scratch.inner[o] = d - rl;
                    scratch.nearest[o] = int(h.s);
                }
            }
        }
    }
    std::uint64_t air = 0, fluid = 0;
    for (int j = bj0; j <= bj1; ++j)
        for (int i = bi0; i <= bi1; ++i) {
            const std::size_t o = std::size_t(j) * std::size_t(sl.nx) + std::size_t(i);
            const float out = scratch.outer[o];
            if (out >= float(kCarveMm)) continue;
            float v = out < 0.0f ? hu::kSoftTissue : kVisceralFat;
            if (scratch.inner[o] < 0.0f) {
                const bool wet =
                    ay[std::size_t(j)] < colon.samples[std::size_t(scratch.nearest[o])].fluidLevelY;
                v = wet ? hu::kTaggedFluid : hu::kAir;
            }
            if (v == hu::kAir || v == hu::kTaggedFluid) {
                const Vec3d p(ax[std::size_t(i)], ay[std::size_t(j)], sl.z);
                for (const auto& polyp : colon.polyps)
                    if ((p - polyp.center).lengthSqr() <= polyp.radius * polyp.radius) v = 45.0f;
            }
            air += v == hu::kAir;
            fluid += v == hu::kTaggedFluid;
            sl.hu[o] = v;
        }
    return {air, fluid};
}

/// The rectal catheter, in anatomy mm: from inside the rectum's blind end down, back and to the
/// side, clear of the spine and the femoral heads, out through the skin into the outside air.
struct RectalTube
{
    Vec3d a, b; // axis ends: in the rectum, outside the body
    double inner = 3.5, outer = 5.0;
    static constexpr float kPlasticHU = 120.0f;
};

RectalTube makeRectalTube(const ColonModel& colon)
{
    RectalTube t;
    const auto& s = colon.samples;
    t.a = s[std::min<std::size_t>(s.size() - 1, 4)].p; // a few mm up the rectum from its end
    t.b = Vec3d(s.front().p.x() + 70.0, -140.0, s.front().p.z() - 20.0);
    return t;
}

/// Paints the tube into one slice after the colon: its lumen as air, its wall as plastic where the
/// colon left no air (inside the rectum the tube is open). Returns the air voxels it added.
std::uint64_t paintRectalTube(Slice& sl, const RectalTube& t)
{
    const Vec3d ab = t.b - t.a;
    const double len2 = ab.lengthSqr();
    std::uint64_t added = 0;
    if (sl.z < std::min(t.a.z(), t.b.z()) - t.outer || sl.z > std::max(t.a.z(), t.b.z()) + t.outer) return 0;
    for (int j = 0; j < sl.ny; ++j)
        for (int i = 0; i < sl.nx; ++i) {
            const Vec3d p((*sl.ax)[std::size_t(i)], (*sl.ay)[std::size_t(j)], sl.z);
            const double u = std::clamp((p - t.a).dot(ab) / len2, 0.0, 1.0);
            const double d = (p - (t.a + u * ab)).length();
            if (d >= t.outer) continue;
            float& v = sl.hu[std::size_t(j) * std::size_t(sl.nx) + std::size_t(i)];
            if (v == hu::kAir) continue;
            if (d < t.inner) {
                v = hu::kAir;
                ++added;
            } else {
                v = RectalTube::kPlasticHU;
            }
        }
    return added;
}

/// Runs f(k) for k in [0, n), in chunks so the interrupter is polled from the calling thread.
template <typename F>
void forEachSlice(int n, const PhantomOptions& options, int percentFrom, int percentTo, const F& f)
{
    const int chunk = std::max(4, n / 24);
    for (int b = 0; b < n; b += chunk) {
        checkInterrupt(options.interrupter, percentFrom + (percentTo - percentFrom) * b / std::max(n, 1));
        const int e = std::min(n, b + chunk);
        if (options.threaded) {
            tbb::parallel_for(tbb::blocked_range<int>(b, e, 1), [&](const tbb::blocked_range<int>& r) {
                for (int k = r.begin(); k < r.end(); ++k) f(k);
            });
        } else {
            for (int k = b; k < e; ++k) f(k);
        }
    }
}

std::vector<float> gaussianKernel(double sigma)
{
    const int r = std::max(1, int(std::ceil(3.0 * sigma)));
    std::vector<float> w(std::size_t(2 * r + 1));
    double sum = 0.0;
    for (int t = -r; t <= r; ++t) sum += std::exp(-0.5 * t * t / (sigma * sigma));
    for (int t = -r; t <= r; ++t)
        w[std::size_t(t + r)] = float(std::exp(-0.5 * t * t / (sigma * sigma)) / sum);
    return w;
}

void blurVolume(CtVolume& vol, double sigma, const PhantomOptions& options)
{
    if (!(sigma > 0.05)) return;
    const std::vector<float> w = gaussianKernel(sigma);
    const int r = int(w.size() / 2);
    const int nx = vol.dims.x(), ny = vol.dims.y(), nz = vol.dims.z();
    const std::size_t sliceSize = std::size_t(nx) * std::size_t(ny);
    float* data = vol.hu.data();
    // x and y within each slice
    forEachSlice(nz, options, 60, 78, [&](int k) {
        float* s = data + std::size_t(k) * sliceSize;
        std::vector<float> line(std::size_t(nx + 2 * r));
        for (int j = 0; j < ny; ++j) {
            float* row = s + std::size_t(j) * std::size_t(nx);
            for (int i = -r; i < nx + r; ++i) line[std::size_t(i + r)] = row[std::clamp(i, 0, nx - 1)];
            for (int i = 0; i < nx; ++i) {
                float acc = 0.0f;
                for (int t = 0; t <= 2 * r; ++t) acc += w[std::size_t(t)] * line[std::size_t(i + t)];
                row[i] = acc;
            }
        }
        std::vector<float> copy(s, s + sliceSize);
        for (int j = 0; j < ny; ++j) {
            float* row = s + std::size_t(j) * std::size_t(nx);
            std::fill(row, row + nx, 0.0f);
            for (int t = -r; t <= r; ++t) {
                const float* src = copy.data() + std::size_t(std::clamp(j + t, 0, ny - 1)) * std::size_t(nx);
                const float wt = w[std::size_t(t + r)];
                for (int i = 0; i < nx; ++i) row[i] += wt * src[i];
            }
        }
    });
    // z, one j-row of the volume at a time
    forEachSlice(ny, options, 78, 92, [&](int j) {
        std::vector<float> col(std::size_t(nx) * std::size_t(nz));
        for (int k = 0; k < nz; ++k)
            std::copy_n(data + std::size_t(k) * sliceSize + std::size_t(j) * std::size_t(nx), nx,
                        col.data() + std::size_t(k) * std::size_t(nx));
        for (int k = 0; k < nz; ++k) {
            float* row = data + std::size_t(k) * sliceSize + std::size_t(j) * std::size_t(nx);
            std::fill(row, row + nx, 0.0f);
            for (int t = -r; t <= r; ++t) {
                const float* src = col.data() + std::size_t(std::clamp(k + t, 0, nz - 1)) * std::size_t(nx);
                const float wt = w[std::size_t(t + r)];
                for (int i = 0; i < nx; ++i) row[i] += wt * src[i];
            }
        }
    });
}

/// Standard normal quantiles at (i + 0.5) / 65536: 16 random bits give one Gaussian deviate.
const std::vector<float>& normalTable()
{
    static const std::vector<float> table = [] {
        std::vector<float> t(65536);
        for (int i = 0; i < 65536; ++i) {
            const double p = (i + 0.5) / 65536.0;
            double lo = -6.0, hi = 6.0;
            for (int it = 0; it < 60; ++it) {
                const double mid = 0.5 * (lo + hi);
                (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
            }
            t[std::size_t(i)] = float(0.5 * (lo + hi));
        }
        // make the quantised distribution exactly unit variance
        double var = 0.0;
        for (float v : t) var += double(v) * v;
        const float fix = float(1.0 / std::sqrt(var / 65536.0));
        for (float& v : t) v *= fix;
        return t;
    }();
    return table;
}

void addNoise(CtVolume& vol, double sigma, std::uint32_t seed, const PhantomOptions& options)
{
    if (!(sigma > 0.0)) return;
    const std::vector<float>& table = normalTable();
    const std::size_t sliceSize = std::size_t(vol.dims.x()) * std::size_t(vol.dims.y());
    const float sg = float(sigma);
    forEachSlice(vol.dims.z(), options, 92, 100, [&](int k) {
        Rng rng(mixSeed(mixSeed(seed, 0x4015Eull), std::uint64_t(k)));
        float* s = vol.hu.data() + std::size_t(k) * sliceSize;
        std::size_t i = 0;
        for (; i + 4 <= sliceSize; i += 4) {
            const std::uint64_t bits = rng.next();
            for (int q = 0; q < 4; ++q) s[i + std::size_t(q)] += sg * table[(bits >> (16 * q)) & 0xFFFF];
        }
        for (; i < sliceSize; ++i) s[i] += sg * table[rng.next() & 0xFFFF];
    });
}

void validate(const PhantomOptions& o)
{
    const openvdb::Coord& d = o.dims;
    std::ostringstream msg;
    if (d.x() < 16 || d.y() < 16 || d.z() < 16) {
        msg << "dimensions " << d.x() << "x" << d.y() << "x" << d.z() << " too small (at least 16 per axis)";
        throw InputError("phantom", msg.str());
    }
    const double count = double(d.x()) * double(d.y()) * double(d.z());
    if (count > 2147483648.0) {
        msg << "dimensions " << d.x() << "x" << d.y() << "x" << d.z() << " exceed 2^31 voxels";
        throw InputError("phantom", msg.str());
    }
    ReadOptions budget;
    budget.memoryBudgetBytes = o.memoryBudgetBytes;
    budget.workBytesPerVoxel = o.workBytesPerVoxel;
    checkMemoryBudget(std::uint64_t(count), budget, "phantom");
    for (int a = 0; a < 3; ++a)
        if (!std::isfinite(o.spacingMm[a]) || o.spacingMm[a] < 0.0 || o.spacingMm[a] > 1e4) {
            msg << "invalid spacing " << o.spacingMm[0] << "," << o.spacingMm[1] << "," << o.spacingMm[2]
                << " mm (must be finite, positive, or 0 for automatic)";
            throw InputError("phantom", msg.str());
        }
    if (!std::isfinite(o.noiseSigmaHU) || o.noiseSigmaHU < 0.0 || o.noiseSigmaHU > 1e4)
        throw InputError("phantom", "invalid noise sigma (must be finite and >= 0)");
    if (!std::isfinite(o.blurSigmaVoxels) || o.blurSigmaVoxels < 0.0 || o.blurSigmaVoxels > 20.0)
        throw InputError("phantom", "invalid blur sigma (must be between 0 and 20 voxels)");
}

} // namespace

Phantom makePhantom(const PhantomOptions& options)
{
    validate(options);
    checkInterrupt(options.interrupter, 0);
    const openvdb::Coord dims = options.dims;

    Frame F;
    for (int a = 0; a < 3; ++a)
        F.spacing[a] = options.spacingMm[a] > 0.0 ? options.spacingMm[a] : kFovMm / double(dims[a]);
    // x, y centred on 0; z from 0 up (the volume spans [0, nz * sz]).
    F.origin =
        Vec3d(-0.5 * (dims.x() - 1) * F.spacing[0], -0.5 * (dims.y() - 1) * F.spacing[1], 0.5 * F.spacing[2]);
    F.centre = Vec3d(0.0, 0.0, 0.5 * dims.z() * F.spacing[2]);
    F.scale = std::min({dims.x() * F.spacing[0], dims.y() * F.spacing[1], dims.z() * F.spacing[2]}) / kFovMm;

    phantom_detail::ColonParams cp;
    cp.seed = options.seed;
    cp.taggedFluid = options.taggedFluid;
    cp.collapsed = options.collapsedSegment;
    const ColonModel colon = phantom_detail::buildColon(cp);
    const Body body = makeBody(options.seed);

    Phantom ph;
    CtVolume& vol = ph.volume;
    vol.dims = dims;
    vol.source = "phantom";
    vol.indexToWorld = makeIndexToWorld(F.spacing, F.origin);
    vol.hu.assign(vol.voxelCount(), hu::kAir);

    std::vector<double> ax(std::size_t(dims.x())), ay(std::size_t(dims.y()));
    for (int i = 0; i < dims.x(); ++i) ax[std::size_t(i)] = F.toAnatomy(0, i);
    for (int j = 0; j < dims.y(); ++j) ay[std::size_t(j)] = F.toAnatomy(1, j);
    std::vector<std::uint64_t> airCount(std::size_t(dims.z()), 0), fluidCount(std::size_t(dims.z()), 0),
        tubeCount(std::size_t(dims.z()), 0);
    const std::optional<RectalTube> tube =
        options.rectalTube ? std::optional<RectalTube>(makeRectalTube(colon)) : std::nullopt;
    const std::size_t sliceSize = std::size_t(dims.x()) * std::size_t(dims.y());
    tbb::enumerable_thread_specific<ColonScratch> scratches;
    forEachSlice(dims.z(), options, 0, 60, [&](int k) {
        Slice sl{
            vol.hu.data() + std::size_t(k) * sliceSize, dims.x(), dims.y(), F.toAnatomy(2, k), &F, &ax, &ay};
        paintBody(sl, body);
        const auto counts = paintColon(sl, colon, scratches.local());
        airCount[std::size_t(k)] = counts.first;
        fluidCount[std::size_t(k)] = counts.second;
        if (tube) tubeCount[std::size_t(k)] = paintRectalTube(sl, *tube);
    });
    blurVolume(vol, options.blurSigmaVoxels, options);
    addNoise(vol, options.noiseSigmaHU, options.seed, options);
    checkInterrupt(options.interrupter, 100);

    PhantomTruth& t = ph.truth;
    t.seed = options.seed;
    t.anatomyScale = F.scale;
    t.wallThicknessMm = colon.wall * F.scale;
    t.lengthMm = colon.length * F.scale;
    for (const auto& s : colon.samples) {
        t.centerlineWorld.push_back(F.toWorld(s.p));
        t.radiusMm.push_back(s.rl * F.scale);
        t.arcLengthMm.push_back(s.s * F.scale);
    }
    for (const auto& p : colon.polyps)
        t.polyps.push_back({F.toWorld(p.center), p.radius * F.scale, p.s * F.scale});
    for (const auto& iv : colon.open) t.openIntervalsMm.emplace_back(iv.first * F.scale, iv.second * F.scale);
    for (const auto& iv : colon.pools)
        t.fluidIntervalsMm.emplace_back(iv.first * F.scale, iv.second * F.scale);
    for (const auto& sg : colon.segments)
        t.segments.push_back({sg.name, sg.begin * F.scale, sg.end * F.scale});
    for (const auto& l : body.lungs) t.lungCentersWorld.push_back(F.toWorld(l.c));
    for (int k = 0; k < dims.z(); ++k) {
        t.lumenAirVoxels += airCount[std::size_t(k)];
        t.fluidVoxels += fluidCount[std::size_t(k)];
        t.rectalTubeAirVoxels += tubeCount[std::size_t(k)];
    }
    if (tube) {
        t.rectalTubeWorld = std::make_pair(F.toWorld(tube->a), F.toWorld(tube->b));
        t.rectalTubeInnerRadiusMm = tube->inner * F.scale;
    }
    return ph;
}

std::string phantomTruthToJson(const Phantom& phantom)
{
    using nlohmann::json;
    const PhantomTruth& t = phantom.truth;
    const CtVolume& v = phantom.volume;
    auto r3 = [](double x) { return std::round(x * 1000.0) / 1000.0; };
    auto vec = [&](const openvdb::Vec3d& p) { return json::array({r3(p.x()), r3(p.y()), r3(p.z())}); };
    json j;
    j["source"] = "vdbslab phantom";
    j["dims"] = {v.dims.x(), v.dims.y(), v.dims.z()};
    const openvdb::Vec3d sp = v.spacing();
    j["spacing_mm"] = {sp.x(), sp.y(), sp.z()};
    j["origin_mm"] = vec(v.indexToWorldPoint(openvdb::Vec3d(0.0)));
    j["seed"] = t.seed;
    j["anatomy_scale"] = t.anatomyScale;
    j["length_mm"] = r3(t.lengthMm);
    j["wall_thickness_mm"] = t.wallThicknessMm;
    json cl = json::array(), radius = json::array(), arc = json::array();
    std::size_t open = 0;
    for (std::size_t i = 0; i < t.centerlineWorld.size(); ++i) {
        cl.push_back(vec(t.centerlineWorld[i]));
        radius.push_back(r3(t.radiusMm[i]));
        arc.push_back(r3(t.arcLengthMm[i]));
        open += t.radiusMm[i] > 0.0;
    }
    j["centerline_world_mm"] = cl;
    j["radius_mm"] = radius;
    j["arc_length_mm"] = arc;
    j["centerline_inside_fraction"] =
        t.centerlineWorld.empty() ? 0.0 : double(open) / double(t.centerlineWorld.size());
    json segs = json::array();
    for (const auto& s : t.segments)
        segs.push_back({{"name", s.name}, {"begin_mm", r3(s.beginMm)}, {"end_mm", r3(s.endMm)}});
    j["segments"] = segs;
    json polyps = json::array();
    for (const auto& p : t.polyps)
        polyps.push_back({{"center_world_mm", vec(p.centerWorld)},
                          {"radius_mm", r3(p.radiusMm)},
                          {"arc_length_mm", r3(p.arcLengthMm)}});
    j["polyps"] = polyps;
    auto intervals = [&](const std::vector<std::pair<double, double>>& iv) {
        json a = json::array();
        for (const auto& x : iv) a.push_back({r3(x.first), r3(x.second)});
        return a;
    };
    j["open_intervals_mm"] = intervals(t.openIntervalsMm);
    j["fluid_intervals_mm"] = intervals(t.fluidIntervalsMm);
    json lungs = json::array();
    for (const auto& c : t.lungCentersWorld) lungs.push_back(vec(c));
    j["lung_centers_world_mm"] = lungs;
    j["lumen_voxels"] = t.lumenAirVoxels;
    j["fluid_voxels"] = t.fluidVoxels;
    if (t.rectalTubeWorld)
        j["rectal_tube"] = {{"from_world_mm", vec(t.rectalTubeWorld->first)},
                            {"to_world_mm", vec(t.rectalTubeWorld->second)},
                            {"inner_radius_mm", r3(t.rectalTubeInnerRadiusMm)},
                            {"air_voxels", t.rectalTubeAirVoxels}};
    j["total_voxels"] = v.voxelCount();
    j["hu"] = {{"lumen_air", hu::kAir}, {"outside_air", hu::kAir},        {"lung", hu::kLung},
               {"fat", hu::kFat},       {"soft_tissue", hu::kSoftTissue}, {"tagged_fluid", hu::kTaggedFluid},
               {"bone", hu::kBone}};
    return j.dump(1);
}

} // namespace vdbslab
