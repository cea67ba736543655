// vdbslab (internal): the geometry a slab image is warped with (Li et al. 2001, Fig. 3, Fig. 4,
// Fig. 8 and sec. 6), and McMillan's occlusion-compatible drawing order.
//
// Every mesh is a height field over the slab image: a vertex is an image position (texel units,
// texel centres at k + 0.5) lifted to a depth lambda along the projection direction. Because the
// image is the parallel projection of the mesh along that direction, the texture coordinate of a
// vertex is its image position and stays exact under linear interpolation (projective texture
// mapping, sec. 6). Vertices are kept in index space; the compositors map them to the camera.
#pragma once

#include "render/SlabImage.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace vdbslab::render_detail {

class NonZeroTexels;

struct WarpMesh
{
    std::vector<openvdb::Vec3f> position; ///< index space
    std::vector<openvdb::Vec2f> texel;    ///< image position in texels (also the texture coordinate)
    std::vector<std::uint32_t> triangles; ///< three vertex indices each
    double errorVoxels = 0.0;             ///< geometric error bound relative to the finest depth mesh
    /// Per triangle: 1 when every texel its bilinear fetches can read is zero (markBlankTriangles),
    /// so drawing it blends nothing; empty when not marked.
    std::vector<std::uint8_t> blank;

    std::size_t triangleCount() const { return triangles.size() / 3; }
    std::size_t bytes() const
    {
        return position.size() * 20 + triangles.size() * 4 + blank.size() + sizeof(*this);
    }
};

/// Plane (Fig. 3): the image on one rectangle at the slab's middle plane.
WarpMesh planeMesh(const SlabImage& image);
/// The portal model (Fig. 4) as a depth function over the image: 0 on the image border (the
/// front face), the slab's thickness inside the bounding rectangle of the back portals projected
/// along the direction, linear in between (the colon wall as a frustum from portal to portal).
struct PortalFrame
{
    double xs[4] = {0, 0, 0, 0}, ys[4] = {0, 0, 0, 0}; ///< texel breaks: border, back portal, border
    double thickness = 1.0;
    bool open = true; ///< false: no back portal (a colon end), depth = thickness everywhere
    double depth(double x, double y) const;
};
PortalFrame portalFrame(const SlabImage& image, const SlabSet& set, std::uint32_t slab);

/// Portal model mesh: the 4 x 4 vertices of the frame (2 x 2 on the back face when closed).
WarpMesh portalMesh(const SlabImage& image, const SlabSet& set, std::uint32_t slab);

/// Depths below this (voxels) mean the ray was opaque from the slab face on.
constexpr double kCutFaceDepth = 0.5;

/// Depth mesh (Fig. 8): a regular grid every `gridPixels` texels lifted by the depth image (rays
/// without a hit lie on the back face). With a `frame`, texels whose ray is opaque from the face
/// on (the wall cut by the face, which parallel rays along a tube see instead of its inside) take
/// the portal model's depth: the mesh refines the portal model wherever real surfaces are hit.
WarpMesh depthMesh(const SlabImage& image, int gridPixels, const PortalFrame* frame = nullptr);
/// Adaptive depth mesh: the depth mesh at `gridPixels` on a restricted quadtree (Pajarola 1998).
/// Aligned blocks of 2^l x 2^l grid cells (l <= `maxLevels`) whose grid vertices all lie within
/// `toleranceVoxels` of the block's two corner triangles, and whose cells are all blank or all
/// drawn (markBlankTriangles: no fragment the regular grid leaves out), are drawn as those two
/// triangles; neighbouring blocks differ by at most one level, and a block next to finer ones is
/// drawn as a fan through their shared edge midpoints (from a corner on no split edge, else from
/// its centre), so no T-junction opens a crack.
/// Every grid vertex the mesh leaves out lies within about 2 x `toleranceVoxels` of it.
/// `toleranceVoxels` <= 0 or `maxLevels` 0: the regular depth mesh.
/// `texels`: the image's NonZeroTexels when the caller has them (else built here).
WarpMesh quadtreeDepthMesh(const SlabImage& image, int gridPixels, const PortalFrame* frame,
                           double toleranceVoxels, int maxLevels = 2, const NonZeroTexels* texels = nullptr);
