// vdbslab: pinhole and orthographic ray generation (pbrt-v4 "PerspectiveCamera" /
// "OrthographicCamera", reduced to a look-at frame; see include/vdbslab/render/Camera.h).
#include <vdbslab/render/Camera.h>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace vdbslab {

namespace {

bool finite3(const openvdb::math::Vec3d& v)
{
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

[[noreturn]] void fail(const std::string& what)
{
    throw Error("camera: " + what);
}

} // namespace

bool upIsParallel(const openvdb::math::Vec3d& direction, const openvdb::math::Vec3d& up)
{
    return std::abs(direction.unitSafe().dot(up.unitSafe())) > 0.999;
}

openvdb::math::Vec3d perpendicularUp(const openvdb::math::Vec3d& direction, const openvdb::math::Vec3d& up)
{
    if (!upIsParallel(direction, up)) return up;
    const openvdb::math::Vec3d d = direction.unitSafe();
    const int axis = std::abs(d.x()) < std::abs(d.y()) ? (std::abs(d.x()) < std::abs(d.z()) ? 0 : 2)
                                                       : (std::abs(d.y()) < std::abs(d.z()) ? 1 : 2);
    return openvdb::math::Vec3d(axis == 0, axis == 1, axis == 2);
}

void Camera::validate() const
{
    if (!finite3(eye)) fail("eye is not finite");
    if (!finite3(direction) || direction.length() < 1e-12) fail("direction is zero or not finite");
    if (!finite3(up) || up.length() < 1e-12) fail("up is zero or not finite");
    const double c = std::abs(direction.unitSafe().dot(up.unitSafe()));
    if (c > 1.0 - 1e-9) fail("up is parallel to the view direction");
    if (width <= 0 || height <= 0 || width > 65536 || height > 65536) {
        std::ostringstream s;
        s << "image size " << width << "x" << height << " is not in 1..65536";
        fail(s.str());
    }
    if (!std::isfinite(nearMm) || nearMm < 0.0) fail("near plane must be finite and >= 0");
    if (orthographic) {
        if (!std::isfinite(orthoHeightMm) || orthoHeightMm <= 0.0) fail("ortho height must be > 0");
    } else if (!std::isfinite(fovYDegrees) || fovYDegrees <= 0.0 || fovYDegrees >= 179.0) {
        fail("vertical field of view must be in (0, 179) degrees");
    }
}

void Camera::basis(openvdb::math::Vec3d& forward, openvdb::math::Vec3d& right,
                   openvdb::math::Vec3d& trueUp) const
{
    forward = direction.unitSafe();
    // Right-handed frame: right = forward x up, so that with forward = -z and up = +y the
    // image x axis is +x (the OpenGL look-at convention).
    right = forward.cross(up).unitSafe();
    trueUp = right.cross(forward).unitSafe();
}

RayGenerator::RayGenerator(const Camera& camera) : mCamera(camera)
{
    camera.basis(mForward, mRight, mUp);
    const double aspect = double(camera.width) / double(camera.height);
    if (camera.orthographic) {
        mHalfH = 0.5 * camera.orthoHeightMm;
    } else {
        mHalfH = std::tan(0.5 * camera.fovYDegrees * M_PI / 180.0);
    }
    mHalfW = mHalfH * aspect;
}

CameraRay RayGenerator::generate(double px, double py) const
{
    // Image plane coordinates in [-1, 1] (x right, y up), scaled to the window.
    const double sx = (2.0 * px / mCamera.width - 1.0) * mHalfW;
    const double sy = (1.0 - 2.0 * py / mCamera.height) * mHalfH;
    CameraRay ray;
    if (mCamera.orthographic) {
        ray.origin = mCamera.eye + sx * mRight + sy * mUp;
        ray.direction = mForward;
        ray.tMin = mCamera.nearMm;
    } else {
        ray.origin = mCamera.eye;
        const openvdb::math::Vec3d d = mForward + sx * mRight + sy * mUp;
        const double len = d.length();
        ray.direction = d / len;
        // The near plane is perpendicular to the view axis: along this ray it is reached at
        // near / cos(angle to the axis) = near * len (since forward . d = 1).
        ray.tMin = mCamera.nearMm * len;
    }
    return ray;
}

void RayGenerator::generateRow(double px0, double py, int n, CameraRay* out) const
{
    // generate()'s operations in its order (Vec3d sums left to right, length as openvdb's), on
    // arrays the compiler vectorizes: the same bits.
    const double sy = (1.0 - 2.0 * py / mCamera.height) * mHalfH;
    constexpr int kChunk = 16;
    for (int i0 = 0; i0 < n; i0 += kChunk) {
        const int m = std::min(kChunk, n - i0);
        alignas(16) double sx[kChunk], v[3][kChunk], len[kChunk];
        for (int i = 0; i < m; ++i) sx[i] = (2.0 * (px0 + double(i0 + i)) / mCamera.width - 1.0) * mHalfW;
        const openvdb::math::Vec3d& base = mCamera.orthographic ? mCamera.eye : mForward;
        for (int a = 0; a < 3; ++a)
            for (int i = 0; i < m; ++i) v[a][i] = (base[a] + sx[i] * mRight[a]) + sy * mUp[a];
        CameraRay* r = out + i0;
        if (mCamera.orthographic) {
            for (int i = 0; i < m; ++i) {
                r[i] = CameraRay{};
                r[i].origin = openvdb::math::Vec3d(v[0][i], v[1][i], v[2][i]);
                r[i].direction = mForward;
                r[i].tMin = mCamera.nearMm;
            }
            continue;
        }
        for (int i = 0; i < m; ++i)
            len[i] = std::sqrt(v[0][i] * v[0][i] + v[1][i] * v[1][i] + v[2][i] * v[2][i]);
        for (int a = 0; a < 3; ++a)
            for (int i = 0; i < m; ++i) v[a][i] /= len[i];
        for (int i = 0; i < m; ++i) {
            r[i] = CameraRay{};
            r[i].origin = mCamera.eye;
            r[i].direction = openvdb::math::Vec3d(v[0][i], v[1][i], v[2][i]);
            r[i].tMin = mCamera.nearMm * len[i];
        }
    }
}

} // namespace vdbslab
