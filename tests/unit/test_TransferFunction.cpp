// Tests for vdbslab/render/TransferFunction.h: evaluation, presets, opacity correction and the
// zero-opacity intervals behind exact empty-space skipping.
#include <vdbslab/render/TransferFunction.h>

#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

using namespace vdbslab;

TEST(TransferFunction, PiecewiseLinearAndClamped)
{
    const TransferFunction tf({{100.0f, 1.0f, 0.0f, 0.0f, 0.5f}, {-100.0f, 0.0f, 0.0f, 1.0f, 0.0f}});
    EXPECT_FLOAT_EQ(tf.evaluate(0.0f)[3], 0.25f);
    EXPECT_FLOAT_EQ(tf.evaluate(0.0f)[0], 0.5f);
    EXPECT_FLOAT_EQ(tf.evaluate(-1e9f)[2], 1.0f);
    EXPECT_FLOAT_EQ(tf.evaluate(1e9f)[3], 0.5f);
    EXPECT_FLOAT_EQ(tf.evaluate(std::numeric_limits<float>::infinity())[3], 0.5f);
    const auto nan = tf.evaluate(std::numeric_limits<float>::quiet_NaN());
    for (int c = 0; c < 4; ++c) EXPECT_EQ(nan[c], 0.0f);
}

TEST(TransferFunction, ZeroOpacityIntervals)
{
    const float inf = std::numeric_limits<float>::infinity();
    const TransferFunction tf({{-1000.0f, 0, 0, 0, 0.0f},
                               {-500.0f, 0, 0, 0, 0.0f},
                               {0.0f, 1, 1, 1, 1.0f},
                               {200.0f, 0, 0, 0, 0.0f},
                               {300.0f, 0, 0, 0, 0.0f},
                               {400.0f, 1, 1, 1, 0.5f}});
    const auto& z = tf.zeroOpacityIntervals();
    ASSERT_EQ(z.size(), 2u);
    EXPECT_EQ(z[0].first, -inf);
    EXPECT_EQ(z[0].second, -500.0f);
    EXPECT_EQ(z[1].first, 200.0f);
    EXPECT_EQ(z[1].second, 300.0f);
    EXPECT_TRUE(tf.isTransparentRange(-2000.0f, -500.0f));
    EXPECT_FALSE(tf.isTransparentRange(-2000.0f, -499.0f));
    EXPECT_TRUE(tf.isTransparentRange(210.0f, 290.0f));
    // Both ends transparent but the range spans opaque values: never skippable.
    EXPECT_FALSE(tf.isTransparentRange(-600.0f, 250.0f));
    // Every value inside a zero interval really classifies zero.
    for (float hu = -1500.0f; hu <= 500.0f; hu += 0.5f) {
        const bool zero = tf.opacity(hu) == 0.0f;
        EXPECT_EQ(zero, tf.isTransparentRange(hu, hu)) << hu;
    }
}

TEST(TransferFunction, Presets)
{
    for (const std::string& name : TransferFunction::presetNames()) {
        const TransferFunction tf = TransferFunction::preset(name);
        EXPECT_EQ(tf.name(), name);
        EXPECT_EQ(tf.opacity(-1000.0f), 0.0f) << name << ": air must be transparent";
        EXPECT_GT(tf.opacity(40.0f), 0.0f) << name << ": soft tissue must be visible";
    }
    const TransferFunction ctc = TransferFunction::preset("ctc");
    EXPECT_GE(ctc.opacity(40.0f), 0.95f);                   // the wall is opaque
    EXPECT_TRUE(ctc.isTransparentRange(-1100.0f, -750.0f)); // noisy air is skipped
    EXPECT_THROW(TransferFunction::preset("nope"), Error);
}

TEST(TransferFunction, OpacityCorrectionComposes)
{
    for (float a : {0.0f, 0.01f, 0.3f, 0.9f, 1.0f}) {
        EXPECT_FLOAT_EQ(TransferFunction::correctOpacity(a, 1.0f), a);
        // Two half steps = one full step.
        const float h = TransferFunction::correctOpacity(a, 0.5f);
        EXPECT_NEAR(1.0f - (1.0f - h) * (1.0f - h), a, 1e-6f);
    }
    EXPECT_EQ(TransferFunction::correctOpacity(0.0f, 0.25f), 0.0f);
}

TEST(TransferFunction, RejectsBadPoints)
{
    EXPECT_THROW(TransferFunction({}), Error);
    EXPECT_THROW(TransferFunction({{0.0f, 0, 0, 0, 1.5f}}), Error);
    EXPECT_THROW(TransferFunction({{NAN, 0, 0, 0, 0.5f}}), Error);
    // Duplicate HU (a step) is accepted and evaluates without NaN.
    const TransferFunction step({{0.0f, 0, 0, 0, 0.0f}, {0.0f, 1, 1, 1, 1.0f}});
    EXPECT_FALSE(std::isnan(step.opacity(0.0f)));
}

