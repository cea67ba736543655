// vdbslab: building the exact acceleration structure of the reference ray caster: min/max brick
// masks (Levoy 1990), a Chebyshev distance map for leaping (Cohen & Sheffer 1994, proximity clouds)
// and the padded block store (see SkipStructure.h and BlockStore.h for the methods).
#include "render/SkipStructure.h"

#include "render/RegionGather.h"

#include <vdbslab/util/Error.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bitset>
#include <cmath>
#include <cstring>
#include <limits>

namespace vdbslab {

using render_detail::BlockStore;
using render_detail::gatherRegion;
using render_detail::isTransparentRangeSafe;
using render_detail::kRegion;
using render_detail::regionIndex;

namespace {

/// Brick masks of one block from its gathered region: separable min/max over the 5-voxel
/// windows [2b, 2b + 4] (region-local) of each brick b along x, y and z.
std::uint64_t blockMaskFromRegion(const float* vals, const TransferFunction& tf)
{
    const float inf = std::numeric_limits<float>::infinity();
    float loZ[kRegion][kRegion][4], hiZ[kRegion][kRegion][4];
    for (int x = 0; x < kRegion; ++x)
        for (int y = 0; y < kRegion; ++y)
            for (int b = 0; b < 4; ++b) {
                float lo = inf, hi = -inf;
                for (int z = 2 * b; z <= 2 * b + 4; ++z) {
                    const float v = vals[regionIndex(x, y, z)];
                    if (v < lo) lo = v;
                    if (v > hi) hi = v;
                }
                loZ[x][y][b] = lo, hiZ[x][y][b] = hi;
            }
    float loY[kRegion][4][4], hiY[kRegion][4][4];
    for (int x = 0; x < kRegion; ++x)
        for (int by = 0; by < 4; ++by)
            for (int bz = 0; bz < 4; ++bz) {
                float lo = inf, hi = -inf;
                for (int y = 2 * by; y <= 2 * by + 4; ++y)
                    lo = std::min(lo, loZ[x][y][bz]), hi = std::max(hi, hiZ[x][y][bz]);
                loY[x][by][bz] = lo, hiY[x][by][bz] = hi;
            }
    std::uint64_t mask = 0;
    for (int bx = 0; bx < 4; ++bx)
        for (int by = 0; by < 4; ++by)
            for (int bz = 0; bz < 4; ++bz) {
                float lo = inf, hi = -inf;
                for (int x = 2 * bx; x <= 2 * bx + 4; ++x)
                    lo = std::min(lo, loY[x][by][bz]), hi = std::max(hi, hiY[x][by][bz]);
                if (!isTransparentRangeSafe(tf, lo, hi))
                    mask |= std::uint64_t(1) << ReferenceRenderer::SkipStructure::brickBit(bx, by, bz);
            }
    return mask;
}

} // namespace

ReferenceRenderer::SkipStructure::SkipStructure(const openvdb::FloatTree& tree, const TransferFunction& tf,
                                                const openvdb::BBoxd& indexBounds, Interrupter* interrupter,
                                                std::size_t storeBudgetBytes)
{
    if (indexBounds.empty()) return;
    // Blocks the (clipped) rays can reach, plus one block of margin for rounding.
    const openvdb::Coord lo(int(std::floor(indexBounds.min()[0])) >> kBlockLog2,
                            int(std::floor(indexBounds.min()[1])) >> kBlockLog2,
                            int(std::floor(indexBounds.min()[2])) >> kBlockLog2);
    const openvdb::Coord hi(int(std::floor(indexBounds.max()[0])) >> kBlockLog2,
                            int(std::floor(indexBounds.max()[1])) >> kBlockLog2,
                            int(std::floor(indexBounds.max()[2])) >> kBlockLog2);
    mMin = lo.offsetBy(-1);
    mDims = (hi.offsetBy(1) - mMin).offsetBy(1);
    const double count = double(mDims[0]) * mDims[1] * mDims[2];
    if (count > double(1 << 28))
        throw ResourceError("reference renderer: skip structure of " + std::to_string(count) +
                            " blocks is too large (data bounds too wide)");
    mMasks.assign(std::size_t(count), 0);
    mSlot.assign(std::size_t(count), -1);
    mUniform.assign(std::size_t(count), std::numeric_limits<float>::quiet_NaN());

    // Pass 1: masks (and which blocks are leaves, the candidates for the store).
    const std::uint64_t all = ~std::uint64_t(0);
    const int dimX = mDims[0], dimY = mDims[1];
    std::vector<std::uint8_t> leafBlock(std::size_t(count), 0);
    auto origin = [&](std::size_t index) {
        const int bx = int(index % dimX), by = int(index / dimX % dimY), bz = int(index / dimX / dimY);
        constexpr int kBlock = 1 << kBlockLog2; // multiply: shifting a negative block index is UB
        return openvdb::Coord((mMin[0] + bx) * kBlock, (mMin[1] + by) * kBlock, (mMin[2] + bz) * kBlock);
    };
    tbb::parallel_for(tbb::blocked_range<int>(0, mDims[2] * dimY), [&](const tbb::blocked_range<int>& r) {
        openvdb::FloatGrid::ConstAccessor acc(tree);
        std::vector<float> vals(kRegion * kRegion * kRegion);
        for (int row = r.begin(); row != r.end(); ++row) {
            for (int bx = 0; bx < dimX; ++bx) {
                const std::size_t index = std::size_t(row) * dimX + bx;
                float tileLo, tileHi;
                bool ownLeaf = false;
                std::uint64_t mask;
                if (gatherRegion(acc, origin(index), vals.data(), tileLo, tileHi, &ownLeaf)) {
                    mask = blockMaskFromRegion(vals.data(), tf);
                } else {
                    mask = isTransparentRangeSafe(tf, tileLo, tileHi) ? 0 : all;
                    // One value, bit for bit (-0 and +0 count as two), finite (inf - inf is NaN)
                    // and not -0 (the tree path's lerps turn a -0 corner into +0).
                    std::uint32_t a, b;
                    std::memcpy(&a, &tileLo, 4), std::memcpy(&b, &tileHi, 4);
                    if (mask != 0 && a == b && std::isfinite(tileLo) &&
                        !(tileLo == 0.0f && std::signbit(tileLo)))
                        mUniform[index] = tileLo;
                }
                mMasks[index] = mask;
                leafBlock[index] = ownLeaf ? 1 : 0;
            }
        }
    });
    checkInterrupt(interrupter);

    // Pass 2: store slots in block order (deterministic) within the budget, then fill them.
    std::vector<std::size_t> stored;
    const std::size_t maxSlots = storeBudgetBytes / BlockStore::kSlotBytes;
    for (std::size_t i = 0; i < mMasks.size() && stored.size() < maxSlots; ++i)
        if (mMasks[i] != 0 && leafBlock[i]) {
            mSlot[i] = int(stored.size());
            stored.push_back(i);
        }
    mStore.reset(stored.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, stored.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                          openvdb::FloatGrid::ConstAccessor acc(tree);
                          std::vector<float> vals(kRegion * kRegion * kRegion);
                          float tileLo, tileHi;
                          for (std::size_t s = r.begin(); s != r.end(); ++s) {
                              gatherRegion(acc, origin(stored[s]), vals.data(), tileLo, tileHi);
                              mStore.fill(int(s), vals.data(), tf);
                          }
                      });
    checkInterrupt(interrupter);
    buildDistance();

