// Coarse ray grids, upsampling and adaptive refinement (Upsample.h).
#include "render/Upsample.h"

#include "util/ParallelFor.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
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

/// Listed point k of a grid (index y * gridWidth + x, pitches pitchX, pitchY) is ray
/// (k % listWidth, k / listWidth); positions past the list's end get empty rays.
class ListedPointRays final : public ReferenceRenderer::RaySource
{
public:
    ListedPointRays(const ImageRayFn& fn, const std::vector<std::int64_t>& points, int gridWidth,
                    double pitchX, double pitchY, int listWidth)
        : mFn(fn), mPoints(points), mGridWidth(gridWidth), mListWidth(listWidth), mPitchX(pitchX),
          mPitchY(pitchY)
    {
    }
    CameraRay ray(int x, int y) const override
    {
        const std::size_t k = std::size_t(y) * std::size_t(mListWidth) + std::size_t(x);
        if (k >= mPoints.size()) {
            CameraRay none = mFn(0.5, 0.5);
            none.tMax = none.tMin;
            return none;
        }
        const std::int64_t p = mPoints[k];
        return mFn((double(p % mGridWidth) + 0.5) * mPitchX, (double(p / mGridWidth) + 0.5) * mPitchY);
    }

private:
    const ImageRayFn& mFn;
    const std::vector<std::int64_t>& mPoints; ///< y * gridWidth + x (65536^2 exceeds int)
    int mGridWidth, mListWidth;
    double mPitchX, mPitchY;
};

/// Cells (c, c + 1) x (r, r + 1) of `g` to refine. Bilinear interpolation is exact where the
/// image is linear between samples and its error grows with the curvature, so a sample is
/// suspect where a second difference along x or y (any channel) exceeds the threshold: the
/// image bends there (a fold's edge, a silhouette). A cell is refined when a corner is suspect
/// or its corners disagree on hitting anything.
std::vector<char> cellsToRefine(const Image& g, float threshold)
{
    const int w = g.width, h = g.height;
    auto at = [&](int c, int r) { return g.pixel(std::clamp(c, 0, w - 1), std::clamp(r, 0, h - 1)); };
    std::vector<char> suspect(std::size_t(w) * h, 0);
    for (int r = 0; r < h; ++r)
        for (int c = 0; c < w; ++c) {
            const float *p = at(c, r), *xm = at(c - 1, r), *xp = at(c + 1, r), *ym = at(c, r - 1),
                        *yp = at(c, r + 1);
            bool bends = false;
            for (int k = 0; k < 4 && !bends; ++k)
                bends = std::abs(xm[k] - 2.0f * p[k] + xp[k]) > threshold ||
                        std::abs(ym[k] - 2.0f * p[k] + yp[k]) > threshold;
            suspect[g.index(c, r)] = bends;
        }
    std::vector<char> refine(std::size_t(w) * h, 0);
    for (int r = 0; r < h; ++r)
        for (int c = 0; c < w; ++c) {
            const int c1 = std::min(c + 1, w - 1), r1 = std::min(r + 1, h - 1);
            int hits = 0;
            bool anySuspect = false;
            for (const std::size_t i : {g.index(c, r), g.index(c1, r), g.index(c, r1), g.index(c1, r1)}) {
                hits += g.depth[i] != Image::kNoHit ? 1 : 0;
                anySuspect = anySuspect || suspect[i];
            }
            refine[g.index(c, r)] = anySuspect || (hits != 0 && hits != 4);
        }
    return refine;
}

} // namespace

namespace {

/// Calls store(x, y, rgba, depth) with every pixel of `low` resampled to width x height over the
/// same image rectangle (upsample()'s values), rows in parallel where `threaded`.
template <class Store>
void forEachUpsampled(const Image& low, int width, int height, bool threaded, const Store& store)
{
    const double sx = double(low.width) / width, sy = double(low.height) / height;
    std::vector<Footprint> columns(std::size_t(width), Footprint{0, 0, 0.0f});
    std::vector<int> nearestColumn(std::size_t(width), 0);
    for (int x = 0; x < width; ++x) {
        columns[std::size_t(x)] = footprint(x, sx, low.width);
        nearestColumn[std::size_t(x)] = std::min(int((x + 0.5) * sx), low.width - 1);
    }
    auto row = [&](int y) {
        const Footprint fy = footprint(y, sy, low.height);
        const int yn = std::min(int((y + 0.5) * sy), low.height - 1);
        for (int x = 0; x < width; ++x) {
            const Footprint& fx = columns[std::size_t(x)];
            const float wx = fx.w, wy = fy.w;
            const float *a = low.pixel(fx.c0, fy.c0), *b = low.pixel(fx.c1, fy.c0),
                        *c = low.pixel(fx.c0, fy.c1), *d = low.pixel(fx.c1, fy.c1);
            float o[4];
            for (int k = 0; k < 4; ++k)
                o[k] = (1.0f - wy) * ((1.0f - wx) * a[k] + wx * b[k]) + wy * ((1.0f - wx) * c[k] + wx * d[k]);
            store(x, y, o, low.depth[low.index(nearestColumn[std::size_t(x)], yn)]);
        }
    };
    util_detail::forEachIndex(threaded, std::size_t(height), [&](std::size_t y) { row(int(y)); });
}

/// Premultiplied `src` (at depth srcDepth) in front of `dst`: the over operator; dst takes the
/// source's depth where the source hit anything.
inline void over(const float* src, float srcDepth, float* dst, float& dstDepth)
{
    const float behind = 1.0f - src[3];
    for (int k = 0; k < 4; ++k) dst[k] = src[k] + behind * dst[k];
    if (srcDepth != Image::kNoHit) dstDepth = srcDepth;
}

} // namespace

