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
#include <vector>

namespace vdbslab {

struct Component
{
    std::uint64_t voxels = 0;
    openvdb::CoordBBox bbox; ///< index bounds (inclusive)
    /// Faces of the volume it touches: bit 2a is the low face of axis a, bit 2a+1 the high face.
    std::uint8_t faces = 0;
};

struct Labelling
{
    std::vector<std::uint32_t> labels; ///< 0 = off; else 1 + index into components; i fastest
    std::vector<Component> components;
};

/// Labels the 6-connected components of `mask` (dims voxels, i fastest). Deterministic: labels
/// are numbered in raster order of each component's first voxel.
Labelling labelComponents(const std::vector<std::uint8_t>& mask, const openvdb::Coord& dims,
                          Interrupter* interrupter = nullptr);

} // namespace vdbslab