    // Pass 3: cell distances of the stored blocks from their neighbours' cell bits.
    const std::uint64_t ones[8] = {all, all, all, all, all, all, all, all};
    const std::uint64_t zeros[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, stored.size()), [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t sl = r.begin(); sl != r.end(); ++sl) {
                const std::size_t index = stored[sl];
                const int bx = int(index % dimX) + mMin[0], by = int(index / dimX % dimY) + mMin[1],
                          bz = int(index / dimX / dimY) + mMin[2];
                mStore.computeDistances(int(sl), [&](int n) -> const std::uint64_t* {
                    const long b = blockIndex(bx + n / 9 - 1, by + n / 3 % 3 - 1, bz + n % 3 - 1);
                    if (b < 0) return ones;
                    if (mSlot[std::size_t(b)] >= 0) return mStore.cells(mSlot[std::size_t(b)]);
                    return mMasks[std::size_t(b)] == 0 ? zeros : ones;
                });
            }
        });
    checkInterrupt(interrupter);

    std::uint64_t set = 0;
    for (std::uint64_t m : mMasks) set += std::bitset<64>(m).count();
    mOccupied = mMasks.empty() ? 0.0 : double(set) / (64.0 * double(mMasks.size()));
}

void ReferenceRenderer::SkipStructure::buildDistance()
{
    // Exact L-infinity distance transform by two raster passes over the 26-neighbourhood
    // (Rosenfeld & Pfaltz 1966): forward with the 13 preceding neighbours, backward with the 13
    // following ones. Blocks outside the array count as occupied (conservative).
    const int nx = mDims[0], ny = mDims[1], nz = mDims[2];
    std::vector<int> d(mMasks.size());
    for (std::size_t i = 0; i < d.size(); ++i) d[i] = mMasks[i] != 0 ? 0 : 255;
    auto at = [&](int x, int y, int z) -> int {
        if (x < 0 || y < 0 || z < 0 || x >= nx || y >= ny || z >= nz) return 0;
        return d[(std::size_t(z) * ny + y) * nx + x];
    };
    auto pass = [&](int sgn) {
        const int z0 = sgn > 0 ? 0 : nz - 1, y0 = sgn > 0 ? 0 : ny - 1, x0 = sgn > 0 ? 0 : nx - 1;
        for (int z = z0; z >= 0 && z < nz; z += sgn)
            for (int y = y0; y >= 0 && y < ny; y += sgn)
                for (int x = x0; x >= 0 && x < nx; x += sgn) {
                    int& v = d[(std::size_t(z) * ny + y) * nx + x];
                    if (v == 0) continue;
                    int best = v;
                    // Neighbours preceding (x, y, z) in this pass's raster order.
                    for (int dz = -1; dz <= 0; ++dz)
                        for (int dy = -1; dy <= 1; ++dy)
                            for (int dx = -1; dx <= 1; ++dx) {
                                if (dz == 0 && (dy > 0 || (dy == 0 && dx >= 0))) continue;
                                best = std::min(best, at(x + sgn * dx, y + sgn * dy, z + sgn * dz) + 1);
                            }
                    v = std::min(best, 255);
                }
    };
    pass(1);
    pass(-1);
    mDistance.resize(d.size());
    for (std::size_t i = 0; i < d.size(); ++i) mDistance[i] = std::uint8_t(d[i]);
}

std::size_t ReferenceRenderer::SkipStructure::bytes() const
{
    return mMasks.size() * (sizeof(std::uint64_t) + sizeof(std::uint8_t) + sizeof(int) + sizeof(float)) +
           mStore.bytes();
}

} // namespace vdbslab
