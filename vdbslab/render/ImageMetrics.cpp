// vdbslab: PSNR, SSIM (Wang, Bovik, Sheikh, Simoncelli 2004, "Image quality assessment: from error
// visibility to structural similarity", eq. 13 with C1 = (0.01 L)^2, C2 = (0.03 L)^2, L = 1), on
// uniform 8x8 windows every 4 pixels (their sec. III-C uses an 11x11 Gaussian; the block variant is
// the common fast form and ranks images the same way), and the pixel-error tallies.
#include <vdbslab/render/ImageMetrics.h>

#include <vdbslab/util/Error.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace vdbslab {

namespace {

std::vector<double> luma(const Image& im)
{
    std::vector<double> y(std::size_t(im.width) * im.height);
    for (std::size_t i = 0; i < y.size(); ++i) {
        const float* p = im.rgba.data() + 4 * i;
        y[i] = 0.299 * std::clamp(p[0], 0.0f, 1.0f) + 0.587 * std::clamp(p[1], 0.0f, 1.0f) +
               0.114 * std::clamp(p[2], 0.0f, 1.0f);
    }
    return y;
}

double ssimLuma(const std::vector<double>& a, const std::vector<double>& b, int w, int h)
{
    constexpr double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03;
    constexpr int win = 8, stride = 4;
    if (w < win || h < win) {
        return 1.0; // too small to measure structure; PSNR still reports the error
    }
    double sum = 0.0;
    long count = 0;
    for (int y0 = 0; y0 + win <= h; y0 += stride) {
        for (int x0 = 0; x0 + win <= w; x0 += stride) {
            double ma = 0, mb = 0;
            for (int y = y0; y < y0 + win; ++y)
                for (int x = x0; x < x0 + win; ++x)
                    ma += a[std::size_t(y) * w + x], mb += b[std::size_t(y) * w + x];
            const double n = win * win;
            ma /= n, mb /= n;
            double va = 0, vb = 0, cov = 0;
            for (int y = y0; y < y0 + win; ++y)
                for (int x = x0; x < x0 + win; ++x) {
                    const double da = a[std::size_t(y) * w + x] - ma, db = b[std::size_t(y) * w + x] - mb;
                    va += da * da, vb += db * db, cov += da * db;
                }
            va /= n - 1, vb /= n - 1, cov /= n - 1;
            sum += ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
            ++count;
        }
    }
    return sum / double(count);
}

} // namespace

ImageError compareImages(const Image& test, const Image& ref)
{
    checkImageBuffers(test, "compare images"), checkImageBuffers(ref, "compare images");
    if (test.width != ref.width || test.height != ref.height)
        throw Error("compare images: sizes differ (" + std::to_string(test.width) + "x" +
                    std::to_string(test.height) + " vs " + std::to_string(ref.width) + "x" +
                    std::to_string(ref.height) + ")");
    for (const Image* im : {&test, &ref})
        for (float v : im->rgba)
            if (!std::isfinite(v)) throw Error("compare images: an image has NaN or infinite values");
    ImageError e;
    const std::size_t n = std::size_t(ref.width) * ref.height;
    double se = 0.0;
    std::size_t off = 0;
    for (std::size_t i = 0; i < n; ++i) {
        bool pixelOff = false;
        for (int c = 0; c < 3; ++c) {
            const double d = double(test.rgba[4 * i + c]) - double(ref.rgba[4 * i + c]);
            se += d * d;
            e.maxAbs = std::max(e.maxAbs, std::abs(d));
            pixelOff = pixelOff || std::abs(d) > 4.0 / 255.0;
        }
        off += pixelOff ? 1 : 0;
    }
    const double mse = n ? se / (3.0 * double(n)) : 0.0;
    e.psnrDb = mse > 0.0 ? 10.0 * std::log10(1.0 / mse) : std::numeric_limits<double>::infinity();
    e.fractionOff4 = n ? double(off) / double(n) : 0.0;
    e.ssim = ssimLuma(luma(test), luma(ref), ref.width, ref.height);
    return e;
}

double meanAbsDifference(const Image& a, const Image& b)
{
    checkImageBuffers(a, "mean abs difference"), checkImageBuffers(b, "mean abs difference");
    if (a.width != b.width || a.height != b.height) throw Error("mean abs difference: sizes differ");
    const std::size_t n = std::size_t(a.width) * a.height;
    double sum = 0.0;
    for (std::size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) sum += std::abs(double(a.rgba[4 * i + c]) - double(b.rgba[4 * i + c]));
    return n ? sum / double(3 * n) : 0.0;
}

} // namespace vdbslab
