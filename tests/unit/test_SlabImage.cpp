// Tests for vdbslab/render/SlabImage.h (internal): the bordered texel storage of slab images, and
// that the CPU compositor's fetch through it is GL_LINEAR with CLAMP_TO_EDGE, beyond the edges too.
#include "../../vdbslab/render/Compositor.h" // internal
#include "../../vdbslab/render/SlabImage.h"  // internal

#include <vdbslab/render/Camera.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

using namespace vdbslab;
using namespace vdbslab::render_detail;

namespace {

std::vector<std::uint32_t> randomTexels(int w, int h, unsigned seed, bool opaque)
{
    std::mt19937 rng(seed);
    std::vector<std::uint32_t> t(std::size_t(w) * h);
    for (std::uint32_t& c : t) {
        c = std::uint32_t(rng());
        if (opaque) c |= 0xffu << 24;
    }
    return t;
}

} // namespace

TEST(BorderedTexels, KeepsTheTexelsAndRepeatsTheEdgesAroundThem)
{
    for (const auto& [w, h] : {std::pair{5, 3}, std::pair{1, 1}, std::pair{1, 4}, std::pair{7, 1}}) {
        const std::vector<std::uint32_t> plain = randomTexels(w, h, unsigned(w * 10 + h), false);
        const BorderedTexels b(w, h, plain.data());
        ASSERT_EQ(b.width(), w);
        ASSERT_EQ(b.height(), h);
        EXPECT_EQ(b.unbordered(), plain);
        for (int y = -1; y <= h + 1; ++y)
            for (int x = -1; x <= w + 1; ++x)
                EXPECT_EQ(b(x, y), plain[std::size_t(std::clamp(y, 0, h - 1)) * w + std::clamp(x, 0, w - 1)])
                    << w << " x " << h << " at " << x << ", " << y;
        // Rows are stride apart, and a row's texels follow each other.
        EXPECT_EQ(b.at(0, 1) - b.at(0, 0), b.stride());
        EXPECT_EQ(b.at(1, 0) - b.at(0, 0), 1);
    }
    const BorderedTexels empty(0, 3, nullptr);
    EXPECT_EQ(empty.width(), 0);
    EXPECT_EQ(empty.bytes(), 0u);
    // Offsets of a texture too large for 32 bits are refused before anything is read.
    const std::uint32_t one = 0;
    EXPECT_THROW(BorderedTexels(100000, 100000, &one), Error);
}

TEST(CpuCompositor, FetchesAreClampedToTheEdgesAsGlLinear)
{
    // An opaque 4 x 3 image on a square whose texture coordinates run 2.5 texels beyond it on every
    // side, seen straight on by an orthographic camera: each pixel takes one fragment, the bilinear
    // fetch at its texel position, which is computed here in double with CLAMP_TO_EDGE.
    const int w = 4, h = 3;
    SlabImage img;
    img.proj.width = w, img.proj.height = h;
    const std::vector<std::uint32_t> plain = randomTexels(w, h, 7, true);
    img.rgba = BorderedTexels(w, h, plain.data());
    const double s0 = -2.5, s1 = w + 2.5, t0 = -2.5, t1 = h + 2.5;
    WarpMesh m;
    for (const double t : {t0, t1})
        for (const double s : {s0, s1}) {
            m.position.push_back(openvdb::Vec3f(float(s), float(t), 0.0f)); // index = texel position
            m.texel.push_back(openvdb::Vec2f(float(s), float(t)));
        }
    m.triangles = {0, 1, 3, 0, 3, 2};
    const std::vector<std::uint32_t> order = {0, 1};
    DrawItem d;
    d.image = &img, d.mesh = &m, d.order = order.data(), d.triangles = 2;

    const int W = 48, H = 40;
    Camera cam = Camera::lookAt(openvdb::Vec3d(2.0, 1.5, -10.0), openvdb::Vec3d(2.0, 1.5, 0.0),
                                openvdb::Vec3d(0, 1, 0), 60.0, W, H);
    cam.orthographic = true, cam.orthoHeightMm = 7.0; // inside the square: every pixel covered
    const openvdb::math::Transform::Ptr xf = openvdb::math::Transform::createLinearTransform(1.0);
    const CameraMap map = makeCameraMap(cam, *xf, 1.0);
    openvdb::Vec3d f, r, u;
    cam.basis(f, r, u);
    const double halfH = 0.5 * cam.orthoHeightMm, halfW = halfH * W / H;

    auto texel = [&](int x, int y, int c) {
        return double((plain[std::size_t(std::clamp(y, 0, h - 1)) * w + std::clamp(x, 0, w - 1)] >> (8 * c)) &
                      0xffu);
    };
    for (const bool threaded : {false, true}) {
        Image out;
        CompositeStats stats;
        CpuCompositor().composite(map, {d}, 0.99f, threaded, out, stats);
        ASSERT_EQ(stats.fragments, std::uint64_t(W) * H);
        double worst = 0.0;
        for (int py = 0; py < H; ++py)
            for (int px = 0; px < W; ++px) {
                const openvdb::Vec3d p = cam.eye + r * ((px + 0.5) / W * 2.0 * halfW - halfW) +
                                         u * (halfH - (py + 0.5) / H * 2.0 * halfH);
                const double x = p[0] - 0.5, y = p[1] - 0.5; // texel centres at k + 0.5
                const int ix = int(std::floor(x)), iy = int(std::floor(y));
                const double ax = x - ix, ay = y - iy;
                for (int c = 0; c < 4; ++c) {
                    const double top = texel(ix, iy, c) + ax * (texel(ix + 1, iy, c) - texel(ix, iy, c));
                    const double bottom =
                        texel(ix, iy + 1, c) + ax * (texel(ix + 1, iy + 1, c) - texel(ix, iy + 1, c));
                    const double want = (top + ay * (bottom - top)) / 255.0;
                    worst = std::max(worst, std::abs(out.rgba[4 * (std::size_t(py) * W + px) + c] - want));
                }
            }
        // Single-precision interpolation of the texel position: a few 1e-5 of a channel.
        EXPECT_LT(worst, 2e-4) << "threaded " << threaded;
    }
}

