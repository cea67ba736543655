// vdbslab: slab sets, portals and the slab graph (Li, Kaufman, Kreeger 2001, sections 3-4).
//
// For each index axis w (X, Y, Z) the lumen is cut by planes every `thickness` voxels. A layer is
// the stack of voxel slices with floor(w / thickness) == L (layers are aligned to index 0, i.e. to
// the volume, not to the lumen). Each layer is OR-compressed to a 2D bitmap over the in-plane axes
// (u, v) = ((w + 1) % 3, (w + 2) % 3); every 4-connected region of that bitmap is a slab, its box
// the region's bounding rectangle extruded over the occupied w range of the region's voxels.
// Every lumen voxel belongs to exactly one slab of each set: the region holding its (u, v) column
// in its layer. Boxes of one layer may overlap; regions never do.
//
// A portal joins slab A (layer L) and slab B (layer L + 1) when some column (u, v) is lumen both
// in A's last slice (w = plane - 1) and B's first slice (w = plane): the lumen voxel pairs that
// cross the plane w = plane - 0.5 (continuous index coordinates, voxel centres at integers). Its
// rectangle is the bounding rectangle of those crossing columns. All coordinates are index space.
#pragma once

#include <vdbslab/util/Interrupt.h>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace vdbslab {

struct Asset;

/// Default slab thickness as a length: planes about every 12 mm, whatever the voxel size. Error and
/// popping against the exact reference depend on the slabs' size in millimetres, not in voxels
/// (docs/slabs.md, "Choosing the thickness").
constexpr double kDefaultSlabThicknessMm = 12.0;

/// The thickness in voxels of slabs about `lengthMm` thick for voxels of `spacingMm`: the length
/// over the smallest spacing, rounded, clamped to [2, 64]. The smallest spacing because one d
/// serves all three sets: with anisotropic voxels the set across the coarse axis gets thicker
/// slabs, never thinner ones. Throws Error on a non-finite or non-positive length or spacing.
int slabThicknessForLength(double lengthMm, const openvdb::Vec3d& spacingMm);
/// slabThicknessForLength(kDefaultSlabThicknessMm, spacingMm): 16 voxels at 0.74 mm, 8 at 1.5 mm,
/// 4 at 3 mm.
int defaultSlabThickness(const openvdb::Vec3d& spacingMm);
/// The same for a grid's voxel size.
int defaultSlabThickness(const openvdb::GridBase& grid);

struct SlabOptions
{
    int thickness = 0; ///< d, voxels between cutting planes (>= 1); 0: defaultSlabThickness(lumen)
    Interrupter* interrupter = nullptr;
    bool threaded = true;
};

/// In-plane axes of the set along `axis`.
inline int slabAxisU(int axis)
{
    return (axis + 1) % 3;
}
inline int slabAxisV(int axis)
{
    return (axis + 2) % 3;
}

/// floor(a / b) for b > 0 (layers of negative coordinates).
inline std::int32_t floorDiv(std::int32_t a, std::int32_t b)
{
    return a >= 0 ? a / b : -((-std::int64_t(a) + b - 1) / b);
}

/// One row piece of a slab's 2D region: columns u0..u1 (inclusive) of row v.
struct SlabRun
{
    std::int32_t v = 0, u0 = 0, u1 = 0;
};

struct Slab
{
    openvdb::CoordBBox box; ///< tightest box (inclusive voxel indices) of the region's voxels
    std::int32_t layer = 0;
    std::uint32_t firstRun = 0; ///< the region, as runs in SlabSet::runs (sorted by v, then u0)
    std::uint32_t runCount = 0;
    std::uint64_t voxels = 0; ///< lumen voxels in the region
};

struct Portal
{
    std::uint32_t lower = 0;     ///< slab in layer L
    std::uint32_t upper = 0;     ///< slab in layer L + 1
    std::int32_t plane = 0;      ///< first w of layer L + 1; the portal lies at w = plane - 0.5
    std::int32_t u0 = 0, v0 = 0; ///< bounding rectangle of the crossing columns (inclusive)
    std::int32_t u1 = 0, v1 = 0;
    std::uint32_t columns = 0; ///< crossing columns (lumen voxel pairs across the plane)
};

