// vdbslab: slab set choice and portal-based visibility culling (Li, Kaufman, Kreeger 2001, sec. 5).
//
// All the geometry is done in the lumen grid's index space: the camera is mapped there with the
// inverse of the grid's (affine) index-to-world map, which keeps planes planar and rays straight,
// so the axis-aligned portals stay axis-aligned rectangles and clipping is a comparison.
#pragma once

#include <vdbslab/slab/SlabSet.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace vdbslab {

/// A perspective camera in world coordinates (RAS mm). The renderer's Camera adapts to this.
struct ViewFrustum
{
    openvdb::Vec3d eye{0.0, 0.0, 0.0};
    openvdb::Vec3d direction{0.0, 0.0, 1.0}; ///< view direction (normalised on use)
    openvdb::Vec3d up{0.0, 1.0, 0.0};        ///< need not be orthogonal to direction
    double fovYDeg = 60.0;                   ///< vertical field of view, in (0, 180)
    double aspect = 1.0;                     ///< width / height
    double nearMm = 0.1;                     ///< near plane (the culling treats it as 0: conservative)
};

struct VisibilityOptions
{
    /// Keep the previous set until another axis is this many degrees closer to the view direction.
    double hysteresisDeg = 8.0;
    /// A ray that leaves the lumen by crossing a layer plane gathers the wall's opacity in the next
    /// layer, whose slab the lumen-only sweep may never reach. So for every slab reached, the slabs
    /// of the next layer whose in-plane box, grown by this many voxels, meets the footprint of its
    /// rays on the plane between them are listed too ("wall slabs", not swept on from). Use the
    /// renderer's in-plane padding of slab boxes (SlabRenderer sets its marginVoxels here);
    /// negative: the paper's lumen-only culling. Must be finite.
    double wallMarginVoxels = 2.0;
};

struct VisibleSet
{
    int axis = 2;                     ///< the set the slabs belong to
    bool eyeInLumen = false;          ///< false: fallback (every slab whose box the frustum touches)
    std::int64_t eyeSlab = -1;        ///< slab holding the eye's voxel, or -1
    std::vector<std::uint32_t> slabs; ///< visible slabs, ascending ids
    std::uint32_t portalsTested = 0;
    std::uint32_t wallSlabs = 0; ///< slabs listed only for the wall beyond a plane (in `slabs` too)
};

/// Answers visibility queries for one lumen's slab sets. Keeps scratch memory between queries
/// (one object per rendering thread).
class SlabVisibility
{
public:
    /// `lumen` is the grid the sets were built from: its transform (must be linear, i.e. affine)
    /// maps the camera to index space, its voxels tell whether the eye is in the lumen. Both
    /// `sets` and `lumen` must outlive this object.
    SlabVisibility(const SlabSets& sets, const openvdb::BoolGrid& lumen,
                   const VisibilityOptions& options = {});

    /// The axis whose set to use: the index axis closest to the view direction, except that the
    /// previous axis (-1: none) is kept within the hysteresis margin.
    int chooseAxis(const ViewFrustum& camera, int previousAxis = -1) const;

    /// The two index axes closest to the view direction (`first` is chooseAxis without a
    /// previous axis) and how many degrees farther off the view `second` is than `first`: 0 on
    /// the boundary between their sets.
    struct NearestAxes
    {
        int first, second;
        double gapDeg;
    };
    NearestAxes nearestAxes(const ViewFrustum& camera) const;

    /// Conservative visible slabs of set `axis`: every slab that a frustum ray reaches while it
    /// stays in the lumen (from the eye's voxel; see docs/slabs.md), and the wall slabs beyond
    /// (VisibilityOptions::wallMarginVoxels).
    void query(const ViewFrustum& camera, int axis, VisibleSet& out);

    /// The four corner rays (index space, from eye) and the eye in index space.
    void frustumInIndexSpace(const ViewFrustum& camera, openvdb::Vec3d& eye, openvdb::Vec3d corners[4]) const;

private:
    const SlabSets& mSets;
    openvdb::math::Transform::ConstPtr mXform;
    openvdb::BoolGrid::ConstAccessor mLumen;
    VisibilityOptions mOptions;
    // Per-query scratch: accumulated ray slope rectangles per slab, and the slabs touched.
    struct SlopeRect
    {
        double lo[2], hi[2];
    };
    std::vector<SlopeRect> mRect;
    std::vector<std::uint8_t> mMark; // 0: not listed, kReached: swept, kWall: wall slab only
    std::vector<std::uint32_t> mTouched, mFrontier, mNext;
    void addWallSlabs(const SlabSet& set, const openvdb::Vec3d& eye, std::uint32_t s, int sign,
                      VisibleSet& out);
    void sweep(const SlabSet& set, const openvdb::Vec3d& eye, const openvdb::Vec3d corners[4],
               std::uint32_t start, int sign, VisibleSet& out);
    void fallback(const SlabSet& set, const openvdb::Vec3d& eye, const openvdb::Vec3d corners[4],
                  VisibleSet& out);
};

/// Brute-force reference (the tests' oracle): marches `raysX` x `raysY` rays spread over the image
/// window (edges and corners included) voxel by voxel (3D DDA) from the eye through the lumen and
/// returns the slabs of set `axis` they enter, ascending. A ray stops at the first voxel that is
/// not lumen; a ray starting outside the lumen first skips to where it enters it.
std::vector<std::uint32_t> referenceVisibleSlabs(const SlabSet& set, const openvdb::BoolGrid& lumen,
                                                 const ViewFrustum& camera, int raysX, int raysY);

} // namespace vdbslab
