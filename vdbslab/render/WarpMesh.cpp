// vdbslab (internal): plane, portal-model and depth meshes, and the occlusion-compatible order
// (Li et al. 2001, Fig. 3, Fig. 4, Fig. 8; McMillan 1997, ch. 5). See WarpMesh.h.
#include "render/WarpMesh.h"

#include <algorithm>
#include <cmath>

namespace vdbslab::render_detail {

namespace {

/// Triangulates an nx x ny vertex grid (row-major, starting at vertex `base`).
void gridTriangles(WarpMesh& m, std::uint32_t base, int nx, int ny)
{
    for (int j = 0; j + 1 < ny; ++j) {
        for (int i = 0; i + 1 < nx; ++i) {
            const std::uint32_t a = base + std::uint32_t(j * nx + i), b = a + 1, c = a + std::uint32_t(nx),
                                d = c + 1;
            m.triangles.insert(m.triangles.end(), {a, b, d, a, d, c});
        }
    }
}

} // namespace

std::uint32_t addVertex(WarpMesh& m, const SlabProjection& p, double x, double y, double lambda)
{
    m.position.push_back(openvdb::Vec3f(p.point(x - 0.5, y - 0.5, lambda)));
    m.texel.emplace_back(float(x), float(y));
    return std::uint32_t(m.position.size() - 1);
}

std::vector<double> gridStops(int n, int g)
{
    std::vector<double> s;
    for (int k = 0; k < n; k += g) s.push_back(k + 0.5);
    if (s.back() < n - 0.5) s.push_back(n - 0.5);
    if (s.size() == 1) s.push_back(s[0]); // a one-texel image: a degenerate (empty) quad
    return s;
}

double vertexDepth(const SlabImage& image, const PortalFrame* frame, double x, double y)
{
    const SlabProjection& p = image.proj;
    const std::size_t i = std::size_t(y - 0.5) * p.width + std::size_t(x - 0.5);
    const float d = image.depth[i];
    const double lambda = d == Image::kNoHit ? p.thickness : std::clamp(double(d), 0.0, p.thickness);
    // A ray opaque from the start shows the wall that the front face cuts: that texel belongs
    // on the portal model's wall, not on the face.
    if (frame && d != Image::kNoHit && lambda < kCutFaceDepth) return frame->depth(x, y);
    return lambda;
}

WarpMesh planeMesh(const SlabImage& image)
{
    const SlabProjection& p = image.proj;
    WarpMesh m;
    const double mid = 0.5 * p.thickness;
    for (double y : {0.0, double(p.height)})
        for (double x : {0.0, double(p.width)}) addVertex(m, p, x, y, mid);
    gridTriangles(m, 0, 2, 2);
    return m;
}

PortalFrame portalFrame(const SlabImage& image, const SlabSet& set, std::uint32_t slab)
{
    const SlabProjection& p = image.proj;
    // Back portals: towards +w the portals where this slab is the lower one, towards -w the upper.
    const bool up = p.sigma > 0;
    const std::vector<std::uint32_t>& begin = up ? set.upBegin : set.downBegin;
    const std::vector<std::uint32_t>& list = up ? set.upPortals : set.downPortals;
    double u0 = INFINITY, u1 = -INFINITY, v0 = INFINITY, v1 = -INFINITY;
    if (slab + 1 < begin.size()) {
        for (std::uint32_t k = begin[slab]; k < begin[slab + 1]; ++k) {
            const Portal& pt = set.portals[list[k]];
            u0 = std::min(u0, pt.u0 - 0.5), u1 = std::max(u1, pt.u1 + 0.5);
            v0 = std::min(v0, pt.v0 - 0.5), v1 = std::max(v1, pt.v1 + 0.5);
        }
    }
    PortalFrame f;
    f.thickness = p.thickness;
    f.xs[3] = p.width, f.ys[3] = p.height;
    if (!(u0 < u1)) { // no back portal: the far wall closes the slab
        f.open = false;
        f.xs[1] = f.xs[2] = 0.5 * p.width, f.ys[1] = f.ys[2] = 0.5 * p.height;
        return f;
    }
    // The rectangle on the back face, seen along the direction on the front face, in texels.
    const double T = p.thickness;
    auto tx = [&](double u) { return std::clamp((u - T * p.qu - p.u0) / p.h + 0.5, 0.0, double(p.width)); };
    auto ty = [&](double v) { return std::clamp((v - T * p.qv - p.v0) / p.h + 0.5, 0.0, double(p.height)); };
    f.xs[1] = tx(u0), f.xs[2] = tx(u1), f.ys[1] = ty(v0), f.ys[2] = ty(v1);
    return f;
}

double PortalFrame::depth(double x, double y) const
{
    if (!open) return thickness;
    // Piecewise bilinear over the 3 x 3 cells; depth T on the inner 2 x 2 vertices, 0 outside.
    auto ramp = [](const double* s, double t) {
        if (t <= s[1]) return s[1] > s[0] ? std::clamp((t - s[0]) / (s[1] - s[0]), 0.0, 1.0) : 1.0;
        if (t <= s[2]) return 1.0;
        return s[3] > s[2] ? std::clamp((s[3] - t) / (s[3] - s[2]), 0.0, 1.0) : 1.0;
    };
    return thickness * ramp(xs, x) * ramp(ys, y);
}

WarpMesh portalMesh(const SlabImage& image, const SlabSet& set, std::uint32_t slab)
{
    const SlabProjection& p = image.proj;
    const PortalFrame f = portalFrame(image, set, slab);
    WarpMesh m;
    if (!f.open) { // a closed slab: one plane on its back face
        for (double y : {0.0, double(p.height)})
            for (double x : {0.0, double(p.width)}) addVertex(m, p, x, y, p.thickness);
        gridTriangles(m, 0, 2, 2);
        return m;
    }
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) addVertex(m, p, f.xs[i], f.ys[j], f.depth(f.xs[i], f.ys[j]));
    gridTriangles(m, 0, 4, 4);
    return m;
}

