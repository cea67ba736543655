// vdbslab: the speed-vs-error scatter plot of a bench report, drawn with OpenImageIO's
// ImageBufAlgo (no plotting library needed): x = median ms per frame, y = median PSNR against the
// exact reference (identical images, infinite PSNR, on a top line marked "exact"), the Pareto
// front (no configuration both faster and more accurate) joined in red. The time axis is
// logarithmic: the sweep spans the exhaustive reference (seconds) and warped slabs (milliseconds).
#include <vdbslab/bench/FlythroughBench.h>

#include <vdbslab/util/AtomicFile.h>
#include <vdbslab/util/Error.h>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace vdbslab {

namespace OIIO_NS = OIIO;

namespace {

constexpr int kLegendFont = 13, kLegendLine = 16, kLegendGap = 4;

/// Text width in pixels in the plot's font (estimated where no font is found: then no text is
/// drawn either).
int textWidth(const std::string& text, int fontSize)
{
    const OIIO_NS::ROI r = OIIO_NS::ImageBufAlgo::text_size(text, fontSize, "DejaVuSans");
    return r.defined() ? r.width() : int(text.size()) * fontSize * 6 / 10;
}

/// `text` broken at spaces into lines of at most `maxPx` (a longer word keeps a line to itself),
/// so that long configuration names stay inside the legend column.
std::vector<std::string> wrapToWidth(const std::string& text, int maxPx, int fontSize)
{
    std::vector<std::string> lines;
    std::string line;
    std::size_t pos = 0;
    while (pos < text.size()) {
        const std::size_t end = std::min(text.find(' ', pos), text.size());
        const std::string word = text.substr(pos, end - pos);
        pos = end + 1;
        const std::string longer = line.empty() ? word : line + " " + word;
        if (!line.empty() && textWidth(longer, fontSize) > maxPx)
            lines.push_back(line), line = word;
        else
            line = longer;
    }
    if (!line.empty() || lines.empty()) lines.push_back(line);
    return lines;
}

} // namespace

