// vdbslab (internal): the "mipmesh", the paper's future work made real (Li et al. 2001, sec. 6
// and sec. 8: "we will apply mesh simplification"): a pyramid of depth meshes simplified with
// OpenMesh's Decimater (Garland & Heckbert quadric error metric).
//
// Each level continues the previous one with a larger bound, so level k's quadric error against
// level k-1 is below e_k and against level 0 below e_1 + ... + e_k < 2 e_k (e_k doubles). Two
// constraints keep it drawable by the occlusion-compatible order (a height field over the image):
// a collapse may not turn any triangle over in the image plane (our HeightField module), and the
// image border is locked so the slab image stays fully covered.
#include "render/WarpMesh.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModBaseT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include <array>

namespace vdbslab::render_detail {

namespace {

struct MeshTraits : public OpenMesh::DefaultTraits
{
    typedef OpenMesh::Vec3d Point;
    VertexAttributes(OpenMesh::Attributes::Status);
    EdgeAttributes(OpenMesh::Attributes::Status);
    FaceAttributes(OpenMesh::Attributes::Status);
};
using TriMesh = OpenMesh::TriMesh_ArrayKernelT<MeshTraits>;

/// Rejects a collapse that would flip or degenerate a triangle's (x, y) projection: the mesh must
/// stay a height field over the slab image.
template <class MeshT> class ModHeightFieldT : public OpenMesh::Decimater::ModBaseT<MeshT>
{
public:
    DECIMATING_MODULE(ModHeightFieldT, MeshT, HeightField);
    explicit ModHeightFieldT(MeshT& mesh) : Base(mesh, true) {}

    float collapse_priority(const CollapseInfo& ci) override
    {
        const MeshT& m = Base::mesh();
        for (auto fh : m.vf_range(ci.v0)) {
            std::array<typename MeshT::Point, 3> p;
            int k = 0;
            bool gone = false;
            for (auto vh : m.fv_range(fh)) {
                if (vh == ci.v1) gone = true; // the face collapses away
                p[std::size_t(k++)] = vh == ci.v0 ? ci.p1 : m.point(vh);
            }
            if (gone) continue;
            const double area =
                (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
            if (!(area > 1e-9)) return float(Base::ILLEGAL_COLLAPSE);
        }
        return float(Base::LEGAL_COLLAPSE);
    }
};

WarpMesh snapshot(const TriMesh& tm, const WarpMesh& base, OpenMesh::VPropHandleT<int> original, double error)
{
    WarpMesh m;
    m.errorVoxels = error;
    std::vector<std::int64_t> remap(base.position.size(), -1);
    for (auto fh : tm.faces()) {
        if (tm.status(fh).deleted()) continue;
        for (auto vh : tm.fv_range(fh)) {
            const int o = tm.property(original, vh);
            if (remap[std::size_t(o)] < 0) {
                remap[std::size_t(o)] = std::int64_t(m.position.size());
                m.position.push_back(base.position[std::size_t(o)]);
                m.texel.push_back(base.texel[std::size_t(o)]);
            }
            m.triangles.push_back(std::uint32_t(remap[std::size_t(o)]));
        }
    }
    return m;
}

} // namespace

std::vector<WarpMesh> mipMesh(const SlabImage& image, int gridPixels, const PortalFrame* frame,
                              double maxErrorVoxels)
{
    std::vector<WarpMesh> levels;
    levels.reserve(6); // `base` refers into it: no reallocation (level 0 + at most five bounds)
    levels.push_back(depthMesh(image, gridPixels, frame));
    const WarpMesh& base = levels.front();
    const SlabProjection& p = image.proj;

    // Simplify in the un-sheared height-field frame (image position in voxels, depth lambda): the
    // shear to index space changes distances by at most |q| (<= 3 for slopes <= 2).
    TriMesh tm;
    OpenMesh::VPropHandleT<int> original;
    tm.add_property(original);
    std::vector<TriMesh::VertexHandle> vh(base.position.size());
    for (std::size_t i = 0; i < base.position.size(); ++i) {
        const openvdb::Vec3f& x = base.position[i];
        const double lambda = p.sigma * (double(x[p.axis]) - p.wFront);
        vh[i] = tm.add_vertex(TriMesh::Point(base.texel[i][0] * p.h, base.texel[i][1] * p.h, lambda));
        tm.property(original, vh[i]) = int(i);
    }
    for (std::size_t t = 0; t < base.triangleCount(); ++t) {
        // Skip degenerate triangles (one-texel images).
        const auto a = vh[base.triangles[3 * t]], b = vh[base.triangles[3 * t + 1]],
                   c = vh[base.triangles[3 * t + 2]];
        if (a == b || b == c || a == c) continue;
        tm.add_face(a, b, c);
    }
    if (tm.n_faces() == 0 || maxErrorVoxels < 2.0 * 0.25) return levels; // no coarser level wanted
    for (auto v : tm.vertices())
        if (tm.is_boundary(v)) tm.status(v).set_locked(true);

    for (const double e : {0.25, 0.5, 1.0, 2.0, 4.0}) {
        if (2.0 * e > maxErrorVoxels) break; // coarser than any level this slab may draw
        OpenMesh::Decimater::DecimaterT<TriMesh> dec(tm);
        OpenMesh::Decimater::ModQuadricT<TriMesh>::Handle quadric;
        ModHeightFieldT<TriMesh>::Handle heightField;
        dec.add(quadric);
        dec.add(heightField);
        dec.module(quadric).set_max_err(e * e); // the quadric sums squared plane distances
        dec.initialize();
        const std::size_t removed = dec.decimate();
        if (removed == 0) continue; // nothing more to simplify at this bound
        levels.push_back(snapshot(tm, base, original, 2.0 * e));
        tm.garbage_collection(); // the next decimater must not see deleted elements
    }
    return levels;
}

} // namespace vdbslab::render_detail
