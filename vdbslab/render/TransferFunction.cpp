// vdbslab: transfer-function presets and the zero-opacity intervals that make empty-space
// skipping exact (see include/vdbslab/render/TransferFunction.h).
#include <vdbslab/render/TransferFunction.h>

#include <vdbslab/util/Error.h>

#include <algorithm>
#include <limits>

namespace vdbslab {

TransferFunction::TransferFunction(std::vector<TransferPoint> points, std::string name,
                                   double referenceStepVoxels)
    : mPoints(std::move(points)), mName(std::move(name)), mReferenceStep(referenceStepVoxels)
{
    if (mPoints.empty()) throw Error("transfer function '" + mName + "': no control points");
    if (!(mReferenceStep > 0.0) || !std::isfinite(mReferenceStep))
        throw Error("transfer function '" + mName + "': reference step must be > 0");
    for (const TransferPoint& p : mPoints) {
        if (!std::isfinite(p.hu)) throw Error("transfer function '" + mName + "': HU not finite");
        for (float v : {p.r, p.g, p.b, p.a})
            if (!(v >= 0.0f && v <= 1.0f))
                throw Error("transfer function '" + mName + "': colour/opacity outside [0, 1]");
    }
    std::stable_sort(mPoints.begin(), mPoints.end(),
                     [](const TransferPoint& a, const TransferPoint& b) { return a.hu < b.hu; });
    // Duplicate HU would make evaluate() divide by zero; a step is written as two points a
    // tiny distance apart instead.
    for (std::size_t i = 1; i < mPoints.size(); ++i)
        if (mPoints[i].hu == mPoints[i - 1].hu)
            mPoints[i].hu = std::nextafter(mPoints[i - 1].hu, std::numeric_limits<float>::infinity());

    const std::size_t n = mPoints.size();
    auto rgba = [&](std::size_t i) {
        const TransferPoint& p = mPoints[i];
        return openvdb::math::Vec4<float>(p.r, p.g, p.b, p.a);
    };
    for (const TransferPoint& p : mPoints) mHu.push_back(p.hu);
    mSegments.resize(n + 1);
    mSegments[0].lo = rgba(0), mSegments[0].transparent = mPoints[0].a == 0.0f;
    mSegments[n].lo = rgba(n - 1), mSegments[n].transparent = mPoints[n - 1].a == 0.0f;
    for (std::size_t i = 1; i < n; ++i) {
        Segment& g = mSegments[i];
        const TransferPoint &lo = mPoints[i - 1], &hi = mPoints[i];
        g.constant = false;
        g.hu0 = lo.hu, g.den = hi.hu - lo.hu;
        g.lo = rgba(i - 1);
        g.delta = openvdb::math::Vec4<float>(hi.r - lo.r, hi.g - lo.g, hi.b - lo.b, hi.a - lo.a);
        g.transparent = lo.a == 0.0f && hi.a == 0.0f; // then lo.a + w * 0 = 0 for every w in (0, 1]
    }

    // Zero-opacity set of a piecewise-linear function with values >= 0: between two points the
    // opacity is zero everywhere iff both ends are zero; a single zero end contributes only
    // that point. Build the closed intervals by walking the points.
    const float inf = std::numeric_limits<float>::infinity();
    auto zeroAt = [&](std::size_t i) { return mPoints[i].a == 0.0f; };
    std::vector<std::pair<float, float>> z;
    if (zeroAt(0)) z.push_back({-inf, mPoints[0].hu});
    for (std::size_t i = 0; i + 1 < n; ++i) {
        if (zeroAt(i) && zeroAt(i + 1)) {
            if (!z.empty() && z.back().second == mPoints[i].hu)
                z.back().second = mPoints[i + 1].hu;
            else
                z.push_back({mPoints[i].hu, mPoints[i + 1].hu});
        } else if (zeroAt(i + 1)) {
            z.push_back({mPoints[i + 1].hu, mPoints[i + 1].hu});
        }
    }
    if (zeroAt(n - 1)) {
        if (!z.empty() && z.back().second == mPoints[n - 1].hu)
            z.back().second = inf;
        else
            z.push_back({mPoints[n - 1].hu, inf});
    }
    mZero = std::move(z);
}

TransferFunction TransferFunction::preset(const std::string& name)
{
    if (name == "ctc") {
        // Endoluminal CT colonography: the air/wall boundary (about -1000 -> +40 HU) is made an
        // opaque surface at about -600 HU, above the noise of the air (sigma 15-50 HU) and below
        // the partial-volume middle; the wall is pinkish, tagged fluid (>= +200 HU) light.
        return TransferFunction({{-1024.0f, 0.0f, 0.0f, 0.0f, 0.0f},
                                 {-700.0f, 0.90f, 0.55f, 0.45f, 0.0f},
                                 {-550.0f, 0.90f, 0.60f, 0.50f, 0.60f},
                                 {-400.0f, 0.88f, 0.62f, 0.52f, 0.95f},
                                 {100.0f, 0.85f, 0.60f, 0.50f, 1.0f},
                                 {400.0f, 0.95f, 0.92f, 0.85f, 1.0f}},
                                "ctc");
    }
    if (name == "soft-tissue") {
        // Generic CT soft tissue: air clear, fat faint yellow, soft tissue translucent red,
        // contrast/bone opaque white.
        return TransferFunction({{-1024.0f, 0.0f, 0.0f, 0.0f, 0.0f},
                                 {-300.0f, 0.0f, 0.0f, 0.0f, 0.0f},
                                 {-100.0f, 0.90f, 0.80f, 0.40f, 0.02f},
                                 {40.0f, 0.80f, 0.30f, 0.25f, 0.10f},
                                 {150.0f, 0.90f, 0.50f, 0.40f, 0.25f},
                                 {400.0f, 1.0f, 0.98f, 0.92f, 0.80f},
                                 {1500.0f, 1.0f, 1.0f, 1.0f, 0.95f}},
                                "soft-tissue");
    }
    throw Error("unknown transfer function preset '" + name + "' (known: ctc, soft-tissue)");
}

std::vector<std::string> TransferFunction::presetNames()
{
    return {"ctc", "soft-tissue"};
}

} // namespace vdbslab