Image upsample(const Image& low, int width, int height, bool threaded)
{
    Image out(width, height);
    forEachUpsampled(low, width, height, threaded, [&out](int x, int y, const float* rgba, float depth) {
        std::copy_n(rgba, 4, out.pixel(x, y));
        out.depth[out.index(x, y)] = depth;
    });
    return out;
}

void renderPitchedOver(const ReferenceRenderer& caster, int pitch, const ImageRayFn& rayAt,
                       const ReferenceRenderOptions& options, Image& frame, ReferenceRenderStats* stats)
{
    const int width = frame.width, height = frame.height;
    if (pitch > 1 && !(options.refineThreshold > 0.0f)) {
        // The coarse grid straight into the frame: no full-size image to allocate and fill.
        const int w = coarseSize(width, pitch), h = coarseSize(height, pitch);
        const Image grid = caster.renderRays(w, h, FunctionRays(rayAt, double(width) / w, double(height) / h),
                                             options, stats);
        forEachUpsampled(grid, width, height, options.threaded,
                         [&frame](int x, int y, const float* rgba, float depth) {
                             over(rgba, depth, frame.pixel(x, y), frame.depth[frame.index(x, y)]);
                         });
        return;
    }
    const Image cast = renderPitched(caster, width, height, pitch, rayAt, options, stats);
    auto row = [&](int y) {
        for (int x = 0; x < width; ++x)
            over(cast.pixel(x, y), cast.depth[cast.index(x, y)], frame.pixel(x, y),
                 frame.depth[frame.index(x, y)]);
    };
    util_detail::forEachIndex(options.threaded, std::size_t(height), [&](std::size_t y) { row(int(y)); });
}

Image castListedPoints(const ReferenceRenderer& caster, const ImageRayFn& rayAt,
                       const std::vector<std::int64_t>& points, int gridWidth, double pitchX, double pitchY,
                       const ReferenceRenderOptions& options, ReferenceRenderStats* stats)
{
    if (points.empty()) return Image();
    // Eight points a row while the list fits (renderRays takes up to 65536 rows): each 8 x 8
    // packet then holds 64 consecutive points, mostly neighbours along image rows, whose beam
    // shares the leaps through the air; wider rows beyond that.
    const std::size_t n = points.size();
    const int listW = n <= std::size_t(8) * 65536 ? 8 : 1024;
    const int listH = int((n + std::size_t(listW) - 1) / std::size_t(listW));
    ReferenceRenderStats passStats;
    Image cast = caster.renderRays(
        listW, listH, ListedPointRays(rayAt, points, gridWidth, pitchX, pitchY, listW), options, &passStats);
    passStats.rays -= std::uint64_t(listW) * std::uint64_t(listH) - n; // the empty padding rays
    if (stats) *stats += passStats;
    return cast;
}

Image renderPitched(const ReferenceRenderer& caster, int width, int height, int pitch,
                    const ImageRayFn& rayAt, const ReferenceRenderOptions& options,
                    ReferenceRenderStats* stats)
{
    const float threshold = options.refineThreshold;
    if (!(threshold >= 0.0f && threshold <= 1.0f))
        throw Error("reference renderer: refine threshold must be in [0, 1]");
    if (pitch <= 1) return caster.renderRays(width, height, FunctionRays(rayAt, 1.0, 1.0), options, stats);
    int w = coarseSize(width, pitch), h = coarseSize(height, pitch);
    ReferenceRenderStats passStats;
    Image grid = caster.renderRays(w, h, FunctionRays(rayAt, double(width) / w, double(height) / h), options,
                                   &passStats);
    if (stats) *stats = passStats;
    if (!(threshold > 0.0f)) return upsample(grid, width, height, options.threaded);

    // Levoy's refinement, level by level: the pitch halves (rounded up) down to 1; each finer
    // grid is the coarser one interpolated, then cast where the coarser grid's cells bend, so a
    // smooth region costs the coarse rays only and an edge costs rays near it at each level.
    while (pitch > 1) {
        pitch = (pitch + 1) / 2;
        const std::vector<char> refine = cellsToRefine(grid, threshold);
        const int wn = coarseSize(width, pitch), hn = coarseSize(height, pitch);
        Image finer = upsample(grid, wn, hn, options.threaded);
        const double sx = double(w) / wn, sy = double(h) / hn;
        std::vector<int> colCell(std::size_t(wn), 0);
        for (int x = 0; x < wn; ++x) colCell[std::size_t(x)] = footprint(x, sx, w).c0;
        std::vector<std::int64_t> points;
        for (int y = 0; y < hn; ++y) {
            const char* row = refine.data() + std::size_t(footprint(y, sy, h).c0) * w;
            for (int x = 0; x < wn; ++x)
                if (row[colCell[std::size_t(x)]]) points.push_back(std::int64_t(y) * wn + x);
        }
        if (!points.empty()) {
            const Image cast = castListedPoints(caster, rayAt, points, wn, double(width) / wn,
                                                double(height) / hn, options, stats);
            for (std::size_t k = 0; k < points.size(); ++k) {
                const std::size_t p = std::size_t(points[k]);
                std::copy_n(cast.rgba.data() + 4 * k, 4, finer.rgba.data() + 4 * p);
                finer.depth[p] = cast.depth[k];
            }
        }
        grid = std::move(finer);
        w = wn, h = hn;
    }
    return grid;
}

} // namespace vdbslab::render_detail
