// vdbslab (internal): trilinear interpolation of a FloatTree in index space.
//
// Same result as openvdb::tools::BoxSampler (tests check it) but faster for ray marching: the
// sampler keeps a small direct-mapped cache of leaf buffers, one slot per parity of the leaf
// coordinates (2 x 2 x 2 = 8 slots), so a sample, its gradient stencil (+-1 voxel) and the corners
// of cells straddling leaf faces all read leaf buffers directly; a ValueAccessor is consulted only
// on a cache miss. (OpenVDB's accessor caches one leaf, which the gradient stencil thrashes.)
// One sampler per thread (per tile).
#pragma once

#include "FastRounding.h"

#include <openvdb/openvdb.h>

namespace vdbslab::render_detail {

class TrilinearSampler
{
public:
    using TreeT = openvdb::FloatTree;
    using LeafT = TreeT::LeafNodeType;

    explicit TrilinearSampler(const TreeT& tree) : mAcc(tree)
    {
        for (Slot& s : mSlots) s.origin = openvdb::Coord::max(); // never a leaf origin (odd)
    }

    /// Value of the trilinear interpolant at continuous index position (x, y, z); voxel
    /// centres are at integer coordinates (OpenVDB's convention). Finite positions well inside
    /// the int range (the caster's clipped rays), as floorToInt needs.
    float sample(double x, double y, double z)
    {
        const int i = floorToInt(x), j = floorToInt(y), k = floorToInt(z);
        const float wx = float(x - double(i)), wy = float(y - double(j)), wz = float(z - double(k));
        float v[8]; // v[(dx << 2) | (dy << 1) | dz]
        if ((i & 7) != 7 && (j & 7) != 7 && (k & 7) != 7) {
            const Slot& s = slot(i, j, k);
            // A block without a leaf is one constant tile (or background).
            if (!s.data) return s.tile;
            const int off = ((i & 7) << 6) | ((j & 7) << 3) | (k & 7);
            const float* d = s.data + off;
            v[0] = d[0], v[1] = d[1], v[2] = d[8], v[3] = d[9];
            v[4] = d[64], v[5] = d[65], v[6] = d[72], v[7] = d[73];
        } else {
            for (int n = 0; n < 8; ++n) v[n] = value(i + (n >> 2), j + ((n >> 1) & 1), k + (n & 1));
        }
        const float a00 = v[0] + wz * (v[1] - v[0]);
        const float a01 = v[2] + wz * (v[3] - v[2]);
        const float a10 = v[4] + wz * (v[5] - v[4]);
        const float a11 = v[6] + wz * (v[7] - v[6]);
        const float b0 = a00 + wy * (a01 - a00);
        const float b1 = a10 + wy * (a11 - a10);
        return b0 + wx * (b1 - b0);
    }

    /// The voxel value at (i, j, k) (active or not), as tree.getValue would return it.
    float value(int i, int j, int k)
    {
        const Slot& s = slot(i, j, k);
        return s.data ? s.data[((i & 7) << 6) | ((j & 7) << 3) | (k & 7)] : s.tile;
    }

private:
    struct Slot
    {
        openvdb::Coord origin;
        const float* data = nullptr;
        float tile = 0.0f;
    };

    const Slot& slot(int i, int j, int k)
    {
        Slot& s = mSlots[((i >> 3) & 1) << 2 | ((j >> 3) & 1) << 1 | ((k >> 3) & 1)];
        const openvdb::Coord origin(i & ~7, j & ~7, k & ~7);
        if (s.origin != origin) {
            s.origin = origin;
            const LeafT* leaf = mAcc.probeConstLeaf(origin);
            s.data = leaf ? leaf->buffer().data() : nullptr;
            s.tile = leaf ? 0.0f : mAcc.getValue(origin);
        }
        return s;
    }

    openvdb::FloatGrid::ConstAccessor mAcc;
    Slot mSlots[8];
};

} // namespace vdbslab::render_detail
