// Coarse ray grids: one ray per pitch x pitch pixels, bilinear upsampling and adaptive refinement
// (the reference renderer's ReferenceRenderOptions::pixelPitch / refineThreshold and the slab
// renderer's exact layers). Refinement follows Levoy, "Volume rendering by adaptive refinement",
// The Visual Computer 6(1), 1990: where the coarse samples around a pixel disagree, cast it.
#pragma once

#include <vdbslab/render/ReferenceRenderer.h>

#include <cstdint>
#include <functional>
#include <vector>

namespace vdbslab::render_detail {

/// `low` resampled to width x height over the same image rectangle: premultiplied RGBA bilinear
/// (clamped at the border), depth from the nearest low-resolution pixel (depths of different
/// surfaces must not be averaged).
Image upsample(const Image& low, int width, int height, bool threaded);

/// Size of the coarse grid with one ray per pitch x pitch pixels (rounded up).
inline int coarseSize(int size, int pitch)
{
    return (size + pitch - 1) / pitch;
}

/// The ray through image point (px, py) in pixel units (pixel (x, y) has its centre at
/// (x + 0.5, y + 0.5)); called from several threads at once.
using ImageRayFn = std::function<CameraRay(double px, double py)>;

/// The rays of the listed points of a grid gridWidth points wide (index y * gridWidth + x; point
/// (x, y) at image position ((x + 0.5) pitchX, (y + 0.5) pitchY)) cast as one batch: listed point k
/// is pixel k of the result's rgba and depth (row by row; the padding past the list's end is empty
/// and not counted in `stats`, to which the batch's counts are added). Empty list: an empty image.
Image castListedPoints(const ReferenceRenderer& caster, const ImageRayFn& rayAt,
                       const std::vector<std::int64_t>& points, int gridWidth, double pitchX, double pitchY,
                       const ReferenceRenderOptions& options, ReferenceRenderStats* stats = nullptr);

/// A width x height frame of `caster` from the rays of `rayAt`: one ray per pitch x pitch pixels
/// (coarseSize of each side, on the same image rectangle), upsampled. With
/// `options.refineThreshold` > 0 the pitch is halved level by level down to 1, each level the
/// previous one interpolated and then cast where the previous grid bends (a second difference
/// above the threshold in some premultiplied RGBA channel) or its samples disagree on hitting
/// anything; pixels cast at the last level get the same bits as a pitch-1 frame. Pitch 1 casts
/// every pixel.
/// Deterministic (independent of threads); `stats` sums both passes.
Image renderPitched(const ReferenceRenderer& caster, int width, int height, int pitch,
                    const ImageRayFn& rayAt, const ReferenceRenderOptions& options,
                    ReferenceRenderStats* stats = nullptr);

/// renderPitched()'s frame of `frame`'s size composited in front of `frame`: frame = cast + (1 -
/// cast alpha) * frame (premultiplied), and the cast's depth where it hit anything. Without
/// refinement a coarse grid is upsampled straight into `frame`, with upsample()'s values (no
/// full-size image is made: what it costs is then its rays). `stats` as renderPitched's.
void renderPitchedOver(const ReferenceRenderer& caster, int pitch, const ImageRayFn& rayAt,
                       const ReferenceRenderOptions& options, Image& frame,
                       ReferenceRenderStats* stats = nullptr);

} // namespace vdbslab::render_detail