TEST(CpuCompositor, DeferredShadingLightsEachFragmentAlongItsOwnRay)
{
    // An opaque square of one unlit colour at z = 0, seen in perspective from z = -6: with
    // deferred shading each pixel must be the reference's headlight for its own ray,
    // min(1, c (ambient + diffuse ndl) + specular ndl^24), ndl = |N . ray|. The normal comes
    // from the normal texels (oriented +z, stored as the biased bytes 128 + 127 n, alpha in A) or,
    // where they hold none (flat samples), from the triangle: both give the same image.
    const int w = 4, h = 4;
    const float c[3] = {0.8f, 0.5f, 0.4f};
    const std::uint32_t colour = std::uint32_t(std::lround(c[0] * 255.0f)) |
                                 std::uint32_t(std::lround(c[1] * 255.0f)) << 8 |
                                 std::uint32_t(std::lround(c[2] * 255.0f)) << 16 | 0xffu << 24;
    const std::vector<std::uint32_t> rgba(std::size_t(w) * h, colour);
    const std::vector<std::uint32_t> oriented(std::size_t(w) * h,
                                              128u | 128u << 8 | 255u << 16 | 0xffu << 24);
    const std::vector<std::uint32_t> flat(std::size_t(w) * h, 128u | 128u << 8 | 128u << 16 | 0xffu << 24);
    WarpMesh m;
    for (const double t : {-20.0, 24.0})
        for (const double s : {-20.0, 24.0}) {
            m.position.push_back(openvdb::Vec3f(float(s), float(t), 0.0f));
            m.texel.push_back(openvdb::Vec2f(float(s), float(t)));
        }
    m.triangles = {0, 1, 3, 0, 3, 2};
    const std::vector<std::uint32_t> order = {0, 1};
    const int W = 40, H = 32;
    const Camera cam = Camera::lookAt(openvdb::Vec3d(2.0, 2.0, -6.0), openvdb::Vec3d(2.5, 2.2, 0.0),
                                      openvdb::Vec3d(0, 1, 0), 70.0, W, H);
    const openvdb::math::Transform::Ptr xf = openvdb::math::Transform::createLinearTransform(1.0);
    const CameraMap map = makeCameraMap(cam, *xf, 1.0);
    const RayGenerator rays(cam);
    const ShadingParameters sp;
    for (const std::vector<std::uint32_t>* normals : {&oriented, &flat}) {
        SlabImage img;
        img.proj.width = w, img.proj.height = h;
        img.rgba = BorderedTexels(w, h, rgba.data());
        img.normal = BorderedTexels(w, h, normals->data());
        DrawItem d;
        d.image = &img, d.mesh = &m, d.order = order.data(), d.triangles = 2;
        for (const bool threaded : {false, true}) {
            Image out, baked;
            CompositeStats stats;
            CpuCompositor().composite(map, {d}, 0.99f, threaded, out, stats, nullptr, &sp);
            CpuCompositor().composite(map, {d}, 0.99f, threaded, baked, stats);
            double worst = 0.0, change = 0.0;
            for (int py = 0; py < H; ++py)
                for (int px = 0; px < W; ++px) {
                    const double ndl =
                        std::min(1.0, std::abs(rays.generate(px + 0.5, py + 0.5).direction[2]));
                    const double spec = sp.specular * std::pow(ndl, double(sp.shininess));
                    const std::size_t i = 4 * (std::size_t(py) * W + px);
                    for (int k = 0; k < 3; ++k) {
                        const double texel = std::lround(c[k] * 255.0f) / 255.0;
                        const double want = std::min(1.0, texel * (sp.ambient + sp.diffuse * ndl) + spec);
                        worst = std::max(worst, std::abs(double(out.rgba[i + k]) - want));
                        change = std::max(change, double(std::abs(out.rgba[i + k] - baked.rgba[i + k])));
                    }
                    EXPECT_EQ(out.rgba[i + 3], baked.rgba[i + 3]);
                }
            EXPECT_LT(worst, 2e-4) << (normals == &flat ? "flat" : "oriented") << " threaded " << threaded;
            EXPECT_GT(change, 0.05) << "the baked image is the unlit colour";
        }
    }
}
