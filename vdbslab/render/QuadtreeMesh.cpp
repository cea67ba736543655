// vdbslab (internal): the depth mesh of Li et al. 2001 (Fig. 8) on a restricted quadtree, as in
// terrain rendering (R. Pajarola, "Large scale terrain visualization using the restricted
// quadtree triangulation", IEEE Visualization 1998). See WarpMesh.h.
//
// Why: the regular grid's cost is per triangle (set-up, binning, order, one rasterizer call per
// tile), and most of a slab's depth image is planar: the back face where rays leave without a
// hit, the portal model's ramps, smooth wall. On the 512^3 phantom path the regular 4-texel grid
// draws about 27 k triangles per frame for the fragments that 2.2 k cover on the 128^3 one.
#include "render/WarpMesh.h"

#include <algorithm>
#include <cmath>
#include <optional>

namespace vdbslab::render_detail {

WarpMesh quadtreeDepthMesh(const SlabImage& image, int gridPixels, const PortalFrame* frame,
                           double toleranceVoxels, int maxLevels, const NonZeroTexels* texels)
{
    if (!(toleranceVoxels > 0.0) || maxLevels < 1) return depthMesh(image, gridPixels, frame);
    const SlabProjection& p = image.proj;
    const std::vector<double> xs = gridStops(p.width, std::max(1, gridPixels));
    const std::vector<double> ys = gridStops(p.height, std::max(1, gridPixels));
    const int nx = int(xs.size()), ny = int(ys.size()), cx = nx - 1, cy = ny - 1;
    std::vector<double> lambda(std::size_t(nx) * ny);
    for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i)
            lambda[std::size_t(j) * nx + i] = vertexDepth(image, frame, xs[i], ys[j]);
    auto lam = [&](int i, int j) { return lambda[std::size_t(j) * nx + i]; };

    // Block (i0, j0) of s x s cells is planar when every grid vertex in it lies within the
    // tolerance of the two triangles its corners make (diagonal a-d, as the regular grid's).
    auto planar = [&](int i0, int j0, int s) {
        const int i1 = i0 + s, j1 = j0 + s;
        const double za = lam(i0, j0), zb = lam(i1, j0), zc = lam(i0, j1), zd = lam(i1, j1);
        const double wx = xs[i1] - xs[i0], wy = ys[j1] - ys[j0];
        for (int j = j0; j <= j1; ++j) {
            const double fy = (ys[j] - ys[j0]) / wy;
            for (int i = i0; i <= i1; ++i) {
                const double fx = (xs[i] - xs[i0]) / wx;
                const double z =
                    fx >= fy ? za + fx * (zb - za) + fy * (zd - zb) : za + fy * (zc - za) + fx * (zd - zc);
                if (!(std::abs(lam(i, j) - z) <= toleranceVoxels)) return false; // NaN: not planar
            }
        }
        return true;
    };

    // A block merges only where its cells are all blank or all not (markBlankTriangles), so the
    // merged mesh draws no fragment that the regular grid leaves out.
    const std::optional<NonZeroTexels> own = texels ? std::nullopt : std::optional<NonZeroTexels>(image);
    const NonZeroTexels& nonZero = texels ? *texels : *own;
    std::vector<std::uint8_t> drawn(std::size_t(std::max(cx, 0)) * std::max(cy, 0), 1);
    for (int j = 0; j < cy; ++j)
        for (int i = 0; i < cx; ++i)
            drawn[std::size_t(j) * cx + i] = nonZero.anyRead(xs[i], xs[i + 1], ys[j], ys[j + 1]);
    auto sameDrawn = [&](int i0, int j0, int s) {
        for (int j = j0; j < j0 + s; ++j)
            for (int i = i0; i < i0 + s; ++i)
                if (drawn[std::size_t(j) * cx + i] != drawn[std::size_t(j0) * cx + i0]) return false;
        return true;
    };

