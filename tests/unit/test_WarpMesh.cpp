// Tests for vdbslab/render/WarpMesh.h (internal): blank triangles. A triangle marked blank must
// read only zero texels wherever a bilinear fetch inside it can land, and leaving the blank
// triangles out of the draw order must change no bit of a composited frame.
#include "../../vdbslab/render/Compositor.h" // internal
#include "../../vdbslab/render/WarpMesh.h"   // internal

#include <vdbslab/render/Camera.h>

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <optional>
#include <random>

using namespace vdbslab;
using namespace vdbslab::render_detail;

namespace {

/// A slab image that is zero except for a few blobs of premultiplied colour, with depths.
SlabImage blobImage(int w, int h, unsigned seed)
{
    SlabImage img;
    img.proj.axis = 2, img.proj.u = 0, img.proj.v = 1, img.proj.sigma = 1;
    img.proj.wFront = 0.0, img.proj.thickness = 8.0, img.proj.h = 0.5;
    img.proj.width = w, img.proj.height = h;
    std::vector<std::uint32_t> rgba(std::size_t(w) * h, 0u);
    img.depth.assign(std::size_t(w) * h, Image::kNoHit);
    std::mt19937 rng(seed);
    for (int b = 0; b < 4; ++b) {
        const int cx = int(rng() % unsigned(w)), cy = int(rng() % unsigned(h)), r = 1 + int(rng() % 3u);
        for (int y = std::max(0, cy - r); y <= std::min(h - 1, cy + r); ++y)
            for (int x = std::max(0, cx - r); x <= std::min(w - 1, cx + r); ++x) {
                const std::uint32_t a = 64u + rng() % 192u;
                rgba[std::size_t(y) * w + x] = (a / 2) | (a / 3) << 8 | (a / 4) << 16 | a << 24;
                img.depth[std::size_t(y) * w + x] = float(rng() % 8u);
            }
    }
    // One lone texel with a single non-zero channel: blank must look at every channel.
    rgba[std::size_t(h / 2) * w + 1] = 1u << 16;
    img.rgba = BorderedTexels(w, h, rgba.data());
    return img;
}

/// Every texel a bilinear fetch (texel centres at k + 0.5, clamped) reads at (s, t).
template <class F> void texelsRead(const SlabImage& img, double s, double t, const F& visit)
{
    const int ix = int(std::floor(s - 0.5)), iy = int(std::floor(t - 0.5));
    for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx)
            visit(std::clamp(ix + dx, 0, img.proj.width - 1), std::clamp(iy + dy, 0, img.proj.height - 1));
}

} // namespace

TEST(WarpMesh, BlankTrianglesReadOnlyZeroTexels)
{
    int blank = 0, drawn = 0;
    for (unsigned seed = 1; seed <= 6; ++seed)
        for (int grid : {1, 2, 4, 7}) {
            const SlabImage img = blobImage(37 + int(seed), 29, seed);
            WarpMesh m = depthMesh(img, grid);
            markBlankTriangles(m, img);
            ASSERT_EQ(m.blank.size(), m.triangleCount());
            for (std::size_t tri = 0; tri < m.triangleCount(); ++tri) {
                const openvdb::Vec2f& a = m.texel[m.triangles[3 * tri]];
                const openvdb::Vec2f& b = m.texel[m.triangles[3 * tri + 1]];
                const openvdb::Vec2f& c = m.texel[m.triangles[3 * tri + 2]];
                if (!m.blank[tri]) {
                    // Not needlessly conservative: a non-zero texel lies within 3 texels of it.
                    ++drawn;
                    const int x0 = int(std::floor(std::min({a[0], b[0], c[0]}))) - 3,
                              x1 = int(std::ceil(std::max({a[0], b[0], c[0]}))) + 3;
                    const int y0 = int(std::floor(std::min({a[1], b[1], c[1]}))) - 3,
                              y1 = int(std::ceil(std::max({a[1], b[1], c[1]}))) + 3;
                    bool near = false;
                    for (int y = std::max(0, y0); y <= std::min(img.proj.height - 1, y1); ++y)
                        for (int x = std::max(0, x0); x <= std::min(img.proj.width - 1, x1); ++x)
                            near = near || img.rgba(x, y) != 0;
                    EXPECT_TRUE(near)
                        << "triangle " << tri << " drawn far from any texel (seed " << seed << ")";
                    continue;
                }
                ++blank;
                // Dense barycentric samples, vertices and edges included.
                constexpr int kN = 24;
                for (int i = 0; i <= kN; ++i)
                    for (int j = 0; i + j <= kN; ++j) {
                        const double u = double(i) / kN, v = double(j) / kN, wgt = 1.0 - u - v;
                        const double s = u * a[0] + v * b[0] + wgt * c[0],
                                     t = u * a[1] + v * b[1] + wgt * c[1];
                        texelsRead(img, s, t, [&](int x, int y) {
                            ASSERT_EQ(img.rgba(x, y), 0u)
                                << "blank triangle " << tri << " reads texel " << x << "," << y << " (seed "
                                << seed << ", grid " << grid << ")";
                        });
                    }
            }
        }
    EXPECT_GT(blank, drawn / 2);
    EXPECT_GT(drawn, 0);
}

