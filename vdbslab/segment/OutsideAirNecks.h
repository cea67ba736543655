// vdbslab (internal): cutting the thin necks that join inner air to the outside air.
//
// In CT colonography the colon is insufflated through a rectal catheter that stays in place during
// the scan: its air-filled lumen (a few mm wide) runs from the rectum out through the anus, so the
// colon's air is one 6-connected component with the air around the body and would be rejected as
// outside air. Segmentation papers cut it with a morphological opening of the air (e.g. Frimmel et
// al., Med. Phys. 2005, who remove the tube before region growing); here: erode the outside
// components by a box that no neck narrower than `neckMm` admits, label the eroded pieces, give
// every outside voxel back to its geodesically nearest piece (a multi-source breadth-first grow
// inside the component, so the rim the erosion took returns whole and a tube is shared out between
// its two ends), and split off the pieces that touch none of the faces across the body. Pieces
// that meet after the grow (a colon narrowed in places) are merged again.
#pragma once

#include "segment/ConnectedComponents.h"

#include <cstdint>
#include <vector>

namespace vdbslab {

/// Splits the components whose `faces & acrossBodyFaces` are set (outside air) where the eroded
/// component falls into pieces, appending the inner pieces to `lab.components` (the outside
/// component keeps the rest, with its voxel count and bounds updated). `labelled` is the mask that
/// was labelled; it is used as scratch and restored (labels != 0). Returns the number of pieces
/// split off. Deterministic: the pieces are numbered in raster order.
std::size_t splitOffOutsideAirNecks(Labelling& lab, std::vector<std::uint8_t>& labelled,
                                    const openvdb::Coord& dims, const openvdb::Vec3d& spacing,
                                    std::uint8_t acrossBodyFaces, double neckMm, bool threaded);

} // namespace vdbslab
