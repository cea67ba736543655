// vdbslab: a rendered frame: premultiplied RGBA (float) and first-hit depth, with OpenImageIO
// writers (PNG, EXR, anything OIIO knows by extension).
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

namespace vdbslab {

struct Image
{
    /// Depth of a pixel whose ray hit nothing with non-zero opacity.
    static constexpr float kNoHit = std::numeric_limits<float>::infinity();

    int width = 0;
    int height = 0;
    std::vector<float> rgba;  ///< premultiplied, 4 floats per pixel, row 0 = top, x fastest
    std::vector<float> depth; ///< mm along the ray from the eye (or ortho plane); kNoHit if none
    /// Empty, or (ReferenceRenderOptions::normals) 3 floats per pixel: the opacity-weighted sum
    /// of the unit world-space normals of its samples.
    std::vector<float> normal;

    Image() = default;
    Image(int w, int h)
        : width(w), height(h), rgba(std::size_t(w) * h * 4, 0.0f), depth(std::size_t(w) * h, kNoHit)
    {
    }

    std::size_t index(int x, int y) const { return std::size_t(y) * width + x; }
    float* pixel(int x, int y) { return rgba.data() + 4 * index(x, y); }
    const float* pixel(int x, int y) const { return rgba.data() + 4 * index(x, y); }
};

/// Throws Error (naming `what`) unless the buffers fit the size: rgba 4 floats and depth 1 float
/// per pixel, normal empty or 3 per pixel. The functions below check their images so (an Image
/// filled by hand could otherwise be read out of bounds); isValidFrame answers false instead.
void checkImageBuffers(const Image& image, const std::string& what);

/// Largest absolute difference of any RGBA channel (images must have equal size).
float maxRgbaDifference(const Image& a, const Image& b);
/// Mean absolute RGBA difference.
double meanRgbaDifference(const Image& a, const Image& b);
/// True when some RGBA value or depth is NaN.
bool hasNaN(const Image& image);
/// What every renderer guarantees: RGBA finite and in [0, 1] with alpha >= each premultiplied
/// colour channel (up to 1e-4), depth not NaN and >= 0 (kNoHit allowed), buffers of its size.
/// False otherwise.
bool isValidFrame(const Image& image);

/// Checks before any work that `path` can be written as an image: checkWritable, and an
/// OpenImageIO writer exists for its extension. Throws OutputError naming the path.
void checkImageWritable(const std::string& path);
/// Writes RGBA by extension: 8-bit for PNG/JPEG/TIFF..., half float + a float "Z" depth channel
/// for EXR. Atomic (temp file + rename); throws OutputError, or Error for NaN values.
void writeImage(const Image& image, const std::string& path);
/// Writes depth alone: EXR float "Z" (kNoHit kept as +inf), or 16-bit PNG mapping
/// [min hit, max hit] to [1, 65535] and no hit to 0. Error for NaN depths.
void writeDepth(const Image& image, const std::string& path);
/// Reads any OIIO image as premultiplied RGBA float (missing alpha = 1); depth = kNoHit.
/// Throws InputError.
Image readImage(const std::string& path);
/// `left | right` side by side (heights padded with transparent black).
Image sideBySide(const std::vector<Image>& images);

} // namespace vdbslab