TEST(WarpMesh, LeavingBlankTrianglesOutChangesNoBit)
{
    for (unsigned seed = 1; seed <= 4; ++seed) {
        const SlabImage img = blobImage(64, 48, seed);
        WarpMesh marked = depthMesh(img, 2);
        markBlankTriangles(marked, img);
        WarpMesh unmarked = marked;
        unmarked.blank.clear();
        // A perspective camera looking down the slab's axis at the image from in front of it.
        const openvdb::math::Transform::Ptr xf = openvdb::math::Transform::createLinearTransform(1.0);
        const Camera cam = Camera::lookAt(openvdb::Vec3d(16.0, 12.0, -14.0), openvdb::Vec3d(15.0, 11.0, 4.0),
                                          openvdb::Vec3d(0, 1, 0), 70.0, 96, 80);
        const CameraMap map = makeCameraMap(cam, *xf, 1.0);
        const openvdb::Vec2d e = epipole(img.proj, openvdb::Vec3d(16.0, 12.0, -14.0));
        Image frame[2];
        std::size_t drawn[2] = {0, 0};
        for (int k = 0; k < 2; ++k) {
            const WarpMesh& m = k == 0 ? marked : unmarked;
            std::vector<std::uint32_t> order;
            std::vector<float> scratch;
            occlusionOrder(m, e, order, scratch);
            drawn[k] = order.size();
            DrawItem d;
            d.image = &img, d.mesh = &m, d.order = order.data(), d.triangles = std::uint32_t(order.size());
            CpuCompositor cpu;
            CompositeStats stats;
            cpu.composite(map, {d}, 0.99f, false, frame[k], stats);
        }
        EXPECT_LT(drawn[0], drawn[1] / 2) << "seed " << seed;
        ASSERT_EQ(frame[0].rgba.size(), frame[1].rgba.size());
        EXPECT_EQ(std::memcmp(frame[0].rgba.data(), frame[1].rgba.data(), frame[0].rgba.size() * 4), 0)
            << "seed " << seed;
        EXPECT_EQ(std::memcmp(frame[0].depth.data(), frame[1].depth.data(), frame[0].depth.size() * 4), 0)
            << "seed " << seed;
        double lit = 0;
        for (std::size_t i = 3; i < frame[0].rgba.size(); i += 4) lit += frame[0].rgba[i];
        EXPECT_GT(lit, 0.0) << "the blobs must be on screen, seed " << seed;
    }
}

namespace {

/// A depth image like a slab's: a tilted wall plane with a step and a bump, and a disc of rays
/// that leave without a hit (zero texels, no depth).
SlabImage terrainImage(int w, int h, unsigned seed)
{
    SlabImage img = blobImage(w, h, seed);
    std::vector<std::uint32_t> rgba = img.rgba.unbordered();
    std::mt19937 rng(seed);
    const double gx = 0.02 + 0.01 * double(rng() % 8u), gy = 0.01 * double(rng() % 8u);
    const double stepX = w * (0.55 + 0.05 * double(rng() % 4u));
    const double bx = w * 0.25, by = h * 0.7, br = 0.15 * w, dx = w * 0.4, dy = h * 0.35, dr = 0.12 * w;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const std::size_t i = std::size_t(y) * w + x;
            if (std::hypot(x - dx, y - dy) < dr) {
                rgba[i] = 0u, img.depth[i] = Image::kNoHit;
                continue;
            }
            const double bump = std::max(0.0, 1.0 - std::hypot(x - bx, y - by) / br);
            img.depth[i] = float(1.0 + gx * x + gy * y + (x > stepX ? 2.5 : 0.0) + 2.0 * bump * bump);
            rgba[i] = 0x80402010u;
        }
    img.rgba = BorderedTexels(w, h, rgba.data());
    return img;
}

/// Twice the signed area of triangle t in texel space (counter-clockwise positive).
double twiceArea(const WarpMesh& m, std::size_t t)
{
    const openvdb::Vec2f &a = m.texel[m.triangles[3 * t]], &b = m.texel[m.triangles[3 * t + 1]],
                         &c = m.texel[m.triangles[3 * t + 2]];
    return double(b[0] - a[0]) * double(c[1] - a[1]) - double(b[1] - a[1]) * double(c[0] - a[0]);
}

