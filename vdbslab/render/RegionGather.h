// vdbslab (internal): gathering the 11^3 voxel neighbourhood of one 8^3 block (the leaf-node grid)
// straight from leaf buffers, shared by the skip masks and the padded block store of the
// reference ray caster. Voxel o + (-1 .. 9) along each axis; region index ((x * 11) + y) * 11 + z.
#pragma once

#include <openvdb/openvdb.h>

#include <limits>

namespace vdbslab::render_detail {

constexpr int kRegion = 11; // voxels o - 1 .. o + 9 of a block at origin o

inline int regionIndex(int x, int y, int z)
{
    return (x * kRegion + y) * kRegion + z;
}

/// Gathers the region from the (up to) 27 leaves or tiles it overlaps (1331 accessor look-ups per
/// block would dominate). Returns false when no leaf is involved (the region is made of constant
/// tiles, `vals` left unset): then `tileLo` / `tileHi` hold the range of those tile values.
/// `ownLeaf` (optional) tells whether the block itself is a leaf.
inline bool gatherRegion(openvdb::FloatGrid::ConstAccessor& acc, const openvdb::Coord& o, float* vals,
                         float& tileLo, float& tileHi, bool* ownLeaf = nullptr)
{
    struct Span
    {
        int local, count, leaf; // first region index, voxel count, first index inside the leaf
    };
    static constexpr Span spans[3] = {{0, 1, 7}, {1, 8, 0}, {9, 2, 0}};
    const openvdb::FloatTree::LeafNodeType* leaves[27];
    bool anyLeaf = false;
    for (int n = 0; n < 27; ++n) {
        const openvdb::Coord c = o.offsetBy((n / 9 - 1) * 8, (n / 3 % 3 - 1) * 8, (n % 3 - 1) * 8);
        leaves[n] = acc.probeConstLeaf(c);
        anyLeaf |= leaves[n] != nullptr;
    }
    if (ownLeaf) *ownLeaf = leaves[13] != nullptr;
    tileLo = std::numeric_limits<float>::infinity();
    tileHi = -tileLo;
    for (int n = 0; n < 27; ++n) {
        const Span& sx = spans[n / 9];
        const Span& sy = spans[n / 3 % 3];
        const Span& sz = spans[n % 3];
        if (!leaves[n]) {
            const float v = acc.getValue(o.offsetBy((n / 9 - 1) * 8, (n / 3 % 3 - 1) * 8, (n % 3 - 1) * 8));
            if (v < tileLo) tileLo = v; // comparisons skip NaN (classified transparent)
            if (v > tileHi) tileHi = v;
            if (!anyLeaf) continue;
            for (int x = 0; x < sx.count; ++x)
                for (int y = 0; y < sy.count; ++y)
                    for (int z = 0; z < sz.count; ++z)
                        vals[regionIndex(sx.local + x, sy.local + y, sz.local + z)] = v;
            continue;
        }
        const float* d = leaves[n]->buffer().data();
        for (int x = 0; x < sx.count; ++x)
            for (int y = 0; y < sy.count; ++y)
                for (int z = 0; z < sz.count; ++z)
                    vals[regionIndex(sx.local + x, sy.local + y, sz.local + z)] =
                        d[((sx.leaf + x) << 6) | ((sy.leaf + y) << 3) | (sz.leaf + z)];
    }
    return anyLeaf;
}

} // namespace vdbslab::render_detail