void writeSpeedErrorPlot(const BenchReport& rep, const std::string& path)
{
    constexpr int W = 1200, left = 80, right = 400, top = 50, bottom = 70;
    // Legend entries "n  name", wrapped to the column right of the plot.
    std::vector<std::vector<std::string>> legend;
    std::vector<int> indent; // the name's lines start right of "n  "
    int legendHeight = 0;
    for (std::size_t i = 0; i < rep.results.size(); ++i) {
        indent.push_back(textWidth(std::to_string(i + 1) + "  ", kLegendFont));
        legend.push_back(wrapToWidth(rep.results[i].name, right - 24 - indent.back(), kLegendFont));
        legendHeight += kLegendLine * int(legend.back().size()) + kLegendGap;
    }
    const int H = std::max(640, top + 10 + legendHeight + 40); // the legend fits
    OIIO_NS::ImageBuf img(OIIO_NS::ImageSpec(W, H, 3, OIIO_NS::TypeDesc::FLOAT));
    const float white[3] = {1, 1, 1}, black[3] = {0, 0, 0}, grey[3] = {0.85f, 0.85f, 0.85f};
    const float blue[3] = {0.15f, 0.35f, 0.8f}, red[3] = {0.85f, 0.1f, 0.1f};
    OIIO_NS::ImageBufAlgo::fill(img, white);

    double minMs = INFINITY, maxMs = 1.0, minDb = INFINITY, maxDb = -INFINITY;
    for (const BenchResult& r : rep.results) {
        maxMs = std::max(maxMs, r.medianMs);
        if (r.medianMs > 0) minMs = std::min(minMs, r.medianMs);
        if (std::isfinite(r.psnrMedian))
            minDb = std::min(minDb, r.psnrMedian), maxDb = std::max(maxDb, r.psnrMedian);
    }
    if (!std::isfinite(minDb)) minDb = 0.0, maxDb = 40.0;
    minDb = std::floor(minDb / 5.0) * 5.0, maxDb = std::ceil(maxDb / 5.0) * 5.0 + 5.0; // top band: "exact"
    // Decades from the one below the fastest to the one above the slowest (1-2-5 ticks).
    const double lo10 = std::floor(std::log10(std::isfinite(minMs) ? std::min(minMs, maxMs) : 1.0)),
                 hi10 = std::max(lo10 + 1.0, std::ceil(std::log10(maxMs)));
    auto px = [&](double ms) {
        const double l = std::log10(std::max(ms, std::pow(10.0, lo10)));
        return left + int((W - left - right) * (l - lo10) / (hi10 - lo10));
    };
    auto py = [&](double db) {
        const double d = std::isfinite(db) ? db : maxDb;
        return H - bottom - int((H - top - bottom) * (d - minDb) / (maxDb - minDb));
    };
    // Grid, axes and labels (text needs a TrueType font; without one the plot keeps its marks).
    for (double db = minDb; db <= maxDb + 1e-9; db += 5.0) {
        OIIO_NS::ImageBufAlgo::render_line(img, left, py(db), W - right, py(db), grey);
        char t[32];
        std::snprintf(t, sizeof(t), db >= maxDb - 1e-9 ? "exact" : "%.0f", db);
        OIIO_NS::ImageBufAlgo::render_text(img, left - 8, py(db) + 5, t, 14, "DejaVuSans", black,
                                           OIIO_NS::ImageBufAlgo::TextAlignX::Right);
    }
    for (double d = lo10; d <= hi10 + 1e-9; d += 1.0)
        for (double m : {1.0, 2.0, 5.0}) {
            const double ms = m * std::pow(10.0, d);
            if (std::log10(ms) > hi10 + 1e-9) break;
            OIIO_NS::ImageBufAlgo::render_line(img, px(ms), top, px(ms), H - bottom, grey);
            char t[32];
            std::snprintf(t, sizeof(t), ms < 1.0 ? "%.1f" : "%.0f", ms);
            OIIO_NS::ImageBufAlgo::render_text(img, px(ms), H - bottom + 20, t, 14, "DejaVuSans", black,
                                               OIIO_NS::ImageBufAlgo::TextAlignX::Center);
        }
    OIIO_NS::ImageBufAlgo::render_box(img, left, top, W - right, H - bottom, black);
    OIIO_NS::ImageBufAlgo::render_text(img, (left + W - right) / 2, H - 20,
                                       "median ms per frame, log scale (lower is faster)", 16, "DejaVuSans",
                                       black, OIIO_NS::ImageBufAlgo::TextAlignX::Center);
    OIIO_NS::ImageBufAlgo::render_text(img, left, 30,
                                       "median PSNR vs the exact reference, dB (higher is more accurate); " +
                                           std::to_string(rep.frames) + " frames " +
                                           std::to_string(rep.width) + "x" + std::to_string(rep.height),
                                       16, "DejaVuSans", black);

    // Pareto front: sorted by time, keep each configuration more accurate than all faster ones.
    std::vector<std::size_t> order(rep.results.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
        return rep.results[a].medianMs < rep.results[b].medianMs;
    });
    std::vector<std::size_t> front;
    double best = -INFINITY;
    for (std::size_t i : order)
        if (rep.results[i].psnrMedian > best) front.push_back(i), best = rep.results[i].psnrMedian;
    for (std::size_t k = 1; k < front.size(); ++k) {
        const BenchResult &a = rep.results[front[k - 1]], &b = rep.results[front[k]];
        OIIO_NS::ImageBufAlgo::render_line(img, px(a.medianMs), py(a.psnrMedian), px(b.medianMs),
                                           py(b.psnrMedian), red);
    }
    int legendY = top + 10;
    for (std::size_t i = 0; i < rep.results.size(); ++i) {
        const BenchResult& r = rep.results[i];
        const bool onFront = std::find(front.begin(), front.end(), i) != front.end();
        const int x = px(r.medianMs), y = py(r.psnrMedian);
        OIIO_NS::ImageBufAlgo::render_box(img, x - 4, y - 4, x + 4, y + 4, onFront ? red : blue, true);
        const std::string label = std::to_string(i + 1);
        OIIO_NS::ImageBufAlgo::render_text(img, x + 7, y - 6, label, 13, "DejaVuSans", black);
        OIIO_NS::ImageBufAlgo::render_text(img, W - right + 12, legendY, label, kLegendFont, "DejaVuSans",
                                           onFront ? red : black);
        for (const std::string& line : legend[i]) {
            OIIO_NS::ImageBufAlgo::render_text(img, W - right + 12 + indent[i], legendY, line, kLegendFont,
                                               "DejaVuSans", onFront ? red : black);
            legendY += kLegendLine;
        }
        legendY += kLegendGap;
    }
    writeAtomically(path, [&](const std::string& tmp) {
        if (!img.write(tmp, OIIO_NS::TypeDesc::UINT8, "png")) throw OutputError(path, img.geterror());
    });
}

} // namespace vdbslab