/// The layer whose continuous range [L d - 0.5, (L + 1) d - 0.5) holds the index-space coordinate
/// `w` along the set's axis (voxel centres at integers, so a layer's voxels and its boxes' extent).
/// Positions beyond +-2^62 voxels (a camera far outside any volume) give the layers there, not a
/// conversion beyond int64 (undefined).
inline std::int64_t layerOfPosition(double w, int thickness)
{
    constexpr double kFar = 4611686018427387904.0; // 2^62
    const double layer = std::floor((w + 0.5) / double(thickness));
    return std::int64_t(std::clamp(layer, -kFar, kFar)); // w is finite (Camera::validate)
}

struct SlabSet
{
    int axis = 2;
    int thickness = 1;                        ///< d (set by the build)
    std::int32_t firstLayer = 0;              ///< layer of layerBegin[0]
    std::vector<Slab> slabs;                  ///< by layer, then by first pixel in (v, u) order
    std::vector<std::uint32_t> layerBegin{0}; ///< slabs of layer firstLayer + i: [b[i], b[i+1])
    std::vector<SlabRun> runs;
    std::vector<Portal> portals; ///< by plane, then lower, then upper
    /// Slab graph (CSR): portals with slab s as lower: upPortals[upBegin[s] .. upBegin[s+1]).
    std::vector<std::uint32_t> upBegin, upPortals, downBegin, downPortals;
    double buildSeconds = 0.0;

    int layerCount() const { return int(layerBegin.size()) - 1; }
    std::int32_t layerOf(std::int32_t w) const { return floorDiv(w, thickness); }
    /// The slab whose region holds ijk's column in ijk's layer, or -1.
    std::int64_t slabAt(const openvdb::Coord& ijk) const;
    /// Does slab s's region hold column (u, v)?
    bool regionContains(std::uint32_t s, std::int32_t u, std::int32_t v) const;
    std::uint64_t boxVoxels() const; ///< sum of box volumes (voxels the renderer visits)
    std::size_t memoryBytes() const;
    /// (Re)builds the CSR slab graph from `portals`.
    void buildGraph();
};

struct SlabSets
{
    std::array<SlabSet, 3> sets; ///< indexed by axis (0 = x, 1 = y, 2 = z)
    int thickness = 1;           ///< d of all three sets (set by the build)
    std::uint64_t lumenVoxels = 0;
    openvdb::CoordBBox lumenBBox; ///< active voxel bounding box of the lumen
    double buildSeconds = 0.0;    ///< all three sets

    const SlabSet& operator[](int axis) const { return sets[std::size_t(axis)]; }
    std::size_t memoryBytes() const;
};

/// Builds one set from the lumen's active topology (leaves and tiles; never densified).
/// Deterministic: the result does not depend on `threaded` or the thread count.
SlabSet buildSlabSet(const openvdb::BoolGrid& lumen, int axis, const SlabOptions& options = {});
/// Builds the three sets. An empty lumen gives three empty sets.
SlabSets buildSlabSets(const openvdb::BoolGrid& lumen, const SlabOptions& options = {});

/// Metadata keys (docs/slabs.md, "Format").
constexpr const char* kSlabsSummaryKey = "vdbslab_slabs_v1"; ///< JSON summary
constexpr const char* kSlabsKeyPrefix = "vdbslab_slabs_v1_"; ///< + "x" / "y" / "z": tables

/// Writes the three sets into asset.extraMetadata (replacing older slab keys).
void storeSlabSets(Asset& asset, const SlabSets& sets);
/// Reads them back; nullopt when the asset has none or they were built for another lumen
/// (voxel count or bounding box differ). Throws InputError on corrupt tables.
std::optional<SlabSets> loadSlabSets(const Asset& asset);
/// The asset's stored sets when present and of `thickness` (0: any), else built from its lumen
/// (thickness 0: defaultSlabThickness of the lumen). What every renderer and the bench start from.
SlabSets slabSetsOf(const Asset& asset, int thickness = 0, Interrupter* interrupter = nullptr);

/// One set's tables as bytes (zlib-compressed little-endian binary, base64) and back.
std::string encodeSlabSet(const SlabSet& set);
SlabSet decodeSlabSet(const std::string& text);

} // namespace vdbslab
