// vdbslab: a picture of one slab set over a slice, like Fig. 5 (and Fig. 6) of Li, Kaufman,
// Kreeger 2001: slab boxes and portals drawn over a CT slice with the lumen tinted.
#pragma once

#include <vdbslab/render/Image.h>
#include <vdbslab/slab/SlabSet.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace vdbslab {

struct SlabFigureOptions
{
    /// Index of the slice along the set's v axis ((axis + 2) % 3); INT32_MIN: the lumen's middle.
    /// One outside the lumen's range is an InputError.
    std::int32_t slice = INT32_MIN;
    int pixelsPerVoxel = 0;               ///< 0: about 768 pixels across
    std::vector<std::uint32_t> highlight; ///< slabs to fill (e.g. a visible set)
};

/// The image's x runs along the set's u axis, its y along w (up = increasing w). Slab boxes that
/// reach the slice are outlined (green), portals on the slice are thick red segments on their
/// plane. `density` (HU) is the background when given, else black.
Image drawSlabFigure(const SlabSet& set, const openvdb::BoolGrid& lumen, const openvdb::FloatGrid* density,
                     const SlabFigureOptions& options = {});

} // namespace vdbslab
