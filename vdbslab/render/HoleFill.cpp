// vdbslab: the slab renderer's holes, ray cast exactly (see HoleFill.h).
#include "render/HoleFill.h"

#include "render/Upsample.h"

#include <vdbslab/util/Error.h>

#include <cstdint>
#include <vector>

namespace vdbslab::render_detail {

std::size_t fillHoles(const ReferenceRenderer& caster, const Camera& camera,
                      const ReferenceRenderOptions& options, float alpha, Image& frame)
{
    if (!(alpha > 0.0f)) return 0;
    if (frame.width != camera.width || frame.height != camera.height)
        throw Error("hole fill: the frame is not the camera's size");
    std::vector<std::int64_t> holes;
    const std::size_t n = std::size_t(frame.width) * std::size_t(frame.height);
    for (std::size_t i = 0; i < n; ++i)
        if (frame.rgba[4 * i + 3] < alpha) holes.push_back(std::int64_t(i));
    if (holes.empty()) return 0;
    const RayGenerator gen(camera);
    const ImageRayFn rayAt = [&gen](double px, double py) { return gen.generate(px, py); };
    const Image cast = castListedPoints(caster, rayAt, holes, frame.width, 1.0, 1.0, options);
    for (std::size_t k = 0; k < holes.size(); ++k) {
        const std::size_t p = std::size_t(holes[k]);
        float* dst = frame.rgba.data() + 4 * p;
        const float* src = cast.rgba.data() + 4 * k;
        const float rest = 1.0f - dst[3];
        for (int c = 0; c < 4; ++c) dst[c] += rest * src[c];
        if (frame.depth[p] == Image::kNoHit) frame.depth[p] = cast.depth[k];
    }
    return holes.size();
}

} // namespace vdbslab::render_detail
