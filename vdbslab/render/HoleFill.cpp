// vdbslab: the slab renderer's holes, ray cast exactly (see HoleFill.h).
#include "render/HoleFill.h"

#include "render/Upsample.h"

#include <vdbslab/util/Error.h>

#include <algorithm>
#include <cstdint>
#include <vector>

namespace vdbslab::render_detail {

std::size_t fillHoles(const ReferenceRenderer& caster, const Camera& camera,
                      const ReferenceRenderOptions& options, float alpha, Image& frame, Image* second)
{
    if (!(alpha > 0.0f)) return 0;
    for (const Image* f : {static_cast<const Image*>(&frame), static_cast<const Image*>(second)})
        if (f && (f->width != camera.width || f->height != camera.height))
            throw Error("hole fill: the frame is not the camera's size");
    std::vector<std::int64_t> holes;
    const std::size_t n = std::size_t(frame.width) * std::size_t(frame.height);
    for (std::size_t i = 0; i < n; ++i)
        if (frame.rgba[4 * i + 3] < alpha || (second && second->rgba[4 * i + 3] < alpha))
            holes.push_back(std::int64_t(i));
    if (holes.empty()) return 0;
    const RayGenerator gen(camera);
    const ImageRayFn rayAt = [&gen](double px, double py) { return gen.generate(px, py); };
    // A ray's colour does not depend on the other rays of its list (beams only skip air), so a
    // pixel shared by both frames gets the value two separate casts would give it.
    const Image cast = castListedPoints(caster, rayAt, holes, frame.width, 1.0, 1.0, options);
    for (Image* f : {&frame, second}) {
        if (!f) continue;
        for (std::size_t k = 0; k < holes.size(); ++k) {
            const std::size_t p = std::size_t(holes[k]);
            float* dst = f->rgba.data() + 4 * p;
            if (!(dst[3] < alpha)) continue; // the other frame's hole
            std::copy(cast.rgba.data() + 4 * k, cast.rgba.data() + 4 * k + 4, dst);
            f->depth[p] = cast.depth[k];
        }
    }
    return holes.size();
}

} // namespace vdbslab::render_detail