/// Depth (z: the test images project along +z from z = 0) of mesh `m` at texel position s, from
/// the triangle that holds s; nullopt outside the mesh.
std::optional<double> surfaceDepthAt(const WarpMesh& m, const openvdb::Vec2f& s)
{
    for (std::size_t t = 0; t < m.triangleCount(); ++t) {
        const std::uint32_t* tri = &m.triangles[3 * t];
        const openvdb::Vec2f &a = m.texel[tri[0]], &b = m.texel[tri[1]], &c = m.texel[tri[2]];
        const double d = twiceArea(m, t);
        if (!(std::abs(d) > 1e-12)) continue;
        const double wa = (double(b[0] - s[0]) * (c[1] - s[1]) - double(b[1] - s[1]) * (c[0] - s[0])) / d;
        const double wb = (double(c[0] - s[0]) * (a[1] - s[1]) - double(c[1] - s[1]) * (a[0] - s[0])) / d;
        const double wc = 1.0 - wa - wb;
        if (wa >= -1e-9 && wb >= -1e-9 && wc >= -1e-9)
            return wa * m.position[tri[0]][2] + wb * m.position[tri[1]][2] + wc * m.position[tri[2]][2];
    }
    return std::nullopt;
}

} // namespace

TEST(WarpMesh, QuadtreeMeshIsAWatertightTilingOfTheGrid)
{
    int merged = 0;
    for (unsigned seed = 1; seed <= 4; ++seed)
        for (int grid : {2, 4})
            for (double tol : {0.25, 1.0, 4.0})
                for (int levels : {1, 2, 3}) {
                    const SlabImage img = terrainImage(70 + int(seed) * 9, 61, seed);
                    const WarpMesh m = quadtreeDepthMesh(img, grid, nullptr, tol, levels);
                    const WarpMesh regular = depthMesh(img, grid);
                    merged += m.triangleCount() < regular.triangleCount();
                    const float x0 = regular.texel.front()[0], y0 = regular.texel.front()[1];
                    const float x1 = regular.texel.back()[0], y1 = regular.texel.back()[1];
                    // Every triangle turns counter-clockwise (no flip, no sliver of zero area),
                    // together they cover the grid's rectangle, and every edge is shared by two
                    // triangles in opposite directions unless it lies on the rectangle's border:
                    // a T-junction (a crack on screen) leaves an edge used once.
                    double area = 0.0;
                    std::map<std::pair<std::uint32_t, std::uint32_t>, int> edges;
                    for (std::size_t t = 0; t < m.triangleCount(); ++t) {
                        ASSERT_GT(twiceArea(m, t), 1e-6) << "triangle " << t;
                        area += 0.5 * twiceArea(m, t);
                        for (int k = 0; k < 3; ++k)
                            ++edges[{m.triangles[3 * t + k], m.triangles[3 * t + (k + 1) % 3]}];
                    }
                    EXPECT_NEAR(area, double(x1 - x0) * double(y1 - y0), 1e-6);
                    for (const auto& [e, uses] : edges) {
                        ASSERT_EQ(uses, 1);
                        const openvdb::Vec2f &p = m.texel[e.first], &q = m.texel[e.second];
                        const bool border = (p[0] == x0 && q[0] == x0) || (p[0] == x1 && q[0] == x1) ||
                                            (p[1] == y0 && q[1] == y0) || (p[1] == y1 && q[1] == y1);
                        if (border) continue;
                        ASSERT_EQ(edges.count({e.second, e.first}), 1u)
                            << "edge (" << p[0] << "," << p[1] << ")-(" << q[0] << "," << q[1]
                            << ") has no twin: seed " << seed << ", grid " << grid << ", tolerance " << tol
                            << ", levels " << levels;
                    }
                }
    EXPECT_GT(merged, 60); // of 72: the wall's ramps and the blank disc merge
}

TEST(WarpMesh, QuadtreeMeshStaysWithinTwiceItsToleranceOfEveryGridVertex)
{
    for (unsigned seed = 1; seed <= 4; ++seed)
        for (double tol : {0.25, 1.0}) {
            const SlabImage img = terrainImage(83, 64, seed);
            const WarpMesh m = quadtreeDepthMesh(img, 2, nullptr, tol, 3);
            const WarpMesh regular = depthMesh(img, 2);
            ASSERT_LT(m.position.size(), regular.position.size());
            // The image's projection is along +z from z = 0: a vertex's depth is its z.
            for (std::size_t v = 0; v < regular.position.size(); ++v) {
                const openvdb::Vec2f& s = regular.texel[v];
                const std::optional<double> z = surfaceDepthAt(m, s);
                ASSERT_TRUE(z.has_value()) << "grid vertex " << v << " outside the mesh";
                ASSERT_LE(std::abs(*z - regular.position[v][2]), 2.0 * tol + 1e-5)
                    << "grid vertex (" << s[0] << "," << s[1] << "), seed " << seed << ", tolerance " << tol;
            }
        }
}

