// vdbslab: transfer functions, Hounsfield units -> colour and opacity.
//
// A transfer function is piecewise linear between control points sorted by HU and constant
// beyond the first and last point (the usual 1D transfer function of direct volume rendering,
// e.g. VTK's vtkPiecewiseFunction + vtkColorTransferFunction). Opacity is defined per
// reference sample distance (`referenceStepVoxels`, one voxel); a renderer sampling every `s`
// voxels uses the corrected opacity 1 - (1 - a)^(s / reference) so that the image does not
// depend on the sample distance (Engel et al., Real-Time Volume Graphics, §1.4.3).
//
// Empty-space skipping is exact because it asks this class for the HU intervals where opacity
// is exactly zero; a NaN density is classified as fully transparent.
#pragma once

#include <openvdb/math/Vec4.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#if defined(__GNUC__) || defined(__clang__)
#define VDBSLAB_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define VDBSLAB_ALWAYS_INLINE inline
#endif

namespace vdbslab {

struct TransferPoint
{
    float hu = 0.0f;
    float r = 0.0f, g = 0.0f, b = 0.0f; ///< colour (not premultiplied), in [0, 1]
    float a = 0.0f;                     ///< opacity per reference step, in [0, 1]
};

class TransferFunction
{
public:
    /// Points are sorted by HU; throws Error when empty, not finite or out of [0, 1].
    explicit TransferFunction(std::vector<TransferPoint> points, std::string name = "custom",
                              double referenceStepVoxels = 1.0);

    /// Presets: "ctc" (endoluminal CT colonography: air transparent, wall opaque) and
    /// "soft-tissue" (generic CT: fat faint, soft tissue translucent, bone opaque).
    static TransferFunction preset(const std::string& name);
    static std::vector<std::string> presetNames();

    const std::string& name() const { return mName; }
    const std::vector<TransferPoint>& points() const { return mPoints; }
    double referenceStepVoxels() const { return mReferenceStep; }

    /// Colour (rgb, not premultiplied) and uncorrected opacity at `hu`. NaN -> all zero.
    VDBSLAB_ALWAYS_INLINE openvdb::math::Vec4<float> evaluate(float hu) const
    {
        if (!(hu == hu)) return openvdb::math::Vec4<float>(0.0f);
        const Segment& g = mSegments[segment(hu)];
        return g.at(hu);
    }

    /// evaluate(hu) into `out` when its opacity is > 0, else false (`out` unspecified): the
    /// classification of one sample, exactly `evaluate(hu)[3] > 0`, with the interpolation
    /// skipped where a segment is transparent throughout. (Always inlined where the compiler
    /// allows: the ray caster calls it for every sample, and GCC otherwise keeps it out of line
    /// in the large march loop, a call each time.)
    VDBSLAB_ALWAYS_INLINE bool classify(float hu, openvdb::math::Vec4<float>& out) const
    {
        if (!(hu == hu)) return false;
        const Segment& g = mSegments[segment(hu)];
        if (g.transparent) return false;
        out = g.at(hu);
        return out[3] > 0.0f;
    }

    float opacity(float hu) const { return evaluate(hu)[3]; }

    /// True when `hu` lies in a zero-opacity interval (or is NaN); then opacity(hu) == 0 exactly.
    /// The converse holds except where float rounding of evaluate() yields 0 next to an interval;
    /// the exact test of a zero sample is `!classify(hu, c)`.
    bool isTransparent(float hu) const
    {
        if (!(hu == hu)) return true;
        for (const auto& z : mZero)
            if (hu >= z.first && hu <= z.second) return true;
        return false;
    }

    /// Opacity for a sample distance of `stepRatio` reference steps (exactly 0 stays 0); the
    /// half step (the default 0.5-voxel sampling) uses the correctly rounded square root.
    static float correctOpacity(float a, float stepRatio)
    {
        if (a <= 0.0f) return 0.0f;
        if (a >= 1.0f) return 1.0f;
        if (stepRatio == 1.0f) return a;
        if (stepRatio == 0.5f) return 1.0f - std::sqrt(1.0f - a);
        return 1.0f - std::pow(1.0f - a, stepRatio);
    }

    /// Maximal closed HU intervals where opacity is exactly zero (ends may be +-infinity),
    /// sorted and disjoint.
    const std::vector<std::pair<float, float>>& zeroOpacityIntervals() const { return mZero; }

    /// True when every HU in [lo, hi] has zero opacity, i.e. [lo, hi] lies inside one interval
    /// (a union of intervals is not convex: trilinear interpolation may land between them).
    bool isTransparentRange(float lo, float hi) const
    {
        for (const auto& z : mZero)
            if (lo >= z.first && hi <= z.second) return true;
        return false;
    }

private:
    /// The piece of the function over (hu0, hu1] of points p, q: c = lo + w (hi - lo) with
    /// w = (hu - hu0) / (hu1 - hu0), its differences stored (the same floats as computed each
    /// time); the constant ends are pieces with w = 0.
    struct Segment
    {
        float hu0 = 0.0f, den = 1.0f;
        openvdb::math::Vec4<float> lo{0.0f}, delta{0.0f};
        bool constant = true;    ///< an end: lo everywhere
        bool transparent = true; ///< opacity exactly 0 throughout (both ends 0)
        openvdb::math::Vec4<float> at(float hu) const
        {
            if (constant) return lo;
            const float w = (hu - hu0) / den;
            return openvdb::math::Vec4<float>(lo[0] + w * delta[0], lo[1] + w * delta[1],
                                              lo[2] + w * delta[2], lo[3] + w * delta[3]);
        }
    };
    /// Index into mSegments of finite `hu`: 0 at or below the first point, n at or above the last,
    /// else i with p[i - 1].hu < hu <= p[i].hu (linear search: presets have < 10 points).
    std::size_t segment(float hu) const
    {
        const float* h = mHu.data();
        const std::size_t n = mHu.size();
        if (hu <= h[0]) return 0;
        if (hu >= h[n - 1]) return n;
        std::size_t i = 1;
        while (hu > h[i]) ++i;
        return i;
    }

    std::vector<TransferPoint> mPoints;
    std::vector<float> mHu;         ///< the points' HU again, contiguous for segment()'s search
    std::vector<Segment> mSegments; ///< n + 1 pieces, see segment()
    std::string mName;
    double mReferenceStep = 1.0;
    std::vector<std::pair<float, float>> mZero;
};

} // namespace vdbslab
