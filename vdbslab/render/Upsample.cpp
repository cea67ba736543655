// Coarse ray grids, upsampling and adaptive refinement (Upsample.h).
#include "render/Upsample.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace vdbslab::render_detail {

namespace {

/// The bilinear footprint of full-resolution coordinate i on a coarse axis: cells c0, c1 and the
/// weight of c1 (the mapping upsample() and the refinement share).
struct Footprint
{
    int c0, c1;
    float w;
};

Footprint footprint(int i, double scale, int coarse)
{
    const double f = std::clamp((i + 0.5) * scale - 0.5, 0.0, double(coarse - 1));
    const int c0 = int(f);
    return {c0, std::min(c0 + 1, coarse - 1), float(f - c0)};
}

class FunctionRays final : public ReferenceRenderer::RaySource
{
public:
    FunctionRays(const ImageRayFn& fn, double pitchX, double pitchY)
        : mFn(fn), mPitchX(pitchX), mPitchY(pitchY)
    {
    }
    CameraRay ray(int x, int y) const override { return mFn((x + 0.5) * mPitchX, (y + 0.5) * mPitchY); }

private:
    const ImageRayFn& mFn;
    double mPitchX, mPitchY;
};

/// The refinement pass: listed pixel k of the frame is ray (k % kListWidth, k / kListWidth); the
/// positions past the list's end get empty rays.
constexpr int kListWidth = 1024;

class ListedPixelRays final : public ReferenceRenderer::RaySource
{
public:
    ListedPixelRays(const ImageRayFn& fn, const std::vector<int>& pixels, int width)
        : mFn(fn), mPixels(pixels), mWidth(width)
    {
    }
    CameraRay ray(int x, int y) const override
    {
        const std::size_t k = std::size_t(y) * kListWidth + x;
        if (k >= mPixels.size()) {
            CameraRay none = mFn(0.5, 0.5);
            none.tMax = none.tMin;
            return none;
        }
        const int p = mPixels[k];
        return mFn(p % mWidth + 0.5, p / mWidth + 0.5);
    }

private:
    const ImageRayFn& mFn;
    const std::vector<int>& mPixels;
    int mWidth;
};

void addStats(ReferenceRenderStats& to, const ReferenceRenderStats& s)
{
    to.rays += s.rays, to.samples += s.samples, to.shadedSamples += s.shadedSamples;
    to.terminatedRays += s.terminatedRays, to.leaps += s.leaps, to.cellTests += s.cellTests;
}

} // namespace

Image upsample(const Image& low, int width, int height, bool threaded)
{
    Image out(width, height);
    const double sx = double(low.width) / width, sy = double(low.height) / height;
    auto row = [&](int y) {
        const Footprint fy = footprint(y, sy, low.height);
        const int yn = std::min(int((y + 0.5) * sy), low.height - 1);
        for (int x = 0; x < width; ++x) {
            const Footprint fx = footprint(x, sx, low.width);
            const float wx = fx.w, wy = fy.w;
            const float *a = low.pixel(fx.c0, fy.c0), *b = low.pixel(fx.c1, fy.c0),
                        *c = low.pixel(fx.c0, fy.c1), *d = low.pixel(fx.c1, fy.c1);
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

Image renderPitched(const ReferenceRenderer& caster, int width, int height, int pitch,
                    const ImageRayFn& rayAt, const ReferenceRenderOptions& options,
                    ReferenceRenderStats* stats)
{
    const float threshold = options.refineThreshold;
    if (!(threshold >= 0.0f && threshold <= 1.0f))
        throw Error("reference renderer: refine threshold must be in [0, 1]");
    if (pitch <= 1) return caster.renderRays(width, height, FunctionRays(rayAt, 1.0, 1.0), options, stats);
    const int w = coarseSize(width, pitch), h = coarseSize(height, pitch);
    ReferenceRenderStats coarseStats;
    const Image low = caster.renderRays(w, h, FunctionRays(rayAt, double(width) / w, double(height) / h),
                                        options, &coarseStats);
    Image out = upsample(low, width, height, options.threaded);
    if (stats) *stats = coarseStats;
    if (!(threshold > 0.0f)) return out;

    // Bilinear interpolation is exact where the image is linear between coarse samples; its error
    // grows with the curvature. A coarse sample is suspect where a second difference along x or
    // y (any channel) exceeds the threshold, i.e. the image bends there (a fold's edge, a
    // silhouette); a cell is refined when a corner is suspect or its corners disagree on a hit.
    auto at = [&](int c, int r) { return low.pixel(std::clamp(c, 0, w - 1), std::clamp(r, 0, h - 1)); };
    std::vector<char> suspect(std::size_t(w) * h, 0);
    for (int r = 0; r < h; ++r)
        for (int c = 0; c < w; ++c) {
            const float *p = at(c, r), *xm = at(c - 1, r), *xp = at(c + 1, r), *ym = at(c, r - 1),
                        *yp = at(c, r + 1);
            bool bends = false;
            for (int k = 0; k < 4 && !bends; ++k)
                bends = std::abs(xm[k] - 2.0f * p[k] + xp[k]) > threshold ||
                        std::abs(ym[k] - 2.0f * p[k] + yp[k]) > threshold;
            suspect[std::size_t(r) * w + c] = bends;
        }
    std::vector<char> cellDiffers(std::size_t(w) * h, 0);
    for (int r = 0; r < h; ++r)
        for (int c = 0; c < w; ++c) {
            const int c1 = std::min(c + 1, w - 1), r1 = std::min(r + 1, h - 1);
            int hits = 0;
            bool anySuspect = false;
            for (const auto& [cc, rr] :
                 {std::pair{c, r}, std::pair{c1, r}, std::pair{c, r1}, std::pair{c1, r1}}) {
                hits += low.depth[low.index(cc, rr)] != Image::kNoHit ? 1 : 0;
                anySuspect = anySuspect || suspect[std::size_t(rr) * w + cc];
            }
            cellDiffers[std::size_t(r) * w + c] = anySuspect || (hits != 0 && hits != 4);
        }
    const double sx = double(w) / width, sy = double(h) / height;
    std::vector<int> colCell(std::size_t(width), 0);
    for (int x = 0; x < width; ++x) colCell[std::size_t(x)] = footprint(x, sx, w).c0;
    std::vector<int> pixels;
    for (int y = 0; y < height; ++y) {
        const char* row = cellDiffers.data() + std::size_t(footprint(y, sy, h).c0) * w;
        for (int x = 0; x < width; ++x)
            if (row[colCell[std::size_t(x)]]) pixels.push_back(y * width + x);
    }
    if (pixels.empty()) return out;
    const int listW = std::min(int(pixels.size()), kListWidth);
    const int listH = int((pixels.size() + kListWidth - 1) / kListWidth);
    ReferenceRenderStats refineStats;
    const Image exact =
        caster.renderRays(listW, listH, ListedPixelRays(rayAt, pixels, width), options, &refineStats);
    for (std::size_t k = 0; k < pixels.size(); ++k) {
        const std::size_t p = std::size_t(pixels[k]);
        std::copy_n(exact.rgba.data() + 4 * k, 4, out.rgba.data() + 4 * p);
        out.depth[p] = exact.depth[k];
    }
    refineStats.rays -= std::uint64_t(listW) * listH - pixels.size(); // the empty padding rays
    if (stats) addStats(*stats, refineStats);
    return out;
}

} // namespace vdbslab::render_detail
