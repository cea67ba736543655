// vdbslab (internal): the padded block store of the reference ray caster.
//
// For every occupied 8^3 block (a leaf node whose skip mask is not zero) one slot holds
//   * the 9^3 voxels o .. o + 8 (the block and one voxel of its +x/+y/+z neighbours, so every
//     trilinear cell of the block reads one slot: no tree look-up, no leaf-face special case),
//     each as 4 floats {density, gx, gy, gz}: the per-voxel central-difference gradient in index
//     space, g_a(v) = (f(v + e_a) - f(v - e_a)) / 2, precomputed once per renderer as in VTK's
//     shaded ray casters (Levoy 1988 §3 computes normals per voxel and interpolates them);
//   * one bit per 1^3 cell (512 per block): set when the range of its 8 corner densities is not
//     safely inside one zero-opacity interval of the transfer function (finest occupancy);
//   * per cell the Chebyshev distance (cells, capped at 8) to the nearest set cell bit, over the
//     block and its 26 neighbours: a proximity cloud (Cohen & Sheffer 1994) at voxel resolution,
//     so a ray leaps through the air of a partly occupied block instead of testing every sample.
// One sample then interpolates density and gradient together, 4 lanes with the same IEEE
// operations as the scalar tree path (the file is compiled with -ffp-contract=off), so a stored
// sample and a tree sample are the same bits and skipping stays identical to exhaustive.
#pragma once

#include <vdbslab/render/TransferFunction.h>

#include "FastRounding.h"
#include "RegionGather.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

namespace vdbslab::render_detail {

typedef float V4 __attribute__((vector_size(16)));

/// The central difference of the gradient definition (tree path and store use this one).
inline float centralDifference(float plus, float minus)
{
    return 0.5f * (plus - minus);
}

/// True when every trilinear interpolant of values in [lo, hi] has zero opacity: [lo, hi] widened
/// by 1e-5 of its magnitude (float lerps may overshoot their end points by a few ulps) lies inside
/// one zero-opacity interval. NaN ends are ignored by the callers' min/max (NaN is transparent).
inline bool isTransparentRangeSafe(const TransferFunction& tf, float lo, float hi)
{
    const float m = 1e-5f * std::max(std::abs(lo), std::abs(hi));
    return tf.isTransparentRange(lo - m, hi + m);
}

/// Trilinear interpolation of 4 channels; `c` are the corners indexed (dx << 2) | (dy << 1) | dz,
/// lerp order z, y, x as in TrilinearSampler (the same operations lane by lane).
inline V4 trilinear4(const V4* c, float wx, float wy, float wz)
{
    const V4 x = {wx, wx, wx, wx}, y = {wy, wy, wy, wy}, z = {wz, wz, wz, wz};
    const V4 a00 = c[0] + z * (c[1] - c[0]);
    const V4 a01 = c[2] + z * (c[3] - c[2]);
    const V4 a10 = c[4] + z * (c[5] - c[4]);
    const V4 a11 = c[6] + z * (c[7] - c[6]);
    const V4 b0 = a00 + y * (a01 - a00);
    const V4 b1 = a10 + y * (a11 - a10);
    return b0 + x * (b1 - b0);
}

class BlockStore
{
public:
    static constexpr int kPad = 9;                     ///< padded block edge (voxels)
    static constexpr int kVoxels = kPad * kPad * kPad; ///< 729
    static constexpr std::size_t kSlotBytes = kVoxels * sizeof(V4) + 8 * sizeof(std::uint64_t) + 512;
    static constexpr int kMaxCellDistance = 8; ///< cube radius 7 stays inside the 26 neighbours
    static constexpr std::size_t kDefaultBudgetBytes = std::size_t(4) << 30; ///< 4 GiB
    /// Offsets (in voxels) of the 8 cell corners from corner 000, indexed (dx << 2) | (dy << 1) | dz.
    static constexpr int kCorner[8] = {
        0, 1, kPad, kPad + 1, kPad* kPad, kPad* kPad + 1, kPad* kPad + kPad, kPad* kPad + kPad + 1};

    static int voxelIndex(int x, int y, int z) { return (x * kPad + y) * kPad + z; }
    /// Index of cell (x, y, z) (0..7) in distances().
    static int cellIndex(int x, int y, int z) { return (x << 6) | (y << 3) | z; }
    /// The cube of cells within `dist - 1` (Chebyshev) of cell c, in index space [lo, hi) per
    /// axis: every cell of it is clear when dist is c's distance. One definition for the ray's
    /// leaps and the beams' cubes.
    static void cellCube(const int* c, int dist, double* lo, double* hi)
    {
        for (int a = 0; a < 3; ++a) lo[a] = double(c[a] - dist + 1), hi[a] = double(c[a] + dist);
    }

    void reset(std::size_t slots)
    {
        mVoxels.assign(slots * kVoxels, V4{0, 0, 0, 0});
        mCells.assign(slots * 8, 0);
        mDistance.assign(slots * 512, 0);
        mSlots = slots;
    }
    std::size_t slots() const { return mSlots; }
    std::size_t bytes() const { return mSlots * kSlotBytes; }
    const V4* voxels(int slot) const { return mVoxels.data() + std::size_t(slot) * kVoxels; }
    /// Cell bits: word x, bit (y << 3) | z.
    const std::uint64_t* cells(int slot) const { return mCells.data() + std::size_t(slot) * 8; }
    /// Cell distances: index (x << 6) | (y << 3) | z; 0 for cells that must be sampled, D > 0 when
    /// every cell within D - 1 cells (Chebyshev) must not.
    const std::uint8_t* distances(int slot) const { return mDistance.data() + std::size_t(slot) * 512; }

