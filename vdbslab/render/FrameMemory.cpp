// The frame counts of FrameMemory.h: measured slopes, see the header.
#include <vdbslab/render/FrameMemory.h>

#include <vdbslab/util/Error.h>

#include <algorithm>
#include <sstream>

namespace vdbslab {

namespace {
constexpr std::uint64_t kFrameBytesPerPixel = 20; ///< an Image: RGBA and depth floats

std::uint64_t assetGridBytes(const Asset& asset)
{
    std::uint64_t bytes = 0;
    if (asset.density) bytes += asset.density->memUsage();
    if (asset.lumen) bytes += asset.lumen->memUsage();
    return bytes;
}

/// The renderer's own, one more frame held or written, 2 to spare, an EXR's extra channels.
std::uint64_t withCaller(std::uint64_t own, bool exr)
{
    return own + kFrameBytesPerPixel + 2 + (exr ? 4 : 0);
}

/// The near field's frame, or cast coarser its coarse grid alone (rounded up), which is upsampled
/// straight into the slab frame.
std::uint64_t nearFieldBytesPerPixel(const SlabRenderOptions& o)
{
    if (!o.castsNearField()) return 0;
    const std::uint64_t p2 = std::uint64_t(o.nearFieldPixelPitch) * std::uint64_t(o.nearFieldPixelPitch);
    return (kFrameBytesPerPixel + p2 - 1) / p2;
}

} // namespace

std::uint64_t referenceRenderBytesPerPixel()
{
    return kFrameBytesPerPixel;
}

std::uint64_t slabRenderBytesPerPixel(const SlabRenderOptions& o)
{
    // 4 to spare: the hole fill's and the deferred lighting's scratch vary with the view.
    return 2 * kFrameBytesPerPixel + 4 + (o.exactLayers > 0 ? kFrameBytesPerPixel : 0) +
           (o.switchFadeFrames > 0 ? 6 : 0) + nearFieldBytesPerPixel(o);
}

FrameCost referenceFrameCost(bool exr)
{
    return {"reference", withCaller(referenceRenderBytesPerPixel(), exr)};
}

FrameCost slabFrameCost(const SlabRenderOptions& options, bool exr)
{
    return {"slab", withCaller(slabRenderBytesPerPixel(options), exr)};
}

std::uint64_t frameBytes(const FrameCost& cost, int width, int height, const Asset& asset)
{
    // 65536^2 pixels at under a kilobyte each stay far inside 64 bits.
    return std::uint64_t(std::max(width, 0)) * std::uint64_t(std::max(height, 0)) * cost.bytesPerPixel +
           assetGridBytes(asset) + kProcessBytes;
}

void checkFrameMemory(const FrameCost& cost, int width, int height, const Asset& asset,
                      std::uint64_t budgetBytes, const std::string& hint)
{
    const std::uint64_t bytes = frameBytes(cost, width, height, asset);
    if (bytes <= budgetBytes) return;
    const double gib = 1024.0 * 1024.0 * 1024.0;
    std::ostringstream s;
    s.precision(4);
    s << "a " << width << "x" << height << " frame of the " << cost.renderer << " renderer needs "
      << double(bytes) / gib << " GiB (" << cost.bytesPerPixel
      << " bytes a pixel, and the asset and the process "
      << double(assetGridBytes(asset) + kProcessBytes) / gib << " GiB), more than the memory budget of "
      << double(budgetBytes) / gib << " GiB (" << hint << ")";
    throw ResourceError(s.str());
}

} // namespace vdbslab
