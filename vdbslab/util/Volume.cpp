#include <vdbslab/Volume.h>
#include <vdbslab/util/Error.h>

#include <cmath>
#include <sstream>

namespace vdbslab {

openvdb::Vec3d CtVolume::spacing() const
{
    return {indexToWorld.row(0).getVec3().length(), indexToWorld.row(1).getVec3().length(),
            indexToWorld.row(2).getVec3().length()};
}

openvdb::math::Transform::Ptr CtVolume::transform() const
{
    return openvdb::math::Transform::createLinearTransform(indexToWorld);
}

openvdb::math::Mat4d makeIndexToWorld(const openvdb::Vec3d& spacing, const openvdb::Vec3d& origin,
                                      const openvdb::Vec3d& dirI, const openvdb::Vec3d& dirJ,
                                      const openvdb::Vec3d& dirK)
{
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    const openvdb::Vec3d rows[3] = {dirI * spacing[0], dirJ * spacing[1], dirK * spacing[2]};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) m(r, c) = rows[r][c];
    for (int c = 0; c < 3; ++c) m(3, c) = origin[c];
    return m;
}

void validateVolume(const CtVolume& volume, const std::string& path)
{
    const openvdb::Coord& d = volume.dims;
    if (d.x() <= 0 || d.y() <= 0 || d.z() <= 0) {
        std::ostringstream s;
        s << "invalid dimensions " << d.x() << "x" << d.y() << "x" << d.z();
        throw InputError(path, s.str());
    }
    if (volume.hu.size() != volume.voxelCount())
        throw InputError(path, "voxel data size does not match dimensions");
    const openvdb::Vec3d sp = volume.spacing();
    for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(sp[a]) || !(sp[a] > 1e-6) || sp[a] > 1e4) {
            std::ostringstream s;
            s << "invalid voxel spacing " << sp[0] << " x " << sp[1] << " x " << sp[2] << " mm";
            throw InputError(path, s.str());
        }
    }
    for (int c = 0; c < 3; ++c)
        if (!std::isfinite(volume.indexToWorld(3, c))) throw InputError(path, "non-finite volume origin");
    const double det = volume.indexToWorld.getMat3().det();
    if (!std::isfinite(det) || std::abs(det) < 1e-12 * sp[0] * sp[1] * sp[2])
        throw InputError(path, "degenerate voxel-to-world transform (axes not independent)");
    std::size_t bad = 0;
    for (float v : volume.hu) bad += !std::isfinite(v);
    if (bad) throw InputError(path, std::to_string(bad) + " voxel values are NaN or infinite");
}

} // namespace vdbslab