TEST(WarpMesh, QuadtreeMeshMergesAPlaneFullyAndDrawsTheRegularMeshsTexels)
{
    // A plane: every whole block merges, and the mesh has two triangles per top-level block.
    SlabImage plane = terrainImage(65, 65, 1);
    const std::vector<std::uint32_t> wall(std::size_t(65) * 65, 0x80402010u);
    plane.rgba = BorderedTexels(65, 65, wall.data());
    for (int y = 0; y < 65; ++y)
        for (int x = 0; x < 65; ++x) plane.depth[std::size_t(y) * 65 + x] = float(1.0 + 0.05 * x + 0.03 * y);
    EXPECT_EQ(quadtreeDepthMesh(plane, 4, nullptr, 0.01, 2).triangleCount(), 32u); // 16 x 16 cells
    EXPECT_EQ(quadtreeDepthMesh(plane, 4, nullptr, 0.01, 3).triangleCount(), 8u);
    EXPECT_EQ(quadtreeDepthMesh(plane, 4, nullptr, 0.0, 3).triangles, depthMesh(plane, 4).triangles);
    // A NaN depth is not planar with anything: its cells stay fine, so the NaN vertex is kept
    // (its triangles are dropped by the compositors' set-up, as the regular grid's are).
    SlabImage hole = plane;
    hole.depth[std::size_t(32) * 65 + 32] = NAN; // texel centre 32.5: a grid vertex
    const WarpMesh withHole = quadtreeDepthMesh(hole, 4, nullptr, 0.01, 2);
    EXPECT_GT(withHole.triangleCount(), 32u);
    EXPECT_TRUE(std::any_of(withHole.position.begin(), withHole.position.end(),
                            [](const openvdb::Vec3f& q) { return std::isnan(q[2]); }));

    // Blocks merge only where their cells are all blank or all drawn, so the triangles left to
    // draw cover what the regular grid's cover: no extra fragment.
    for (unsigned seed = 1; seed <= 4; ++seed) {
        const SlabImage img = terrainImage(90, 77, seed);
        double area[2] = {0.0, 0.0};
        for (int k = 0; k < 2; ++k) {
            WarpMesh m = k == 0 ? depthMesh(img, 4) : quadtreeDepthMesh(img, 4, nullptr, 4.0, 3);
            markBlankTriangles(m, img);
            for (std::size_t t = 0; t < m.triangleCount(); ++t)
                if (!m.blank[t]) area[k] += 0.5 * twiceArea(m, t);
        }
        EXPECT_NEAR(area[1], area[0], 1e-6) << "seed " << seed;
    }
}

TEST(WarpMesh, MipMeshLevelsStayWithinTheirErrorBoundOfTheRegularGrid)
{
    // Level 0 is the depth mesh; each coarser level has fewer triangles and keeps every vertex
    // of the regular grid within its errorVoxels of its surface (texels of a one-texel image
    // aside, the bound the level choice relies on).
    for (unsigned seed = 1; seed <= 3; ++seed) {
        const SlabImage img = terrainImage(83, 64, seed);
        const WarpMesh regular = depthMesh(img, 2);
        const std::vector<WarpMesh> levels = mipMesh(img, 2, nullptr, 8.0);
        ASSERT_GE(levels.size(), 3u) << "seed " << seed;
        EXPECT_EQ(levels[0].triangles, regular.triangles);
        for (std::size_t k = 1; k < levels.size(); ++k) {
            EXPECT_LT(levels[k].triangleCount(), levels[k - 1].triangleCount());
            EXPECT_GT(levels[k].errorVoxels, levels[k - 1].errorVoxels);
            double worst = 0.0;
            for (std::size_t v = 0; v < regular.position.size(); ++v) {
                const std::optional<double> z = surfaceDepthAt(levels[k], regular.texel[v]);
                ASSERT_TRUE(z.has_value()) << "level " << k << " lost grid vertex " << v;
                worst = std::max(worst, std::abs(*z - regular.position[v][2]));
            }
            std::printf(
                "[ measured ] seed %u level %zu: %zu triangles, bound %.2f, worst grid vertex %.3f voxels\n",
                seed, k, levels[k].triangleCount(), levels[k].errorVoxels, worst);
            EXPECT_LE(worst, levels[k].errorVoxels + 1e-5) << "seed " << seed << ", level " << k;
        }
    }
}
