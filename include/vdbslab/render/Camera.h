// vdbslab: the pinhole / orthographic camera shared by the reference ray caster and the slab
// renderer (so both produce pixel-identical rays for the same view).
//
// Conventions (pbrt-v4 style, world = RAS millimetres): the camera looks along `direction` with
// `up` projected to be orthogonal to it; image x grows to the right, image y grows downwards (row
// 0 is the top row); pixel (x, y) is sampled at its centre (x + 0.5, y + 0.5). Perspective rays
// start at the eye and are clipped to begin on the near plane (`nearMm` along the view axis);
// orthographic rays are parallel to `direction` and start on the near plane through a
// `orthoHeightMm` tall window centred on the eye.
#pragma once

#include <vdbslab/util/Error.h>

#include <openvdb/math/Vec3.h>

#include <cmath>
#include <string>

namespace vdbslab {

/// A ray in world space: origin, unit direction and the parametric interval [tMin, tMax]
/// (t in millimetres since the direction is a unit vector).
struct CameraRay
{
    openvdb::math::Vec3d origin;
    openvdb::math::Vec3d direction;
    double tMin = 0.0;
    double tMax = INFINITY;
    /// Origin of the ray's sample lattice (t_k = tLattice + k * step); NaN: tMin. Lets a caller
    /// clip a ray to a box without moving its samples (the slab renderer's slab images).
    double tLattice = NAN;
};

struct Camera
{
    openvdb::math::Vec3d eye{0.0, 0.0, 0.0};
    openvdb::math::Vec3d direction{0.0, 0.0, -1.0}; ///< need not be unit length
    openvdb::math::Vec3d up{0.0, 1.0, 0.0};         ///< need not be orthogonal to direction
    double fovYDegrees = 60.0;                      ///< vertical field of view (perspective)
    int width = 512;
    int height = 512;
    double nearMm = 0.0; ///< rays start on this plane
    bool orthographic = false;
    double orthoHeightMm = 100.0; ///< window height (orthographic)

    /// A camera at `eye` looking at `target`.
    static Camera lookAt(const openvdb::math::Vec3d& eye, const openvdb::math::Vec3d& target,
                         const openvdb::math::Vec3d& up, double fovYDegrees, int width, int height)
    {
        Camera c;
        c.eye = eye;
        c.direction = target - eye;
        c.up = up;
        c.fovYDegrees = fovYDegrees;
        c.width = width;
        c.height = height;
        return c;
    }

    /// Throws Error (naming the field) on a camera that cannot produce finite rays.
    void validate() const;

    /// Orthonormal basis: forward (unit direction), right, trueUp (image up).
    void basis(openvdb::math::Vec3d& forward, openvdb::math::Vec3d& right,
               openvdb::math::Vec3d& trueUp) const;

    /// The ray through the image point (px, py) in pixels (pixel centres at +0.5).
    /// Call validate() once first; this does no checking.
    CameraRay generateRay(double px, double py) const;

    /// The pixel-centre ray of pixel (x, y).
    CameraRay pixelRay(int x, int y) const { return generateRay(x + 0.5, y + 0.5); }
};

/// A precomputed camera frame for generating many rays quickly (the renderers' inner loop).
class RayGenerator
{
public:
    explicit RayGenerator(const Camera& camera);
    CameraRay generate(double px, double py) const;
    /// The rays at (px0 + i, py), i < n, into out[0..n): generate()'s rays, bit for bit, with
    /// their arithmetic done for several at a time (the ray caster's set-up of a packet).
    void generateRow(double px0, double py, int n, CameraRay* out) const;

private:
    Camera mCamera;
    openvdb::math::Vec3d mForward, mRight, mUp;
    double mHalfW = 0.0, mHalfH = 0.0; ///< half window size: tan-space (perspective) or mm (ortho)
};

inline CameraRay Camera::generateRay(double px, double py) const
{
    return RayGenerator(*this).generate(px, py);
}

/// `up`, unless it lies within 2.6 degrees of `direction` (|cos| > 0.999, where the image's
/// roll would swing with every wobble of the view), then the world axis most perpendicular to
/// `direction`: looking straight along the default up (+z, superior) is an ordinary axial view.
openvdb::math::Vec3d perpendicularUp(const openvdb::math::Vec3d& direction, const openvdb::math::Vec3d& up);

/// True when perpendicularUp would replace `up`.
bool upIsParallel(const openvdb::math::Vec3d& direction, const openvdb::math::Vec3d& up);

} // namespace vdbslab
