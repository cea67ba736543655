// vdbslab (internal): one slab image, a parallel projection of a slab's sub-volume onto its front
// face (Li et al. 2001, sec. 5: "rendered with parallel projection"; the oblique projection onto
// an axis-aligned plane is Lacroute & Levoy's shear-warp factorisation).
//
// Geometry, in the grid's index space (voxel centres at integers). The slab set's axis is w, the
// in-plane axes u, v. The image lies on the front face w = wFront; the projection direction is
// q = (qu, qv, sigma) (so q advances one unit of w per unit of depth). Pixel (i, j) has its centre
// at (u, v) = (u0 + i h, v0 + j h) on the front face, and the index point at depth lambda (the
// orthogonal distance from the front face, 0 <= lambda <= thickness) along its ray is
//     P(i, j, lambda) = (u0 + i h + lambda qu, v0 + j h + lambda qv, wFront + sigma lambda).
// The depth image holds, per pixel, lambda of the first non-transparent sample (kNoHit: none).
#pragma once

#include <vdbslab/render/ReferenceRenderer.h>
#include <vdbslab/slab/SlabSet.h>

#include <openvdb/openvdb.h>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace vdbslab::render_detail {

/// A quantized projection direction of one slab: the key of its cached images.
struct SlabDirection
{
    int sigma = 1;      ///< +1: looking towards increasing w
    int iu = 0, iv = 0; ///< slope angles in units of the tolerance
    /// The slab holding the eye is cut at the eye: its front face moves to w = front2 / 2 (half
    /// voxels, at or behind the eye). kNoFront: the slab's own face.
    int front2 = kNoFront;
    static constexpr int kNoFront = -(1 << 30);
};

/// Largest in-plane slope of a projection direction (63.4 degrees off the axis): steeper wanted
/// directions are clamped (slabs seen side-on; the warp absorbs the rest).
constexpr double kMaxSlabSlope = 2.0;

/// Quantizes the index-space direction `d` for slabs of `axis` with angular step `stepDeg`.
SlabDirection quantizeDirection(const openvdb::Vec3d& d, int axis, double stepDeg);

struct SlabProjection
{
    int axis = 2, u = 0, v = 1;
    int sigma = 1;
    double wFront = 0, thickness = 1; ///< front face and orthogonal depth of the slab (index units)
    double qu = 0, qv = 0;            ///< in-plane slopes of the direction
    double u0 = 0, v0 = 0, h = 0.5;   ///< pixel (0, 0) centre and spacing on the front face
    int width = 0, height = 0;
    openvdb::BBoxd clip; ///< the sub-volume (index space) the rays are clipped to

    /// Index point of image position (x, y) in pixel units (pixel centres at integers) at depth lambda.
    openvdb::Vec3d point(double x, double y, double lambda) const
    {
        openvdb::Vec3d p;
        p[u] = u0 + x * h + lambda * qu;
        p[v] = v0 + y * h + lambda * qv;
        p[axis] = wFront + sigma * lambda;
        return p;
    }
    /// The direction q (index space, not unit).
    openvdb::Vec3d direction() const
    {
        openvdb::Vec3d d;
        d[u] = qu, d[v] = qv, d[axis] = sigma;
        return d;
    }
};

/// The sub-volume slab s of `set` stands for (index space): its box grown by `margin` voxels in u
/// and v, and in w on sides where the wall beyond its face lies in no sub-volume of the next layer:
/// the box stops short of its layer's planes, or some of its region's columns are outside every
/// next-layer box grown by `margin` (the colon's closed ends, whose wall lies beyond the last lumen
/// voxel, also when they end exactly on a plane).
openvdb::BBoxd slabSubVolume(const SlabSet& set, std::uint32_t s, int margin);

/// Projection of slab s of `set` for direction `dir`: its sub-volume (slabSubVolume) cut at
/// dir.front2; the image covers the sub-volume's shadow on the front face.
SlabProjection makeProjection(const SlabSet& set, std::uint32_t s, const SlabDirection& dir, double stepDeg,
                              double pixelSpacing, int margin);

/// The RGBA8 texels of a width x height image (R | G << 8 | B << 16 | A << 24) stored with its
/// edges replicated: one column and row before, two after. A bilinear fetch at a coordinate
/// clamped to [-1, size] (GL_LINEAR with CLAMP_TO_EDGE) then reads its four texels at one offset
/// without clamping each, which is most of what the CPU compositor does per fragment, for
/// (width + 3)(height + 3) texels of storage instead of a second, bordered copy of the image.
class BorderedTexels
{
public:
    BorderedTexels() = default;
    /// From `texels`, width * height of them row by row (none when either size is below 1).
    BorderedTexels(int width, int height, const std::uint32_t* texels);

    int width() const { return mWidth; }
    int height() const { return mHeight; }
    int stride() const { return mWidth + 3; } ///< texels from one row to the next
    /// Texel (x, y): x in [-1, width + 1], y in [-1, height + 1], the border clamped to the edge.
    const std::uint32_t* at(int x, int y) const
    {
        return mTexels.data() + std::ptrdiff_t(y + 1) * stride() + (x + 1);
    }
    std::uint32_t operator()(int x, int y) const { return *at(x, y); }
    /// The image's texels row by row, without the border.
    std::vector<std::uint32_t> unbordered() const;
    std::size_t bytes() const { return mTexels.size() * 4; }
    bool operator==(const BorderedTexels& o) const
    {
        return mWidth == o.mWidth && mHeight == o.mHeight && mTexels == o.mTexels;
    }

private:
    int mWidth = 0, mHeight = 0;
    std::vector<std::uint32_t> mTexels;
};

/// A rendered slab image: premultiplied RGBA8 (row j = v index, x = u index) and depth lambda.
struct SlabImage
{
    SlabProjection proj;
    BorderedTexels rgba; ///< premultiplied, proj.width x proj.height
    /// Deferred shading only (else empty): the texels' opacity-weighted sums of unit world
    /// normals n (|n| <= alpha), each component as the byte 128 + round(127 n) in R, G, B, and
    /// rgba's alpha byte in A (the compositor's lighting pass reads both in one fetch). `rgba`
    /// then holds the unlit colour (the cast without shading).
    BorderedTexels normal;
    std::vector<float> depth; ///< lambda of the first non-transparent sample, or Image::kNoHit
    std::uint64_t samples = 0;
    std::size_t bytes() const { return rgba.bytes() + normal.bytes() + depth.size() * 4 + sizeof(*this); }
};

/// Ray casts one slab image with the reference caster (its march, skipping and shading); with
/// `options.normals` also its normal texels (SlabImage::normal).
SlabImage renderSlabImage(const ReferenceRenderer& caster, const SlabProjection& proj,
                          const ReferenceRenderOptions& options);

/// The camera's own rays, clipped to the index-space box `clip` on the reference's sample lattice
/// (samples at the same depths as a full reference frame): the exact image of what lies in the
/// box, for the slabs around the eye where no parallel projection is adequate. `pixelPitch` > 1:
/// one ray per pitch x pitch pixels (ceil of the size over the pitch, on the same image plane),
/// upsampled bilinearly to the camera's size (depth: the nearest ray's).
Image renderClipped(const ReferenceRenderer& caster, const Camera& camera, const openvdb::BBoxd& clip,
                    const ReferenceRenderOptions& options, int pixelPitch = 1);

} // namespace vdbslab::render_detail