WarpMesh depthMesh(const SlabImage& image, int gridPixels, const PortalFrame* frame)
{
    const SlabProjection& p = image.proj;
    const std::vector<double> xs = gridStops(p.width, std::max(1, gridPixels));
    const std::vector<double> ys = gridStops(p.height, std::max(1, gridPixels));
    WarpMesh m;
    m.position.reserve(xs.size() * ys.size());
    m.texel.reserve(xs.size() * ys.size());
    for (double y : ys)
        for (double x : xs) addVertex(m, p, x, y, vertexDepth(image, frame, x, y));
    gridTriangles(m, 0, int(xs.size()), int(ys.size()));
    return m;
}

openvdb::Vec2d epipole(const SlabProjection& p, const openvdb::Vec3d& eye)
{
    const double lambda = p.sigma * (eye[p.axis] - p.wFront);
    const double fu = eye[p.u] - lambda * p.qu, fv = eye[p.v] - lambda * p.qv;
    return {(fu - p.u0) / p.h + 0.5, (fv - p.v0) / p.h + 0.5};
}

void occlusionOrder(const WarpMesh& mesh, const openvdb::Vec2d& e, std::vector<std::uint32_t>& order,
                    std::vector<float>& key)
{
    const std::size_t n = mesh.triangleCount();
    order.resize(n);
    if (n == 0) return;
    // Bucket the centroid distances into about 4 buckets per triangle: exact order wherever
    // triangles are apart by more than a bucket, and ties kept in index order (stable).
    key.resize(n);
    float kmax = 0.0f;
    for (std::size_t t = 0; t < n; ++t) {
        const openvdb::Vec2f& a = mesh.texel[mesh.triangles[3 * t]];
        const openvdb::Vec2f& b = mesh.texel[mesh.triangles[3 * t + 1]];
        const openvdb::Vec2f& c = mesh.texel[mesh.triangles[3 * t + 2]];
        const double cx = (a[0] + b[0] + c[0]) / 3.0 - e[0], cy = (a[1] + b[1] + c[1]) / 3.0 - e[1];
        key[t] = float(std::sqrt(cx * cx + cy * cy));
        kmax = std::max(kmax, key[t]);
    }
    const std::size_t buckets = std::min<std::size_t>(4 * n + 1, 1 << 16);
    const float scale = kmax > 0.0f ? float(buckets - 1) / kmax : 0.0f;
    std::vector<std::uint32_t> count(buckets + 1, 0);
    for (std::size_t t = 0; t < n; ++t) ++count[std::size_t(key[t] * scale) + 1];
    for (std::size_t b = 1; b <= buckets; ++b) count[b] += count[b - 1];
    for (std::size_t t = 0; t < n; ++t) order[count[std::size_t(key[t] * scale)]++] = std::uint32_t(t);
    if (mesh.blank.size() == n)
        order.erase(
            std::remove_if(order.begin(), order.end(), [&](std::uint32_t t) { return mesh.blank[t] != 0; }),
            order.end());
}

