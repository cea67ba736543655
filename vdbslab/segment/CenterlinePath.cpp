// Centerline post-processing: Gaussian smoothing of the voxel path in arc length (kept inside the
// lumen), resampling at a fixed arc-length step, and the camera frame: view direction = chord of
// the path over a look-ahead window, up = rotation-minimising frame by the double reflection
// method (Wang, Juettler, Zheng & Liu, "Computation of rotation minimizing frames", ACM Transactions
// on Graphics 27(1), 2008). A rotation-minimising frame turns the up vector only as much as the
// direction turns, so the fly-through camera never rolls or flips by itself (a Frenet frame flips
// at every inflection of the path).
#include "segment/CenterlineDetail.h"

#include <algorithm>
#include <cmath>

namespace vdbslab::centerline_detail {

using openvdb::Vec3d;

namespace {

std::vector<double> arcLengths(const std::vector<Vec3d>& p)
{
    std::vector<double> s(p.size(), 0.0);
    for (std::size_t i = 1; i < p.size(); ++i) s[i] = s[i - 1] + (p[i] - p[i - 1]).length();
    return s;
}

/// The point at arc length t on the polyline (p, s), clamped to its ends.
Vec3d pointAt(const std::vector<Vec3d>& p, const std::vector<double>& s, double t)
{
    if (t <= 0.0) return p.front();
    if (t >= s.back()) return p.back();
    const std::size_t i =
        std::size_t(std::upper_bound(s.begin(), s.end(), t) - s.begin()); // s[i-1] <= t < s[i]
    const double len = s[i] - s[i - 1];
    const double f = len > 0.0 ? (t - s[i - 1]) / len : 0.0;
    return p[i - 1] + (p[i] - p[i - 1]) * f;
}

/// A unit vector orthogonal to t, as close as possible to `prefer`.
Vec3d orthogonalTo(const Vec3d& t, const Vec3d& prefer)
{
    for (const Vec3d& c : {prefer, Vec3d(0, 0, 1), Vec3d(1, 0, 0)}) {
        Vec3d u = c - t * c.dot(t);
        if (u.length() > 0.1) return u.unit();
    }
    return Vec3d(0, 1, 0);
}

} // namespace

ResampledPath smoothAndResample(const std::vector<Vec3d>& points, double sigmaMm, double stepMm,
                                const std::function<bool(const Vec3d&)>& inside)
{
    ResampledPath out;
    if (points.size() < 2) {
        out.points = points;
        out.arcLengthMm.assign(points.size(), 0.0);
        return out;
    }
    const std::vector<double> s = arcLengths(points);

    // Kernel-weighted local linear regression in arc length (Gaussian weights, window 3 sigma):
    // in the interior it is a Gaussian average; near the ends, where the window is one-sided, a
    // plain average would pull the path inwards and leave the voxel zig-zag in place, whereas the
    // local linear fit has no boundary bias. A point that would leave the lumen moves only part
    // way (halving towards the voxel centre, which is inside).
    std::vector<Vec3d> smooth(points.size());
    const double h = 3.0 * sigmaMm;
    std::size_t lo = 0;
    for (std::size_t i = 0; i < points.size(); ++i) {
        if (sigmaMm <= 0.0) {
            smooth[i] = points[i];
            continue;
        }
        while (s[i] - s[lo] > h) ++lo;
        double s0 = 0.0, s1 = 0.0, s2 = 0.0;
        Vec3d t0(0.0), t1(0.0);
        for (std::size_t j = lo; j < points.size() && s[j] - s[i] <= h; ++j) {
            const double d = s[j] - s[i];
            const double w = std::exp(-0.5 * d * d / (sigmaMm * sigmaMm));
            s0 += w;
            s1 += w * d;
            s2 += w * d * d;
            t0 += points[j] * w;
            t1 += points[j] * (w * d);
        }
        const double det = s0 * s2 - s1 * s1;
        Vec3d q = det > 1e-9 * s0 * s2 ? (t0 * s2 - t1 * s1) / det : t0 / s0;
        for (int tries = 0; tries < 8 && !inside(q); ++tries) q = (q + points[i]) * 0.5;
        smooth[i] = inside(q) ? q : points[i];
    }

    // Resample at the fixed step; the last step is shorter unless the length is a multiple.
    const std::vector<double> ss = arcLengths(smooth);
    const double length = ss.back();
    const std::size_t n = std::size_t(std::floor(length / stepMm + 1e-9));
    for (std::size_t k = 0; k <= n; ++k) {
        const double t = std::min(double(k) * stepMm, length);
        Vec3d q = pointAt(smooth, ss, t);
        if (!inside(q)) {
            // A chord between two inside points can clip a wall corner: use the nearer vertex.
            const std::size_t i = std::min<std::size_t>(
                std::size_t(std::upper_bound(ss.begin(), ss.end(), t) - ss.begin()), smooth.size() - 1);
            q = (i > 0 && t - ss[i - 1] < ss[i] - t) ? smooth[i - 1] : smooth[i];
        }
        out.points.push_back(q);
        out.arcLengthMm.push_back(t);
    }
    if (length - double(n) * stepMm > 1e-6 * stepMm || out.points.size() < 2) {
        out.points.push_back(smooth.back());
        out.arcLengthMm.push_back(length);
    }
    return out;
}

std::vector<CameraPathPoint> cameraFrames(const ResampledPath& path, double lookAheadMm)
{
    const std::vector<Vec3d>& points = path.points;
    std::vector<CameraPathPoint> out(points.size());
    if (points.empty()) return out;
    const std::vector<double> s = arcLengths(points);

    // View direction: the chord over [s - a, s + a], clamped at the ends; it averages the tangent
    // over a few millimetres so the view does not jitter with the remaining voxel noise.
    const double a = std::max(lookAheadMm, 1e-6);
    Vec3d last(0, 0, 1);
    if (points.size() > 1 && (points.back() - points.front()).length() > 0.0)
        last = (points.back() - points.front()).unit();
    for (std::size_t i = 0; i < points.size(); ++i) {
        const Vec3d chord = pointAt(points, s, s[i] + a) - pointAt(points, s, s[i] - a);
        const Vec3d dir = chord.length() > 1e-9 ? chord.unit() : last;
        out[i].position = points[i];
        out[i].direction = dir;
        out[i].arcLengthMm = path.arcLengthMm[i];
        last = dir;
    }

    // Up: start from the world anterior direction (a supine patient's "up"), then transport it
    // by double reflection: reflect the frame in the bisector plane of the chord x_i -> x_{i+1},
    // then in the plane that maps the reflected tangent onto t_{i+1}.
    Vec3d r = orthogonalTo(out[0].direction, Vec3d(0, 1, 0));
    out[0].up = r;
    for (std::size_t i = 0; i + 1 < out.size(); ++i) {
        const Vec3d& ti = out[i].direction;
        const Vec3d& tn = out[i + 1].direction;
        const Vec3d v1 = out[i + 1].position - out[i].position;
        const double c1 = v1.dot(v1);
        Vec3d rL = r, tL = ti;
        if (c1 > 1e-18) {
            rL = r - v1 * (2.0 / c1 * v1.dot(r));
            tL = ti - v1 * (2.0 / c1 * v1.dot(ti));
        }
        const Vec3d v2 = tn - tL;
        const double c2 = v2.dot(v2);
        Vec3d rn = c2 > 1e-18 ? rL - v2 * (2.0 / c2 * v2.dot(rL)) : rL;
        // Re-orthonormalise against rounding drift (the reflections are exact in theory).
        r = orthogonalTo(tn, rn);
        out[i + 1].up = r;
    }
    return out;
}

} // namespace vdbslab::centerline_detail
