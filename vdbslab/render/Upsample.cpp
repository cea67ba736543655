// Bilinear upsampling of coarse frames (Upsample.h).
#include "render/Upsample.h"

#include <tbb/parallel_for.h>

#include <algorithm>

namespace vdbslab::render_detail {

Image upsample(const Image& low, int width, int height, bool threaded)
{
    Image out(width, height);
    const double sx = double(low.width) / width, sy = double(low.height) / height;
    auto row = [&](int y) {
        const double fy = std::clamp((y + 0.5) * sy - 0.5, 0.0, double(low.height - 1));
        const int y0 = int(fy), y1 = std::min(y0 + 1, low.height - 1);
        const float wy = float(fy - y0);
        const int yn = std::min(int((y + 0.5) * sy), low.height - 1);
        for (int x = 0; x < width; ++x) {
            const double fx = std::clamp((x + 0.5) * sx - 0.5, 0.0, double(low.width - 1));
            const int x0 = int(fx), x1 = std::min(x0 + 1, low.width - 1);
            const float wx = float(fx - x0);
            const float *a = low.pixel(x0, y0), *b = low.pixel(x1, y0), *c = low.pixel(x0, y1),
                        *d = low.pixel(x1, y1);
            float* o = out.pixel(x, y);
            for (int k = 0; k < 4; ++k)
                o[k] = (1.0f - wy) * ((1.0f - wx) * a[k] + wx * b[k]) + wy * ((1.0f - wx) * c[k] + wx * d[k]);
            out.depth[out.index(x, y)] =
                low.depth[low.index(std::min(int((x + 0.5) * sx), low.width - 1), yn)];
        }
    };
    if (threaded)
        tbb::parallel_for(0, height, row);
    else
        for (int y = 0; y < height; ++y) row(y);
    return out;
}

} // namespace vdbslab::render_detail