TEST(TransferFunction, IsTransparentImpliesZeroOpacity)
{
    // The renderer's cheap zero test: inside a zero-opacity interval evaluate() is exactly 0.
    for (const std::string& name : TransferFunction::presetNames()) {
        const TransferFunction tf = TransferFunction::preset(name);
        int transparent = 0;
        for (float hu = -1500.0f; hu <= 2000.0f; hu += 0.25f)
            if (tf.isTransparent(hu)) {
                ++transparent;
                EXPECT_EQ(tf.opacity(hu), 0.0f) << name << " " << hu;
            }
        EXPECT_GT(transparent, 100) << name;
        EXPECT_TRUE(tf.isTransparent(std::numeric_limits<float>::quiet_NaN()));
    }
    const TransferFunction ctc = TransferFunction::preset("ctc");
    EXPECT_TRUE(ctc.isTransparent(-700.0f));
    EXPECT_FALSE(ctc.isTransparent(std::nextafter(-700.0f, 0.0f)));
    // The half-step correction is the square root (1 - (1 - h)^2 = a).
    EXPECT_EQ(TransferFunction::correctOpacity(0.36f, 0.5f), 1.0f - std::sqrt(1.0f - 0.36f));
}

namespace {

/// The definition classify() and evaluate() share: linear search, interpolation as written.
openvdb::math::Vec4<float> evaluateByDefinition(const TransferFunction& tf, float hu)
{
    const auto& p = tf.points();
    if (!(hu == hu)) return openvdb::math::Vec4<float>(0.0f);
    auto rgba = [](const TransferPoint& q) { return openvdb::math::Vec4<float>(q.r, q.g, q.b, q.a); };
    if (hu <= p.front().hu) return rgba(p.front());
    if (hu >= p.back().hu) return rgba(p.back());
    std::size_t i = 1;
    while (hu > p[i].hu) ++i;
    const TransferPoint &lo = p[i - 1], &hi = p[i];
    const float w = (hu - lo.hu) / (hi.hu - lo.hu);
    return openvdb::math::Vec4<float>(lo.r + w * (hi.r - lo.r), lo.g + w * (hi.g - lo.g),
                                      lo.b + w * (hi.b - lo.b), lo.a + w * (hi.a - lo.a));
}

std::uint32_t bitsOf(float v)
{
    std::uint32_t u;
    std::memcpy(&u, &v, sizeof(u));
    return u;
}

} // namespace

TEST(TransferFunction, ClassifyIsEvaluateWithPositiveOpacity)
{
    // classify() is the march's one test of a sample: true exactly when evaluate() gives opacity
    // > 0, and then evaluate()'s bits; both are the piecewise-linear definition bit for bit. The
    // HU probed: a sweep, every point and its float neighbours, the infinities and NaN.
    const float inf = std::numeric_limits<float>::infinity();
    std::vector<TransferFunction> tfs;
    for (const std::string& name : TransferFunction::presetNames())
        tfs.push_back(TransferFunction::preset(name));
    tfs.push_back(TransferFunction({{-10.0f, 0.2f, 0.3f, 0.4f, 0.0f},
                                    {0.0f, 1.0f, 0.0f, 0.0f, 0.7f},
                                    {10.0f, 0.0f, 1.0f, 0.0f, 0.0f},
                                    {20.0f, 0.0f, 0.0f, 1.0f, 0.3f}},
                                   "zero point between opaque ones"));
    tfs.push_back(TransferFunction({{5.0f, 0.5f, 0.5f, 0.5f, 0.4f}}, "one point"));
    tfs.push_back(TransferFunction({{0.0f, 0, 0, 0, 0.0f}, {1e-3f, 1, 1, 1, 1e-30f}}, "tiny opacity"));
    for (const TransferFunction& tf : tfs) {
        std::vector<float> hus = {-inf, inf, std::numeric_limits<float>::quiet_NaN(), -3e38f, 3e38f};
        for (float hu = -1500.0f; hu <= 2000.0f; hu += 0.37f) hus.push_back(hu);
        for (const TransferPoint& p : tf.points())
            for (float h : {p.hu, std::nextafter(p.hu, -inf), std::nextafter(p.hu, inf)}) hus.push_back(h);
        int opaque = 0;
        for (float hu : hus) {
            const auto def = evaluateByDefinition(tf, hu), e = tf.evaluate(hu);
            openvdb::math::Vec4<float> c(-1.0f);
            const bool hit = tf.classify(hu, c);
            EXPECT_EQ(hit, def[3] > 0.0f) << tf.name() << " " << hu;
            for (int k = 0; k < 4; ++k) {
                EXPECT_EQ(bitsOf(e[k]), bitsOf(def[k])) << tf.name() << " " << hu;
                if (hit) {
                    EXPECT_EQ(bitsOf(c[k]), bitsOf(def[k])) << tf.name() << " " << hu;
                }
            }
            opaque += hit ? 1 : 0;
        }
        EXPECT_GT(opaque, 0) << tf.name();
        EXPECT_LT(opaque, int(hus.size())) << tf.name();
    }
}
