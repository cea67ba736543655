// Bilinear upsampling of a coarse frame: the reference renderer's and the slab renderer's exact
// layers' coarse ray grids (ReferenceRenderOptions::pixelPitch, SlabRenderOptions::exactPixelPitch).
#pragma once

#include <vdbslab/render/Image.h>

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

} // namespace vdbslab::render_detail
