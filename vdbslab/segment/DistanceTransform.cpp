// Exact squared EDT by the separable lower-envelope algorithm of Felzenszwalb & Huttenlocher
// (2012), applied along i, then j, then k, with per-axis weights for anisotropic spacing.
#include <vdbslab/segment/DistanceTransform.h>

#include <tbb/parallel_for.h>

#include <cmath>
#include <limits>

namespace vdbslab {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

/// One 1-D pass: f holds squared distances along a line (stride apart); w2 is spacing squared.
void envelope1D(float* f, std::size_t n, std::size_t stride, double w2, std::vector<float>& line,
                std::vector<int>& v, std::vector<double>& z)
{
    line.resize(n);
    v.resize(n);
    z.resize(n + 1);
    for (std::size_t q = 0; q < n; ++q) line[q] = f[q * stride];
    int k = -1;
    for (int q = 0; q < int(n); ++q) {
        if (line[q] == kInf) continue;
        double s = 0.0;
        while (k >= 0) {
            const int p = v[k];
            s = ((line[q] + w2 * q * q) - (line[p] + w2 * p * p)) / (2.0 * w2 * (q - p));
            if (s > z[k]) break;
            --k;
        }
        ++k;
        v[k] = q;
        z[k] = (k == 0) ? -std::numeric_limits<double>::infinity() : s;
        z[k + 1] = std::numeric_limits<double>::infinity();
    }
    if (k < 0) return; // the whole line is inside: distances stay infinite
    int j = 0;
    for (int q = 0; q < int(n); ++q) {
        while (z[j + 1] < q) ++j;
        const double d = q - v[j];
        f[q * stride] = float(w2 * d * d + line[v[j]]);
    }
}

} // namespace

std::vector<float> distanceToOff(const DenseMask& mask, const openvdb::Vec3d& spacingMm, bool threaded)
{
    // Pad by one off voxel on every side, so "outside the box counts as off" holds exactly.
    const openvdb::Coord d = mask.dims();
    const std::size_t nx = d.x() + 2, ny = d.y() + 2, nz = d.z() + 2;
    std::vector<float> f(nx * ny * nz, 0.0f);
    for (int k = 0; k < d.z(); ++k)
        for (int j = 0; j < d.y(); ++j)
            for (int i = 0; i < d.x(); ++i)
                if (mask.on[std::size_t(i) + std::size_t(d.x()) * (std::size_t(j) + std::size_t(d.y()) * k)])
                    f[(i + 1) + nx * ((j + 1) + ny * (k + 1))] = kInf;

    auto pass = [&](std::size_t lines, auto&& lineStart, std::size_t n, std::size_t stride, double w) {
        auto body = [&](const tbb::blocked_range<std::size_t>& r) {
            std::vector<float> line;
            std::vector<int> v;
            std::vector<double> z;
            for (std::size_t l = r.begin(); l != r.end(); ++l)
                envelope1D(&f[lineStart(l)], n, stride, w * w, line, v, z);
        };
        if (threaded)
            tbb::parallel_for(tbb::blocked_range<std::size_t>(0, lines), body);
        else
            body(tbb::blocked_range<std::size_t>(0, lines));
    };
    pass(
        ny * nz, [&](std::size_t l) { return l * nx; }, nx, 1, spacingMm[0]);
    pass(
        nx * nz, [&](std::size_t l) { return (l % nx) + nx * ny * (l / nx); }, ny, nx, spacingMm[1]);
    pass(
        nx * ny, [&](std::size_t l) { return l; }, nz, nx * ny, spacingMm[2]);

    std::vector<float> out(mask.on.size(), 0.0f);
    for (int k = 0; k < d.z(); ++k)
        for (int j = 0; j < d.y(); ++j)
            for (int i = 0; i < d.x(); ++i) {
                const std::size_t o =
                    std::size_t(i) + std::size_t(d.x()) * (std::size_t(j) + std::size_t(d.y()) * k);
                if (mask.on[o]) out[o] = std::sqrt(f[(i + 1) + nx * ((j + 1) + ny * (k + 1))]);
            }
    return out;
}

} // namespace vdbslab
