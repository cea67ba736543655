// The frame counts of FrameMemory.h: measured slopes, see the header.
#include <vdbslab/render/FrameMemory.h>

#include <vdbslab/util/Error.h>

#include <algorithm>
#include <sstream>

namespace vdbslab {

std::uint64_t frameBytesPerPixel(RendererKind renderer, bool exr)
{
    return (renderer == RendererKind::Slab ? 58 : 38) + (exr ? 4 : 0);
}

namespace {
std::uint64_t assetGridBytes(const Asset& asset)
{
    std::uint64_t bytes = 0;
    if (asset.density) bytes += asset.density->memUsage();
    if (asset.lumen) bytes += asset.lumen->memUsage();
    return bytes;
}
} // namespace

std::uint64_t frameBytes(RendererKind renderer, int width, int height, const Asset& asset, bool exr)
{
    // 65536^2 pixels at 62 bytes stay far inside 64 bits.
    return std::uint64_t(std::max(width, 0)) * std::uint64_t(std::max(height, 0)) *
               frameBytesPerPixel(renderer, exr) +
           assetGridBytes(asset) + kProcessBytes;
}

void checkFrameMemory(RendererKind renderer, int width, int height, const Asset& asset,
                      std::uint64_t budgetBytes, const std::string& hint, bool exr)
{
    const std::uint64_t bytes = frameBytes(renderer, width, height, asset, exr);
    if (bytes <= budgetBytes) return;
    const double gib = 1024.0 * 1024.0 * 1024.0;
    std::ostringstream s;
    s.precision(4);
    s << "a " << width << "x" << height << " frame of the "
      << (renderer == RendererKind::Slab ? "slab" : "reference") << " renderer needs " << double(bytes) / gib
      << " GiB (" << frameBytesPerPixel(renderer, exr) << " bytes a pixel, and the asset and the process "
      << double(assetGridBytes(asset) + kProcessBytes) / gib << " GiB), more than the memory budget of "
      << double(budgetBytes) / gib << " GiB (" << hint << ")";
    throw ResourceError(s.str());
}

} // namespace vdbslab
