// vdbslab (internal): telling tagged fluid from bone for electronic cleansing.
//
// Cleansing counts the voxels above the fluid threshold that touch the colon air as lumen
// (LumenSegmentation.cpp). Bone is above that threshold too, and where the colon passes close to
// it the partial-volume bridge reaches it through the thin wall: on scans coarser than about
// 1.5 mm, 2-30 % of the lumen was bone. What tells them apart is the level (as in the cleansing
// literature, e.g. Zalis et al., "Digital subtraction bowel cleansing for CT colonography using
// morphological and linear filtration methods", IEEE TMI 2004, who find the air/fluid boundary):
// a pool lies in the lumen and meets the air over its whole surface that is not wall, so the fluid
// voxels within the air's 2-voxel reach number about its cross-section; bone meets the colon air
// only where the colon happens to pass its surface.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace vdbslab {

/// contact / V^(2/3) below which a fluid component has no level (see removeFluidWithoutALevel).
constexpr double kMinFluidLevelContact = 0.25;

/// Clears from `fluid` (dims voxels, i fastest) its 6-connected components whose voxels within
/// `nearAir` (the air dilated by the bridge's reach) number less than kMinFluidLevelContact
/// V^(2/3), V the component's voxels: measured 2.0-2.5 on the phantom's pools at 96^3-384^3, a
/// tube of radius r filled over a length L gives 2.93 (r / L)^(2/3) (0.30 at L = 30 r), bone near
/// the colon 0.003-0.18. Labels runs of fluid, not voxels (the fluid is a few % of a CT), so it
/// needs no label per voxel. Returns the voxels cleared. Deterministic.
std::uint64_t removeFluidWithoutALevel(std::vector<std::uint8_t>& fluid,
                                       const std::vector<std::uint8_t>& nearAir, const openvdb::Coord& dims);

} // namespace vdbslab
