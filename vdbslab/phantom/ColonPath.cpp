// vdbslab: the phantom's colon model. See ColonPath.h.
#include "ColonPath.h"

#include <algorithm>
#include <array>
#include <limits>

namespace vdbslab::phantom_detail {

std::uint64_t mixSeed(std::uint64_t a, std::uint64_t b)
{
    std::uint64_t z = a * 0x9E3779B97F4A7C15ull + b + 0x632BE59BD9B4E019ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

namespace {

double smoothstep(double t)
{
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

// Control points, rectum (low, midline, posterior) to caecum (low right). Anatomy mm.
const std::array<Vec3d, 29> kControl = {{
    {0, -25, 30},     {2, -38, 52},     {4, -38, 78},                                    // rectum
    {25, -15, 98},    {38, 20, 104},    {18, 48, 108},   {-18, 50, 100},  {-28, 22, 82}, // sigmoid
    {-50, -8, 70},    {-82, 5, 72},     {-88, 38, 92},   {-100, 15, 125}, {-112, -26, 160},
    {-113, -25, 210}, {-108, -15, 250},                                                  // descending
    {-85, 12, 264},                                                                      // splenic flexure
    {-62, 45, 245},   {-45, 65, 205},   {-25, 65, 162},  {5, 62, 152},    {30, 66, 178}, // transverse
    {50, 64, 212},    {75, 45, 240},    {96, 15, 254},                                   // hepatic flexure
    {113, -15, 240},  {116, -22, 190},  {113, -18, 140},                                 // ascending
    {106, -8, 100},   {98, 5, 80}                                                        // caecum
}};

struct SegmentSpec
{
    const char* name;
    double fromControl; ///< fractional control index where it begins
    double radius;      ///< base lumen radius, mm
    double foldMin, foldMax;
};
const std::array<SegmentSpec, 6> kSegments = {{
    {"rectum", 0.0, 21.0, 0.0, 0.0},
    {"sigmoid", 2.0, 14.0, 0.12, 0.20},
    {"descending", 11.0, 15.5, 0.25, 0.35},
    {"transverse", 15.0, 19.0, 0.25, 0.35},
    {"ascending", 23.0, 21.0, 0.25, 0.35},
    {"caecum", 26.4, 24.0, 0.18, 0.26},
}};

constexpr double kFoldSigma = 2.2; // fold half-thickness (Gaussian sigma), mm
constexpr double kFoldPeriod = 25.0;
constexpr double kBlend = 12.0; // radius transition between segments, mm

// Centripetal Catmull-Rom between p1 and p2.
Vec3d catmullRom(const Vec3d& p0, const Vec3d& p1, const Vec3d& p2, const Vec3d& p3, double u)
{
    auto knot = [](const Vec3d& a, const Vec3d& b) { return std::max(std::sqrt((b - a).length()), 1e-6); };
    const double t0 = 0.0, t1 = t0 + knot(p0, p1), t2 = t1 + knot(p1, p2), t3 = t2 + knot(p2, p3);
    const double t = t1 + (t2 - t1) * u;
    auto lerp = [t](const Vec3d& a, const Vec3d& b, double ta, double tb) {
        return a * ((tb - t) / (tb - ta)) + b * ((t - ta) / (tb - ta));
    };
    const Vec3d a1 = lerp(p0, p1, t0, t1), a2 = lerp(p1, p2, t1, t2), a3 = lerp(p2, p3, t2, t3);
    const Vec3d b1 = lerp(a1, a2, t0, t2), b2 = lerp(a2, a3, t1, t3);
    return lerp(b1, b2, t1, t2);
}

ColonModel buildWithJitter(const ColonParams& params, double jitterScale)
{
    Rng rng(mixSeed(params.seed, 0xC0105ull));
    ColonModel m;

    // 1. Control points: per-point jitter and a seeded sigmoid loop amplitude.
    std::vector<Vec3d> ctrl(kControl.begin(), kControl.end());
    const double loop = rng.uniform(0.9, 1.1);
    Vec3d sigCentre(0.0);
    for (int i = 2; i <= 11; ++i) sigCentre += ctrl[i];
    sigCentre /= 10.0;
    for (int i = 3; i <= 10; ++i)
        ctrl[i] = sigCentre + (ctrl[i] - sigCentre) * (1.0 + (loop - 1.0) * jitterScale);
    for (std::size_t i = 0; i < ctrl.size(); ++i) {
        const double amp = (i < 3 ? 2.0 : 5.0) * jitterScale;
        for (int a = 0; a < 3; ++a) ctrl[i][a] += rng.uniform(-amp, amp);
    }

    // 2. Dense curve and its arc length, then resampled every millimetre.
    const int perSpan = 64;
    std::vector<Vec3d> ext;
    ext.push_back(ctrl[0] * 2.0 - ctrl[1]);
    ext.insert(ext.end(), ctrl.begin(), ctrl.end());
    ext.push_back(ctrl.back() * 2.0 - ctrl[ctrl.size() - 2]);
    std::vector<Vec3d> dense;
    for (std::size_t sp = 0; sp + 1 < ctrl.size(); ++sp)
        for (int t = 0; t < perSpan; ++t)
            dense.push_back(catmullRom(ext[sp], ext[sp + 1], ext[sp + 2], ext[sp + 3], double(t) / perSpan));
    dense.push_back(ctrl.back());
    std::vector<double> arc(dense.size(), 0.0);
    for (std::size_t i = 1; i < dense.size(); ++i) arc[i] = arc[i - 1] + (dense[i] - dense[i - 1]).length();
    m.length = arc.back();
    auto arcAtControl = [&](double c) {
        const double f = c * perSpan;
        const std::size_t i = std::min(std::size_t(f), dense.size() - 2);
        return arc[i] + (arc[i + 1] - arc[i]) * (f - double(i));
    };

    const int n = int(std::floor(m.length)) + 1;
    m.samples.resize(std::size_t(n) + (m.length - double(n - 1) > 0.3 ? 1 : 0));
    std::size_t j = 0;
    for (std::size_t k = 0; k < m.samples.size(); ++k) {
        const double s = k + 1 == m.samples.size() ? m.length : std::min(double(k), m.length); // ends at L
        while (j + 2 < arc.size() && arc[j + 1] < s) ++j;
        const double f = (s - arc[j]) / std::max(arc[j + 1] - arc[j], 1e-12);
        m.samples[k].p = dense[j] + (dense[j + 1] - dense[j]) * std::clamp(f, 0.0, 1.0);
        m.samples[k].s = s;
    }
    for (std::size_t k = 0; k < m.samples.size(); ++k) {
        const std::size_t a = k == 0 ? 0 : k - 1, b = std::min(k + 1, m.samples.size() - 1);
        Vec3d t = m.samples[b].p - m.samples[a].p;
        m.samples[k].tangent = t / std::max(t.length(), 1e-12);
    }

    // 3. Segments, base radius, folds.
    std::vector<double> segRadius;
    std::vector<std::pair<double, double>> foldDepth;
    for (std::size_t sg = 0; sg < kSegments.size(); ++sg) {
        ColonSegment seg;
        seg.name = kSegments[sg].name;
        seg.begin = sg == 0 ? 0.0 : arcAtControl(kSegments[sg].fromControl);
        seg.end = sg + 1 < kSegments.size() ? arcAtControl(kSegments[sg + 1].fromControl) : m.length;
        m.segments.push_back(seg);
        segRadius.push_back(kSegments[sg].radius * rng.uniform(0.94, 1.06));
    }
    std::vector<double> foldD;
    for (std::size_t sg = 0; sg < kSegments.size(); ++sg) {
        if (kSegments[sg].foldMax <= 0.0) continue;
        const ColonSegment& seg = m.segments[sg];
        for (double f = seg.begin + rng.uniform(0.4, 1.0) * kFoldPeriod; f < seg.end - 8.0;
             f += kFoldPeriod * rng.uniform(0.82, 1.18)) {
            m.folds.push_back(f);
            foldD.push_back(rng.uniform(kSegments[sg].foldMin, kSegments[sg].foldMax));
        }
    }

    // Collapsed stretch in the middle of the descending colon.
    const ColonSegment& desc = m.segments[2];
    const double sc = 0.5 * (desc.begin + desc.end) + rng.uniform(-10.0, 10.0);
    const double hc = rng.uniform(16.0, 19.0);
    const double taper = 12.0;
    if (params.collapsed) {
        m.open = {{0.0, sc - hc}, {sc + hc, m.length}};
    } else {
        m.open = {{0.0, m.length}};
    }

    for (ColonSample& smp : m.samples) {
        const double s = smp.s;
        double r = segRadius[0];
        for (std::size_t sg = 1; sg < m.segments.size(); ++sg)
            r += (segRadius[sg] - segRadius[sg - 1]) *
                 smoothstep((s - m.segments[sg].begin + kBlend) / (2 * kBlend));
        r *= 0.55 + 0.45 * smoothstep(s / 25.0); // the rectum narrows toward the anal canal
        smp.r0 = r;
        double fold = 0.0;
        for (std::size_t f = 0; f < m.folds.size(); ++f) {
            const double d = (s - m.folds[f]) / kFoldSigma;
            if (std::abs(d) < 4.0) fold += foldD[f] * std::exp(-0.5 * d * d);
        }
        smp.rl = r * (1.0 - std::min(fold, 0.45));
        smp.ro = smp.rl + m.wall;
        if (params.collapsed) {
            const double d = std::abs(s - sc);
            smp.rl *= smoothstep((d - hc) / taper);
            if (d < hc) smp.rl = 0.0;
            smp.ro = smp.rl + m.wall;
            if (d < hc + taper) smp.ro = std::max(smp.ro, 2.0 * m.wall);
        }
        m.maxOuterRadius = std::max(m.maxOuterRadius, smp.ro);
    }
    auto sampleAt = [&](double s) -> const ColonSample& {
        return m.samples[std::min(m.samples.size() - 1, std::size_t(std::max(0.0, std::round(s))))];
    };

    // 4. Tagged fluid pools: the dependent (posterior, low y) part of rectum, transverse and
    // ascending colon, with a flat level above the centerline at the pool's middle.
    if (params.taggedFluid) {
        const double transverseLow = arcAtControl(18.5) + rng.uniform(-10.0, 10.0);
        const ColonSegment& asc = m.segments[4];
        m.pools = {
            {8.0, 58.0}, {transverseLow - 45.0, transverseLow + 45.0}, {asc.begin + 25.0, asc.end - 5.0}};
        for (const auto& pool : m.pools) {
            const ColonSample& mid = sampleAt(0.5 * (pool.first + pool.second));
            const double level = mid.p.y() + rng.uniform(0.25, 0.4) * mid.r0;
            for (ColonSample& smp : m.samples) {
                if (smp.s < pool.first || smp.s > pool.second) continue;
                const double w = smoothstep(std::min(smp.s - pool.first, pool.second - smp.s) / 15.0);
                const double bottom = smp.p.y() - smp.r0;
                const double top = std::min(level, smp.p.y() + 0.45 * smp.r0); // air stays on top
                smp.fluidLevelY = bottom + (top - bottom) * w;
            }
        }
    }

    // 5. Polyps on the wall, between folds, away from fluid and the collapsed stretch.
    std::vector<double> radii = {3.0, 4.0, 5.0, 6.0, 7.0, 8.0};
    for (std::size_t i = radii.size() - 1; i > 0; --i) std::swap(radii[i], radii[rng.next() % (i + 1)]);
    const int count = 4 + int(rng.next() % 3);
    std::sort(radii.begin(), radii.begin() + count, std::greater<double>()); // big ones first
    for (int p = 0; p < count; ++p) {
        const double rp = radii[std::size_t(p)];
        for (int attempt = 0; attempt < 200; ++attempt) {
            const ColonSegment& seg = m.segments[rng.next() % m.segments.size()];
            if (seg.end - seg.begin < 60.0) continue;
            double s = rng.uniform(seg.begin + 20.0, seg.end - 20.0);
            // snap to the middle between the two folds around s
            auto it = std::upper_bound(m.folds.begin(), m.folds.end(), s);
            if (it != m.folds.begin() && it != m.folds.end() && *it - *(it - 1) < 2.0 * kFoldPeriod)
                s = 0.5 * (*it + *(it - 1));
            if (s < seg.begin + 15.0 || s > seg.end - 15.0) continue;
            if (std::abs(s - sc) < hc + taper + 25.0) continue;
            bool ok = true;
            for (const auto& pool : m.pools) ok = ok && (s < pool.first - 15.0 || s > pool.second + 15.0);
            for (const ColonPolyp& q : m.polyps) ok = ok && std::abs(q.s - s) > 40.0;
            const ColonSample& smp = sampleAt(s);
            if (!ok || rp > 0.4 * smp.rl) continue;
            // Drawn z, y, x: the order GCC evaluated the constructor's arguments in before the
            // draws were sequenced, so every seed keeps its phantom (and the measured figures).
            const double uz = rng.normal(), uy = rng.normal(), ux = rng.normal();
            Vec3d u(ux, uy, uz);
            u -= smp.tangent * u.dot(smp.tangent);
            if (u.length() < 1e-3) continue;
            u.normalize();
            ColonPolyp polyp;
            polyp.radius = rp;
            polyp.s = smp.s;
            polyp.center = smp.p + u * (smp.rl - 0.3 * rp);
            m.polyps.push_back(polyp);
            break;
        }
    }
    std::sort(m.polyps.begin(), m.polyps.end(),
              [](const ColonPolyp& a, const ColonPolyp& b) { return a.s < b.s; });
    return m;
}

} // namespace

double minSelfGap(const ColonModel& model, double sampleStepMm)
{
    std::vector<const ColonSample*> sub;
    double next = 0.0;
    for (const ColonSample& s : model.samples)
        if (s.s >= next) {
            sub.push_back(&s);
            next = s.s + sampleStepMm;
        }
    double gap = std::numeric_limits<double>::infinity();
    for (std::size_t a = 0; a < sub.size(); ++a)
        for (std::size_t b = a + 1; b < sub.size(); ++b) {
            const double reach = sub[a]->ro + sub[b]->ro;
            if (sub[b]->s - sub[a]->s < 2.0 * reach + 10.0) continue; // neighbours along the tube
            gap = std::min(gap, (sub[a]->p - sub[b]->p).length() - reach);
        }
    return gap;
}

ColonModel buildColon(const ColonParams& params)
{
    constexpr double kMinGap = 6.0;
    for (double jitter : {1.0, 0.6, 0.3}) {
        ColonModel m = buildWithJitter(params, jitter);
        if (minSelfGap(m) >= kMinGap) return m;
    }
    return buildWithJitter(params, 0.0);
}

} // namespace vdbslab::phantom_detail
