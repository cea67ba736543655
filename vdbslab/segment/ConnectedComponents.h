// vdbslab (internal): 6-connected component labelling of a dense binary mask.
//
// Classic two-pass raster labelling with union-find (Rosenfeld & Pfaltz 1966; Wu, Otoo & Suzuki
// 2009 for the union-find details). Hand-written rather than openvdb::tools::segmentActiveVoxels
// because at ingest the volume is dense and half of it is outside air: labelling the dense mask
// in one linear pass is cheaper than first building a grid of that air.
#pragma once

#include <vdbslab/util/Interrupt.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <numeric>
#include <utility>
#include <vector>

namespace vdbslab {

/// The faces of a `dims` volume that voxel (i, j, k) lies on: bit 2a is the low face of axis a,
/// bit 2a+1 the high face.
inline std::uint8_t facesOfVoxel(std::size_t i, std::size_t j, std::size_t k, const openvdb::Coord& dims)
{
    return std::uint8_t((i == 0) | (i + 1 == std::size_t(dims.x())) << 1 | (j == 0) << 2 |
                        (j + 1 == std::size_t(dims.y())) << 3 | (k == 0) << 4 |
                        (k + 1 == std::size_t(dims.z())) << 5);
}

struct Component
{
    std::uint64_t voxels = 0;
    openvdb::CoordBBox bbox; ///< index bounds (inclusive)
    std::uint8_t faces = 0;  ///< faces of the volume it touches (facesOfVoxel's bits)

    void add(std::size_t i, std::size_t j, std::size_t k, const openvdb::Coord& dims)
    {
        const openvdb::Coord ijk{int(i), int(j), int(k)};
        if (voxels++ == 0)
            bbox = openvdb::CoordBBox(ijk, ijk);
        else
            bbox.expand(ijk);
        faces |= facesOfVoxel(i, j, k, dims);
    }
};

struct Labelling
{
    std::vector<std::uint32_t> labels; ///< 0 = off; else 1 + index into components; i fastest
    std::vector<Component> components;
};

/// Union-find over labels with path halving; the smaller root wins a union, so numbering by roots
/// follows the order the labels were made in (raster order in labelComponents).
struct UnionFind
{
    std::vector<std::uint32_t> parent;

    explicit UnionFind(std::size_t n = 1) : parent(n) { std::iota(parent.begin(), parent.end(), 0u); }
    std::uint32_t make()
    {
        parent.push_back(std::uint32_t(parent.size()));
        return parent.back();
    }
    std::uint32_t find(std::uint32_t x)
    {
        while (parent[x] != x) {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        return x;
    }
    std::uint32_t unite(std::uint32_t a, std::uint32_t b)
    {
        a = find(a);
        b = find(b);
        if (a == b) return a;
        if (a < b) std::swap(a, b);
        parent[a] = b;
        return b;
    }
};

/// Labels the 6-connected components of `mask` (dims voxels, i fastest). Deterministic: labels
/// are numbered in raster order of each component's first voxel.
Labelling labelComponents(const std::vector<std::uint8_t>& mask, const openvdb::Coord& dims,
                          Interrupter* interrupter = nullptr);

} // namespace vdbslab
