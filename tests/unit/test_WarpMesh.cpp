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
#include <cstring>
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
    img.rgba.assign(std::size_t(w) * h, 0u);
    img.depth.assign(std::size_t(w) * h, Image::kNoHit);
    std::mt19937 rng(seed);
    for (int b = 0; b < 4; ++b) {
        const int cx = int(rng() % unsigned(w)), cy = int(rng() % unsigned(h)), r = 1 + int(rng() % 3u);
        for (int y = std::max(0, cy - r); y <= std::min(h - 1, cy + r); ++y)
            for (int x = std::max(0, cx - r); x <= std::min(w - 1, cx + r); ++x) {
                const std::uint32_t a = 64u + rng() % 192u;
                img.rgba[std::size_t(y) * w + x] = (a / 2) | (a / 3) << 8 | (a / 4) << 16 | a << 24;
                img.depth[std::size_t(y) * w + x] = float(rng() % 8u);
            }
    }
    // One lone texel with a single non-zero channel: blank must look at every channel.
    img.rgba[std::size_t(h / 2) * w + 1] = 1u << 16;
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
                            near = near || img.rgba[std::size_t(y) * img.proj.width + x] != 0;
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
                            ASSERT_EQ(img.rgba[std::size_t(y) * img.proj.width + x], 0u)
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