    /// Computes a slot's cell distances from the cell bits of its 3^3 neighbourhood:
    /// `neighbour(n)` (n = (dx + 1) * 9 + (dy + 1) * 3 + dz + 1) yields the 8 words of block
    /// n's cell bits (all ones where unknown: conservative). Separable cube dilation of bit rows.
    template <class NeighbourBits> void computeDistances(int slot, const NeighbourBits& neighbour)
    {
        constexpr int N = 24; // cells -8 .. 15 of the block, bit z + 8 of row [x + 8][y + 8]
        std::uint32_t occ[N][N];
        for (int n = 0; n < 27; ++n) {
            const int bx = n / 9, by = n / 3 % 3, bz = n % 3;
            const std::uint64_t* w = neighbour(n);
            for (int x = 0; x < 8; ++x)
                for (int y = 0; y < 8; ++y) {
                    std::uint32_t& row = occ[bx * 8 + x][by * 8 + y];
                    if (bz == 0) row = 0;
                    row |= std::uint32_t((w[x] >> (y << 3)) & 0xff) << (bz * 8);
                }
        }
        std::uint8_t* dist = mDistance.data() + std::size_t(slot) * 512;
        auto settle = [&](int d) { // cells still clear of the dilated set are at distance > d
            for (int x = 0; x < 8; ++x)
                for (int y = 0; y < 8; ++y) {
                    const std::uint32_t row = occ[x + 8][y + 8] >> 8;
                    for (int z = 0; z < 8; ++z)
                        if (!((row >> z) & 1)) dist[cellIndex(x, y, z)] = std::uint8_t(d + 1);
                }
        };
        settle(0);
        for (int d = 1; d < kMaxCellDistance; ++d) { // dilate by one cell along z, y, x
            std::uint32_t tmp[N][N];
            for (int x = 0; x < N; ++x)
                for (int y = 0; y < N; ++y) {
                    const std::uint32_t r = occ[x][y];
                    tmp[x][y] = r | (r << 1) | (r >> 1);
                }
            for (int x = 0; x < N; ++x)
                for (int y = 0; y < N; ++y)
                    occ[x][y] = tmp[x][y] | (y > 0 ? tmp[x][y - 1] : ~0u) | (y + 1 < N ? tmp[x][y + 1] : ~0u);
            for (int x = 0; x < N; ++x)
                for (int y = 0; y < N; ++y)
                    tmp[x][y] = occ[x][y] | (x > 0 ? occ[x - 1][y] : ~0u) | (x + 1 < N ? occ[x + 1][y] : ~0u);
            std::memcpy(occ, tmp, sizeof(occ));
            settle(d);
        }
    }

    /// Interpolated {density, gx, gy, gz} in cell (x, y, z) (0..7) of a slot's voxels.
    static V4 sample(const V4* voxels, int x, int y, int z, float wx, float wy, float wz)
    {
        const V4* base = voxels + voxelIndex(x, y, z);
        V4 c[8];
        for (int n = 0; n < 8; ++n) c[n] = base[kCorner[n]];
        return trilinear4(c, wx, wy, wz);
    }

    /// Fills `slot` from the block's gathered 11^3 region (RegionGather.h).
    void fill(int slot, const float* region, const TransferFunction& tf)
    {
        V4* vox = mVoxels.data() + std::size_t(slot) * kVoxels;
        auto f = [region](int x, int y, int z) { return region[regionIndex(x + 1, y + 1, z + 1)]; };
        for (int x = 0; x < kPad; ++x)
            for (int y = 0; y < kPad; ++y)
                for (int z = 0; z < kPad; ++z)
                    vox[voxelIndex(x, y, z)] =
                        V4{f(x, y, z), centralDifference(f(x + 1, y, z), f(x - 1, y, z)),
                           centralDifference(f(x, y + 1, z), f(x, y - 1, z)),
                           centralDifference(f(x, y, z + 1), f(x, y, z - 1))};
        std::uint64_t* cells = mCells.data() + std::size_t(slot) * 8;
        const float inf = INFINITY;
        for (int x = 0; x < 8; ++x) {
            std::uint64_t word = 0;
            for (int y = 0; y < 8; ++y)
                for (int z = 0; z < 8; ++z) {
                    float lo = inf, hi = -inf;
                    for (int n = 0; n < 8; ++n) {
                        const float v = vox[voxelIndex(x, y, z) + kCorner[n]][0];
                        if (v < lo) lo = v; // NaN skipped: a NaN corner makes the sample NaN
                        if (v > hi) hi = v;
                    }
                    if (!isTransparentRangeSafe(tf, lo, hi)) word |= std::uint64_t(1) << ((y << 3) | z);
                }
            cells[x] = word;
        }
    }

private:
    std::vector<V4> mVoxels;
    std::vector<std::uint64_t> mCells;
    std::vector<std::uint8_t> mDistance;
    std::size_t mSlots = 0;
};

} // namespace vdbslab::render_detail