    // Leaf level per cell, bottom-up: a block merges when its four children merged and it is
    // planar. Only whole blocks merge (the image's last, partial blocks stay fine).
    std::vector<std::uint8_t> level(std::size_t(std::max(cx, 0)) * std::max(cy, 0), 0);
    auto lev = [&](int i, int j) -> std::uint8_t& { return level[std::size_t(j) * cx + i]; };
    for (int l = 1; l <= maxLevels; ++l) {
        const int s = 1 << l, h = s / 2;
        bool any = false;
        for (int j0 = 0; j0 + s <= cy; j0 += s)
            for (int i0 = 0; i0 + s <= cx; i0 += s) {
                const bool children = lev(i0, j0) == l - 1 && lev(i0 + h, j0) == l - 1 &&
                                      lev(i0, j0 + h) == l - 1 && lev(i0 + h, j0 + h) == l - 1;
                if (!children || !sameDrawn(i0, j0, s) || !planar(i0, j0, s)) continue;
                for (int j = j0; j < j0 + s; ++j)
                    for (int i = i0; i < i0 + s; ++i) lev(i, j) = std::uint8_t(l);
                any = true;
            }
        if (!any) break;
    }
    // Restriction: edge neighbours differ by at most one level. Splitting a leaf gives four
    // children that merged before, so they stay valid leaves; levels only fall, so this ends.
    for (bool changed = true; changed;) {
        changed = false;
        auto split = [&](int i, int j) {
            const int l = lev(i, j), s = 1 << l, i0 = i & ~(s - 1), j0 = j & ~(s - 1);
            for (int y = j0; y < j0 + s; ++y)
                for (int x = i0; x < i0 + s; ++x) lev(x, y) = std::uint8_t(l - 1);
            changed = true;
        };
        for (int j = 0; j < cy; ++j)
            for (int i = 0; i < cx; ++i) {
                if (i + 1 < cx && lev(i, j) > lev(i + 1, j) + 1) split(i, j);
                if (i + 1 < cx && lev(i + 1, j) > lev(i, j) + 1) split(i + 1, j);
                if (j + 1 < cy && lev(i, j) > lev(i, j + 1) + 1) split(i, j);
                if (j + 1 < cy && lev(i, j + 1) > lev(i, j) + 1) split(i, j + 1);
            }
    }

    WarpMesh m;
    std::vector<std::uint32_t> id(std::size_t(nx) * ny, UINT32_MAX);
    auto vertex = [&](int i, int j) {
        std::uint32_t& v = id[std::size_t(j) * nx + i];
        if (v == UINT32_MAX) v = addVertex(m, p, xs[i], ys[j], lam(i, j));
        return v;
    };
    std::uint32_t ring[8];
    for (int j = 0; j < cy; ++j)
        for (int i = 0; i < cx; ++i) {
            const int l = lev(i, j), s = 1 << l, h = s / 2;
            if ((i & (s - 1)) || (j & (s - 1))) continue; // not the leaf's first cell
            const std::uint32_t a = vertex(i, j), b = vertex(i + s, j), c = vertex(i, j + s),
                                d = vertex(i + s, j + s);
            // A finer neighbour across an edge puts a vertex at its midpoint.
            const bool below = l > 0 && j > 0 && lev(i, j - 1) < l;
            const bool right = l > 0 && i + s < cx && lev(i + s, j) < l;
            const bool above = l > 0 && j + s < cy && lev(i, j + s) < l;
            const bool left = l > 0 && i > 0 && lev(i - 1, j) < l;
            if (!(below || right || above || left)) {
                m.triangles.insert(m.triangles.end(), {a, b, d, a, d, c});
                continue;
            }
            // The boundary, counter-clockwise like a, b, d, with the finer neighbours' midpoints.
            int n = 0, corner[4];
            corner[0] = n, ring[n++] = a;
            if (below) ring[n++] = vertex(i + h, j);
            corner[1] = n, ring[n++] = b;
            if (right) ring[n++] = vertex(i + s, j + h);
            corner[2] = n, ring[n++] = d;
            if (above) ring[n++] = vertex(i + h, j + s);
            corner[3] = n, ring[n++] = c;
            if (left) ring[n++] = vertex(i, j + h);
            // A corner on no split edge sees the whole boundary: a fan from it takes n - 2
            // triangles. Else (split edges facing each other, or three or four) a fan from the
            // centre, n triangles.
            const bool free[4] = {!below && !left, !below && !right, !right && !above, !above && !left};
            const int apex = free[0] ? 0 : free[1] ? 1 : free[2] ? 2 : free[3] ? 3 : -1;
            if (apex >= 0) {
                const int a0 = corner[apex];
                for (int k = 1; k + 1 < n; ++k)
                    m.triangles.insert(m.triangles.end(),
                                       {ring[a0], ring[(a0 + k) % n], ring[(a0 + k + 1) % n]});
            } else {
                const std::uint32_t centre = vertex(i + h, j + h);
                for (int k = 0; k < n; ++k)
                    m.triangles.insert(m.triangles.end(), {centre, ring[k], ring[(k + 1) % n]});
            }
        }
    return m;
}

} // namespace vdbslab::render_detail
