// Tests for vdbslab/render/LightingBatch.h (internal): the packet's deferred, vectorized lighting
// must give each ray exactly (bit for bit) the sums of lighting its samples one by one as the
// march meets them: world normal by the double 3x3 product, |N.L| / |N| clamped to 1, the Phong
// headlight with binaryPower or std::pow, colours clamped to 1, summed in the ray's sample order.
#include <vdbslab/render/ReferenceRenderer.h>

#include "../../vdbslab/render/InstructionSet.h" // internal
#include "../../vdbslab/render/LightingBatch.h"  // internal

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

using namespace vdbslab;
using openvdb::math::Vec3d;
using LightingBatch = render_detail::LightingBatch<render_detail::BaselineIsa>;

namespace {

struct Sums
{
    float rgb[3] = {0, 0, 0}, normal[3] = {0, 0, 0};
};

/// One sample lit at once and added to its ray's sums: the scalar definition.
void lightOne(Sums& s, float w, const openvdb::math::Vec4<float>& c, const render_detail::V4& g,
              const Vec3d& dir, const openvdb::math::Mat3d& m, const ShadingParameters& sp, bool lit,
              bool normals)
{
    const double nx = m(0, 0) * g[1] + m(0, 1) * g[2] + m(0, 2) * g[3];
    const double ny = m(1, 0) * g[1] + m(1, 1) * g[2] + m(1, 2) * g[3];
    const double nz = m(2, 0) * g[1] + m(2, 1) * g[2] + m(2, 2) * g[3];
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    const bool oriented = len > 1e-20 && std::isfinite(len);
    const double ndl =
        oriented ? std::min(1.0, std::abs(nx * dir[0] + ny * dir[1] + nz * dir[2]) / len) : 1.0;
    const float ndlf = float(ndl);
    float col[3] = {c[0], c[1], c[2]};
    if (lit) {
        const float diffuse = sp.ambient + sp.diffuse * ndlf;
        const float spec = sp.specular * (render_detail::integralShininess(sp.shininess)
                                              ? render_detail::binaryPower(ndlf, unsigned(sp.shininess), 1.0f)
                                              : std::pow(ndlf, sp.shininess));
        for (float& l : col) l = std::min(1.0f, l * diffuse + spec);
    }
    if (normals && oriented) {
        const double k = double(w) / len;
        s.normal[0] += float(k * nx), s.normal[1] += float(k * ny), s.normal[2] += float(k * nz);
    }
    for (int i = 0; i < 3; ++i) s.rgb[i] += w * col[i];
}

bool sameBits(const float* a, const float* b)
{
    return std::memcmp(a, b, 3 * sizeof(float)) == 0;
}

} // namespace

TEST(LightingBatch, IsEachSampleLitAtOnceBitForBit)
{
    // 64 rays' samples interleaved at random, more of them than the batch holds (flushes in the
    // middle of rays), with the gradients that need care: zero, tiny, huge, NaN and infinite.
    // A rotated, sheared gradient-to-world matrix; shininess integral, zero, fractional and
    // beyond binaryPower's range.
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f), u01(0.0f, 1.0f);
    const openvdb::math::Mat3d m(0.8, -0.3, 0.1, 0.25, 0.9, -0.2, -0.05, 0.35, 2.5);
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    int checked = 0;
    for (float shininess : {24.0f, 0.0f, 7.5f, 300.0f})
        for (int mode = 0; mode < 3; ++mode) {
            const bool lit = mode != 1, normals = mode != 0;
            ShadingParameters sp;
            sp.shininess = shininess;
            LightingBatch batch(m, sp, lit, normals);
            for (int packet = 0; packet < 3; ++packet) {
                batch.reset();
                std::vector<Vec3d> dir(LightingBatch::kRays);
                for (Vec3d& d : dir) d = Vec3d(u(rng), u(rng), u(rng) + 2.0).unit();
                for (int r = 0; r < LightingBatch::kRays; ++r) batch.direction(r, dir[r]);
                std::vector<Sums> want(LightingBatch::kRays);
                const int samples = packet == 0 ? 3 : (packet == 1 ? 700 : 1500);
                for (int s = 0; s < samples; ++s) {
                    const int r = int(rng() % LightingBatch::kRays);
                    const float w = u01(rng) * 0.3f;
                    const openvdb::math::Vec4<float> c(u01(rng), u01(rng), u01(rng), 1.0f);
                    render_detail::V4 g = {0.0f, 40.0f * u(rng), 40.0f * u(rng), 40.0f * u(rng)};
                    switch (rng() % 16) {
                    case 0:
                        g[1] = g[2] = g[3] = 0.0f;
                        break;
                    case 1:
                        g[1] = 1e-30f, g[2] = g[3] = 0.0f;
                        break;
                    case 2:
                        g[2] = 3e38f;
                        break;
                    case 3:
                        g[3] = nan;
                        break;
                    case 4:
                        g[1] = -inf;
                        break;
                    default:
                        break;
                    }
                    lightOne(want[r], w, c, g, dir[r], m, sp, lit, normals);
                    batch.add(r, w, c, g);
                }
                batch.flush();
                for (int r = 0; r < LightingBatch::kRays; ++r, ++checked) {
                    EXPECT_TRUE(sameBits(batch.rgb(r), want[r].rgb))
                        << "shininess " << shininess << " mode " << mode << " ray " << r << ": "
                        << batch.rgb(r)[0] << " vs " << want[r].rgb[0];
                    EXPECT_TRUE(sameBits(batch.normal(r), want[r].normal)) << "ray " << r;
                    for (int i = 0; i < 3; ++i) EXPECT_TRUE(std::isfinite(batch.rgb(r)[i]));
                }
            }
        }
    EXPECT_EQ(checked, 4 * 3 * 3 * LightingBatch::kRays);
}
