// Tests for vdbslab/render/SkipStructure.h and BlockStore.h (internal): the padded value and
// gradient store, and the block and cell distance maps that exact empty-space skipping leaps by.
#include <vdbslab/render/ReferenceRenderer.h>

#include "../../vdbslab/render/SkipStructure.h" // internal

#include "ReferenceScenes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace vdbslab;
using namespace vdbslab::test_scenes;
using openvdb::math::Vec3d;

namespace {

/// Corner range of trilinear cell c (voxels c .. c + 1) transparent for `tf`, by brute force.
bool cellTransparent(openvdb::FloatGrid::ConstAccessor& acc, const openvdb::Coord& c,
                     const TransferFunction& tf)
{
    float lo = INFINITY, hi = -INFINITY;
    for (int n = 0; n < 8; ++n) {
        const float v = acc.getValue(c.offsetBy(n >> 2, (n >> 1) & 1, n & 1));
        if (v < lo) lo = v;
        if (v > hi) hi = v;
    }
    return tf.isTransparentRange(lo, hi);
}

} // namespace

TEST(SkipStructure, BlockStoreHoldsValuesAndCentralDifferences)
{
    // The precomputed gradient is the definition: g_a(v) = (f(v + e_a) - f(v - e_a)) / 2 per
    // voxel, stored padded (9^3 per leaf) with the density; every stored value equals the tree's.
    const TubeScene s = makeTube(Vec3d(0.9, 0.9, 1.2), 25.0);
    const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
    const auto& sk = r.skipStructure();
    auto acc = s.grid->getConstAccessor();
    int slots = 0;
    for (auto leaf = s.grid->tree().cbeginLeaf(); leaf; ++leaf) {
        const openvdb::Coord o = leaf->origin();
        const long b = sk.blockIndex(o.x() >> 3, o.y() >> 3, o.z() >> 3);
        ASSERT_GE(b, 0);
        if (sk.mask(b) == 0) {
            EXPECT_EQ(sk.slot(b), -1);
            continue;
        }
        ASSERT_GE(sk.slot(b), 0) << o;
        ++slots;
        const auto* vox = sk.store().voxels(sk.slot(b));
        for (int x = 0; x < 9; ++x)
            for (int y = 0; y < 9; ++y)
                for (int z = 0; z < 9; ++z) {
                    const openvdb::Coord c = o.offsetBy(x, y, z);
                    auto f = [&](int dx, int dy, int dz) { return acc.getValue(c.offsetBy(dx, dy, dz)); };
                    const auto& v = vox[render_detail::BlockStore::voxelIndex(x, y, z)];
                    ASSERT_EQ(v[0], f(0, 0, 0)) << c;
                    ASSERT_EQ(v[1], 0.5f * (f(1, 0, 0) - f(-1, 0, 0))) << c;
                    ASSERT_EQ(v[2], 0.5f * (f(0, 1, 0) - f(0, -1, 0))) << c;
                    ASSERT_EQ(v[3], 0.5f * (f(0, 0, 1) - f(0, 0, -1))) << c;
                }
    }
    EXPECT_GT(slots, 10);
}

TEST(SkipStructure, DistanceMapsAreConservative)
{
    // Block distance D: every block within D - 1 (Chebyshev) has mask 0. Cell distance D: every
    // trilinear cell within D - 1 has a transparent corner range. Brute force on a noisy tube
    // and on speckle (many partly occupied blocks).
    std::mt19937 rng(13);
    std::uniform_real_distribution<float> u(-1100.0f, 300.0f);
    std::bernoulli_distribution sparse(0.01);
    auto speckle =
        makeGrid(openvdb::Coord(40, 40, 40), openvdb::math::Transform::createLinearTransform(1.0), -1000.0f,
                 [&](const Vec3d&) { return sparse(rng) ? u(rng) : -1000.0f + 20.0f * (u(rng) / 1400.0f); });
    for (const openvdb::FloatGrid::Ptr& grid : {makeTube(Vec3d(1, 1, 1), 25.0).grid, speckle}) {
        const TransferFunction tf = TransferFunction::preset("ctc");
        const ReferenceRenderer r(grid, tf);
        const auto& sk = r.skipStructure();
        auto acc = grid->getConstAccessor();
        const openvdb::BBoxd box = r.indexBounds();
        const openvdb::Coord lo(int(std::floor(box.min().x())) >> 3, int(std::floor(box.min().y())) >> 3,
                                int(std::floor(box.min().z())) >> 3);
        const openvdb::Coord hi(int(std::floor(box.max().x())) >> 3, int(std::floor(box.max().y())) >> 3,
                                int(std::floor(box.max().z())) >> 3);
        int leapingBlocks = 0, leapingCells = 0;
        for (int bx = lo.x(); bx <= hi.x(); ++bx)
            for (int by = lo.y(); by <= hi.y(); ++by)
                for (int bz = lo.z(); bz <= hi.z(); ++bz) {
                    const long b = sk.blockIndex(bx, by, bz);
                    ASSERT_GE(b, 0);
                    const int d = sk.distance(b);
                    EXPECT_EQ(d == 0, sk.mask(b) != 0);
                    leapingBlocks += d > 1;
                    for (int x = bx - d + 1; x <= bx + d - 1; ++x)
                        for (int y = by - d + 1; y <= by + d - 1; ++y)
                            for (int z = bz - d + 1; z <= bz + d - 1; ++z)
                                ASSERT_EQ(sk.blockMask(x, y, z), 0u) << bx << " " << by << " " << bz;
                    if (sk.slot(b) < 0) continue;
                    const std::uint8_t* cd = sk.store().distances(sk.slot(b));
                    for (int n = 0; n < 512; ++n) {
                        const openvdb::Coord c(bx * 8 + (n >> 6), by * 8 + ((n >> 3) & 7), bz * 8 + (n & 7));
                        const int e = cd[n];
                        if (e == 0) continue;
                        leapingCells += e > 1;
                        for (int x = -e + 1; x < e; ++x)
                            for (int y = -e + 1; y < e; ++y)
                                for (int z = -e + 1; z < e; ++z)
                                    ASSERT_TRUE(cellTransparent(acc, c.offsetBy(x, y, z), tf))
                                        << c << " " << e;
                    }
                }
        EXPECT_GT(leapingCells, 100);
        (void)leapingBlocks;
    }
}
