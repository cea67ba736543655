// vdbslab (internal): the exact acceleration structure of the reference ray caster.
//
// Three levels, all conservative ("empty space leaping" with a min/max hierarchy, Levoy 1990;
// proximity clouds, Cohen & Sheffer 1994; Engel et al., Real-Time Volume Graphics §8.4):
//   1. A dense array over the data bounds with one 64-bit mask per 8^3 block (the leaf-node
//      grid): bit (bx << 4 | by << 2 | bz) is set when the 2^3 brick (bx, by, bz) must be sampled.
//      A brick is left clear only when the value range of the voxels that can influence a sample
//      inside it lies in one zero-opacity interval of the transfer function: trilinear
//      interpolation stays within [min, max] of its 8 corners (up to float rounding, see
//      isTransparentRangeSafe), so every such sample classifies as zero. The range is taken over
//      the brick's support [b, b + 2] dilated by one voxel, [b - 1, b + 3], so a block with mask
//      0 is transparent for every sample up to one voxel beyond it: rounding of a ray's exit
//      point can never skip a contributing sample.
//   2. A Chebyshev distance map over the blocks: distance(B) = D >= 1 means that every block
//      within D - 1 blocks of B (a cube of 2D - 1 blocks) has mask 0, so a ray may leap to that
//      cube's exit (a proximity cloud). Computed by the exact two-pass 26-neighbour chamfer.
//   3. Per occupied block (mask != 0, own leaf), a BlockStore slot: the padded 9^3 voxels with
//      their gradients and one bit per 1^3 cell (see BlockStore.h).
#pragma once

#include <vdbslab/render/ReferenceRenderer.h>

#include "BlockStore.h"

#include <cstdint>
#include <vector>

namespace vdbslab {

class ReferenceRenderer::SkipStructure
{
public:
    static constexpr int kBlockLog2 = 3; ///< 8^3 blocks (OpenVDB leaf nodes)
    static constexpr int kBrickLog2 = 1; ///< 2^3 bricks, 4^3 = 64 per block

    /// Builds every level for the blocks touching `indexBounds` (threaded, deterministic).
    /// `storeBudgetBytes` caps the block store; blocks beyond it are sampled from the tree.
    SkipStructure(const openvdb::FloatTree& tree, const TransferFunction& tf,
                  const openvdb::BBoxd& indexBounds, Interrupter* interrupter,
                  std::size_t storeBudgetBytes = render_detail::BlockStore::kDefaultBudgetBytes);

    /// Linear index of block (bx, by, bz) (block = floor(index / 8)), or -1 outside the array
    /// (lookups beyond the bounds are treated as occupied and unstored: conservative).
    long blockIndex(int bx, int by, int bz) const
    {
        const unsigned x = unsigned(bx - mMin[0]), y = unsigned(by - mMin[1]), z = unsigned(bz - mMin[2]);
        if (x >= unsigned(mDims[0]) || y >= unsigned(mDims[1]) || z >= unsigned(mDims[2])) return -1;
        return long((std::size_t(z) * mDims[1] + y) * mDims[0] + x);
    }

    /// Mask of block (bx, by, bz); all ones outside the array.
    std::uint64_t blockMask(int bx, int by, int bz) const
    {
        const long i = blockIndex(bx, by, bz);
        return i < 0 ? ~std::uint64_t(0) : mMasks[std::size_t(i)];
    }
    std::uint64_t mask(long index) const { return mMasks[std::size_t(index)]; }
    /// Chebyshev distance (blocks) to the nearest block with a non-zero mask, capped at 255;
    /// 0 for such blocks themselves.
    int distance(long index) const { return mDistance[std::size_t(index)]; }
    /// Store slot of the block, -1 when it is not stored.
    int slot(long index) const { return mSlot[std::size_t(index)]; }
    /// For an occupied block without a leaf whose whole gathered neighbourhood (voxels -1 .. +9:
    /// every sample's corners and gradient stencil) is one finite constant tile value: that
    /// value. Every sample in the block then interpolates to exactly it, and its gradient is
    /// exactly zero, as the tree path computes them. NaN otherwise. (Parallel slab rays that
    /// start in the tissue beyond the stored band spent a quarter of a cold 512^3 slab frame
    /// computing that from the tree.)
    float uniformValue(long index) const { return mUniform[std::size_t(index)]; }
    const render_detail::BlockStore& store() const { return mStore; }

    static int brickBit(int bx, int by, int bz) { return (bx << 4) | (by << 2) | bz; }
    /// The cube of blocks within `dist - 1` of block b, in voxels [lo, hi) per axis: all mask 0
    /// when dist is b's distance. One definition for the ray's leaps and the beams' cubes.
    static void blockCube(const int* b, int dist, double* lo, double* hi)
    {
        for (int a = 0; a < 3; ++a) lo[a] = double((b[a] - dist + 1) * 8), hi[a] = double((b[a] + dist) * 8);
    }

    /// Fraction of bricks that must be sampled.
    double occupiedFraction() const { return mOccupied; }
    /// Bytes held by all levels (for reports).
    std::size_t bytes() const;

private:
    void buildDistance();

    openvdb::Coord mMin{0, 0, 0};
    openvdb::Coord mDims{0, 0, 0};
    std::vector<std::uint64_t> mMasks;
    std::vector<std::uint8_t> mDistance;
    std::vector<int> mSlot;
    std::vector<float> mUniform;
    render_detail::BlockStore mStore;
    double mOccupied = 1.0;
};

} // namespace vdbslab
