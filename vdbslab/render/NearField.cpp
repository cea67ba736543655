// vdbslab: the slab renderer's exact near field (see NearField.h).
#include "render/NearField.h"

#include "render/Upsample.h"

#include <vdbslab/util/Error.h>

#include <algorithm>
#include <cmath>

namespace vdbslab::render_detail {

std::size_t castNearField(const ReferenceRenderer& caster, const Camera& camera,
                          const ReferenceRenderOptions& options, double reachMm, int pixelPitch, Image& frame)
{
    if (!(reachMm > 0.0) || !(reachMm > camera.nearMm)) return 0;
    if (frame.width != camera.width || frame.height != camera.height)
        throw Error("near field: the frame is not the camera's size");
    const RayGenerator gen(camera);
    // Cutting a ray's far end leaves its samples where the reference takes them (its lattice
    // starts at tMin), so a near ray is the first part of the reference's ray, bit for bit.
    const ImageRayFn rayAt = [&gen, reachMm](double px, double py) {
        CameraRay r = gen.generate(px, py);
        r.tMax = std::min(r.tMax, reachMm);
        return r;
    };
    ReferenceRenderStats rs;
    renderPitchedOver(caster, pixelPitch, rayAt, options, frame, &rs);
    return std::size_t(rs.rays);
}

} // namespace vdbslab::render_detail
