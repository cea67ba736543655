// vdbslab: frame buffers and their OpenImageIO output.
#include <vdbslab/render/Image.h>

#include <vdbslab/util/Error.h>

#include <vdbslab/util/AtomicFile.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <memory>

namespace vdbslab {

namespace {

std::string lowerExtension(const std::string& path)
{
    const auto dot = path.find_last_of('.');
    if (dot == std::string::npos) return {};
    std::string e = path.substr(dot + 1);
    std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return e;
}

/// An OIIO writer for `path`'s extension, or OutputError naming the path (not the temporary).
std::unique_ptr<OIIO::ImageOutput> writerFor(const std::string& path, const std::string& target)
{
    std::unique_ptr<OIIO::ImageOutput> out = OIIO::ImageOutput::create(path);
    if (!out) {
        OIIO::geterror(); // clear OIIO's message, which names the temporary file
        const std::string ext = lowerExtension(target);
        throw OutputError(target,
                          (ext.empty() ? std::string("no file extension") : "unknown image type ." + ext) +
                              " (use .png or .exr, or another extension OpenImageIO writes)");
    }
    return out;
}

void writeWithOiio(const std::string& path, const OIIO::ImageSpec& spec, const void* data)
{
    writeAtomically(path, [&](const std::string& tmp) {
        std::unique_ptr<OIIO::ImageOutput> out = writerFor(tmp, path);
        if (!out->open(tmp, spec)) throw OutputError(path, out->geterror());
        if (!out->write_image(OIIO::TypeDesc::FLOAT, data)) throw OutputError(path, out->geterror());
        if (!out->close()) throw OutputError(path, out->geterror());
    });
}

bool buffersFit(const Image& image)
{
    const std::size_t n = std::size_t(std::max(image.width, 0)) * std::size_t(std::max(image.height, 0));
    return image.width >= 0 && image.height >= 0 && image.rgba.size() == 4 * n && image.depth.size() == n &&
           (image.normal.empty() || image.normal.size() == 3 * n);
}

} // namespace

void checkImageBuffers(const Image& image, const std::string& what)
{
    if (!buffersFit(image))
        throw Error(what + ": the image's buffers do not match its size " + std::to_string(image.width) +
                    "x" + std::to_string(image.height));
}

float maxRgbaDifference(const Image& a, const Image& b)
{
    checkImageBuffers(a, "maxRgbaDifference"), checkImageBuffers(b, "maxRgbaDifference");
    if (a.width != b.width || a.height != b.height) throw Error("maxRgbaDifference: image sizes differ");
    float m = 0.0f;
    for (std::size_t i = 0; i < a.rgba.size(); ++i) m = std::max(m, std::abs(a.rgba[i] - b.rgba[i]));
    return m;
}

double meanRgbaDifference(const Image& a, const Image& b)
{
    checkImageBuffers(a, "meanRgbaDifference"), checkImageBuffers(b, "meanRgbaDifference");
    if (a.width != b.width || a.height != b.height) throw Error("meanRgbaDifference: image sizes differ");
    double s = 0.0;
    for (std::size_t i = 0; i < a.rgba.size(); ++i) s += std::abs(a.rgba[i] - b.rgba[i]);
    return a.rgba.empty() ? 0.0 : s / double(a.rgba.size());
}

bool hasNaN(const Image& image)
{
    for (float v : image.rgba)
        if (std::isnan(v)) return true;
    for (float v : image.depth)
        if (std::isnan(v)) return true;
    return false;
}

bool isValidFrame(const Image& image)
{
    if (!buffersFit(image)) return false;
    for (std::size_t i = 0; i + 3 < image.rgba.size(); i += 4) {
        const float a = image.rgba[i + 3];
        if (!(a >= 0.0f && a <= 1.0f)) return false; // also false for NaN
        for (int c = 0; c < 3; ++c) {
            const float v = image.rgba[i + std::size_t(c)];
            if (!(v >= 0.0f && v <= a + 1e-4f)) return false;
        }
    }
    for (float d : image.depth)
        if (!(d >= 0.0f)) return false; // NaN or negative; +inf (no hit) passes
    return true;
}

void checkImageWritable(const std::string& path)
{
    checkWritable(path);
    writerFor(path, path);
}

void writeImage(const Image& image, const std::string& path)
{
    checkImageBuffers(image, path);
    // NaN has no pixel value: OIIO would store it as some number (0 in PNG), silently.
    if (hasNaN(image)) throw Error(path + ": the image holds NaN values; nothing written");
    const std::string ext = lowerExtension(path);
    if (ext == "exr") {
        // RGBA half (plenty for colour) + Z float, as compositors expect.
        OIIO::ImageSpec spec(image.width, image.height, 5, OIIO::TypeDesc::HALF);
        spec.channelnames = {"R", "G", "B", "A", "Z"};
        spec.channelformats = {OIIO::TypeDesc::HALF, OIIO::TypeDesc::HALF, OIIO::TypeDesc::HALF,
                               OIIO::TypeDesc::HALF, OIIO::TypeDesc::FLOAT};
        spec.alpha_channel = 3;
        spec.z_channel = 4;
        std::vector<float> buf(std::size_t(image.width) * image.height * 5);
        for (std::size_t i = 0; i < image.depth.size(); ++i) {
            for (int c = 0; c < 4; ++c) buf[5 * i + c] = image.rgba[4 * i + c];
            buf[5 * i + 4] = image.depth[i];
        }
        writeWithOiio(path, spec, buf.data());
        return;
    }
    // 8-bit formats: OIIO treats float input as associated alpha and un-premultiplies for PNG.
    OIIO::ImageSpec spec(image.width, image.height, 4, OIIO::TypeDesc::UINT8);
    spec.alpha_channel = 3;
    std::vector<float> buf(image.rgba);
    for (float& v : buf) v = std::clamp(v, 0.0f, 1.0f);
    writeWithOiio(path, spec, buf.data());
}

void writeDepth(const Image& image, const std::string& path)
{
    checkImageBuffers(image, path);
    for (const float d : image.depth)
        if (d != d) throw Error(path + ": the depth holds NaN values; nothing written");
    const std::string ext = lowerExtension(path);
    if (ext == "exr") {
        OIIO::ImageSpec spec(image.width, image.height, 1, OIIO::TypeDesc::FLOAT);
        spec.channelnames = {"Z"};
        spec.z_channel = 0;
        writeWithOiio(path, spec, image.depth.data());
        return;
    }
    float lo = INFINITY, hi = -INFINITY;
    for (float d : image.depth)
        if (std::isfinite(d)) lo = std::min(lo, d), hi = std::max(hi, d);
    std::vector<float> buf(image.depth.size(), 0.0f);
    const float range = hi > lo ? hi - lo : 1.0f;
    for (std::size_t i = 0; i < buf.size(); ++i)
        if (std::isfinite(image.depth[i]))
            buf[i] = (1.0f + 65534.0f * (image.depth[i] - lo) / range) / 65535.0f;
    OIIO::ImageSpec spec(image.width, image.height, 1, OIIO::TypeDesc::UINT16);
    writeWithOiio(path, spec, buf.data());
}

Image readImage(const std::string& path)
{
    std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::open(path);
    if (!in) throw InputError(path, "cannot read image: " + OIIO::geterror());
    const OIIO::ImageSpec spec = in->spec();
    std::vector<float> buf(std::size_t(spec.width) * spec.height * spec.nchannels);
    if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, buf.data()))
        throw InputError(path, in->geterror());
    Image img(spec.width, spec.height);
    const int nc = spec.nchannels;
    for (std::size_t i = 0; i < img.depth.size(); ++i) {
        const float* s = buf.data() + i * nc;
        float* d = img.rgba.data() + 4 * i;
        const float r = s[0], g = nc > 1 ? s[1] : r, b = nc > 2 ? s[2] : r;
        const float a = nc > 3 ? s[3] : 1.0f;
        // OIIO associates (premultiplies) unassociated-alpha files such as PNG on read.
        d[0] = r, d[1] = g, d[2] = b, d[3] = a;
    }
    return img;
}

Image sideBySide(const std::vector<Image>& images)
{
    int w = 0, h = 0;
    for (const Image& i : images) {
        checkImageBuffers(i, "side by side");
        w += i.width, h = std::max(h, i.height);
    }
    Image out(w, h);
    int x0 = 0;
    for (const Image& im : images) {
        for (int y = 0; y < im.height; ++y)
            for (int x = 0; x < im.width; ++x) {
                std::copy_n(im.pixel(x, y), 4, out.pixel(x0 + x, y));
                out.depth[out.index(x0 + x, y)] = im.depth[im.index(x, y)];
            }
        x0 += im.width;
    }
    return out;
}

} // namespace vdbslab