/// Mipmesh: level 0 the depth mesh at `gridPixels`, then OpenMesh Decimater (quadric error,
/// no image-plane flips, border locked) with the error bounds 0.25, 0.5, 1, 2, 4 voxels, as far
/// as the levels' bounds (2 e) stay within `maxErrorVoxels` (decimation is the costly part: no
/// level is built that the slab could not draw).
std::vector<WarpMesh> mipMesh(const SlabImage& image, int gridPixels, const PortalFrame* frame = nullptr,
                              double maxErrorVoxels = 8.0);

/// Building blocks shared by the depth meshes.
/// Grid positions 0.5, 0.5 + g, ... and always the last texel centre n - 0.5 (texels).
std::vector<double> gridStops(int n, int g);
/// The depth (lambda, voxels) a mesh vertex at texel centre (x, y) takes (see depthMesh).
double vertexDepth(const SlabImage& image, const PortalFrame* frame, double x, double y);
/// Adds vertex (texel x, y) lifted to lambda; returns its index.
std::uint32_t addVertex(WarpMesh& m, const SlabProjection& p, double x, double y, double lambda);

/// Which texels of a slab image are non-zero (premultiplied: blend anything), as a summed-area
/// table: whether any texel a bilinear fetch inside a texel rectangle can read is non-zero.
class NonZeroTexels
{
public:
    explicit NonZeroTexels(const SlabImage& image);
    bool empty() const { return mSat.empty(); } ///< an image without texels (or malformed)
    /// Any non-zero texel read by fetches at texel coordinates [s0, s1] x [t0, t1], grown by one
    /// texel for rounding of interpolated coordinates. True when empty() (nothing is known).
    bool anyRead(double s0, double s1, double t0, double t1) const;

private:
    std::uint32_t at(int x, int y) const { return mSat[std::size_t(y) * (mWidth + 1) + x]; }
    std::uint32_t& at(int x, int y) { return mSat[std::size_t(y) * (mWidth + 1) + x]; }
    int mWidth = 0, mHeight = 0;
    std::vector<std::uint32_t> mSat;
};

/// Marks the triangles of `m` that blend nothing: every texel a bilinear fetch inside the
/// triangle's texel bounding box can read (grown by one texel for rounding of interpolated
/// coordinates) is zero in all four premultiplied channels. Slab images of tubes are mostly such
/// texels (rays that leave the slab without a hit): 68 % of the fragments of a 512^3 phantom
/// frame. A zero texel blends as a no-op (d + (1 - d.a) 0 = d) and sets no depth, so leaving
/// these triangles out of the draw order changes no bit of a frame.
void markBlankTriangles(WarpMesh& m, const SlabImage& image);
/// The same from the image's NonZeroTexels (one table for every mesh of an image).
void markBlankTriangles(WarpMesh& m, const NonZeroTexels& texels);

/// The epipole: where the parallel projection through the eye (index space) meets the image,
/// in texels.
openvdb::Vec2d epipole(const SlabProjection& proj, const openvdb::Vec3d& eyeIndex);

/// Triangles front to back for an eye whose epipole is `e` (McMillan 1997): along every line
/// through the epipole a point nearer the eye projects nearer the epipole, so sorting by the
/// distance of the triangle's centroid to the epipole is occlusion compatible for a height field.
/// Counting sort (linear time, stable: deterministic). Blank triangles (markBlankTriangles) are
/// left out after sorting, so the others keep the order they have among all triangles.
void occlusionOrder(const WarpMesh& mesh, const openvdb::Vec2d& e, std::vector<std::uint32_t>& order,
                    std::vector<float>& key);

} // namespace vdbslab::render_detail