NonZeroTexels::NonZeroTexels(const SlabImage& image) : mWidth(image.proj.width), mHeight(image.proj.height)
{
    if (mWidth < 1 || mHeight < 1 || image.rgba.width() != mWidth || image.rgba.height() != mHeight) {
        mWidth = mHeight = 0;
        return;
    }
    // Summed-area table of non-zero texels: any rectangle's count in four look-ups.
    mSat.assign(std::size_t(mWidth + 1) * (mHeight + 1), 0);
    for (int y = 0; y < mHeight; ++y) {
        std::uint32_t row = 0;
        for (int x = 0; x < mWidth; ++x) {
            row += image.rgba(x, y) != 0 ? 1u : 0u;
            at(x + 1, y + 1) = at(x + 1, y) + row;
        }
    }
}

bool NonZeroTexels::anyRead(double s0, double s1, double t0, double t1) const
{
    if (mSat.empty()) return true;
    // A fetch at texel coordinate s reads texels floor(s - 0.5) and the next, clamped to the image.
    auto texelRange = [](double lo, double hi, int size, int& a, int& b) {
        const double l = std::floor(lo - 0.5) - 1.0, u = std::floor(hi - 0.5) + 2.0;
        a = int(std::clamp(l, 0.0, double(size - 1))), b = int(std::clamp(u, 0.0, double(size - 1)));
    };
    int x0, x1, y0, y1;
    texelRange(s0, s1, mWidth, x0, x1);
    texelRange(t0, t1, mHeight, y0, y1);
    return at(x1 + 1, y1 + 1) - at(x0, y1 + 1) - at(x1 + 1, y0) + at(x0, y0) != 0;
}

void markBlankTriangles(WarpMesh& m, const SlabImage& image)
{
    markBlankTriangles(m, NonZeroTexels(image));
}

void markBlankTriangles(WarpMesh& m, const NonZeroTexels& texels)
{
    const std::size_t n = m.triangleCount();
    m.blank.assign(n, 0);
    if (texels.empty()) return;
    for (std::size_t t = 0; t < n; ++t) {
        float s0 = INFINITY, s1 = -INFINITY, t0 = INFINITY, t1 = -INFINITY;
        bool finite = true;
        for (int c = 0; c < 3; ++c) {
            const openvdb::Vec2f& q = m.texel[m.triangles[3 * t + std::size_t(c)]];
            finite = finite && std::isfinite(q[0]) && std::isfinite(q[1]);
            s0 = std::min(s0, q[0]), s1 = std::max(s1, q[0]), t0 = std::min(t0, q[1]),
            t1 = std::max(t1, q[1]);
        }
        if (finite) m.blank[t] = texels.anyRead(s0, s1, t0, t1) ? 0 : 1;
    }
}

} // namespace vdbslab::render_detail
