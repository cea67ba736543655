// vdbslab: the phantom's colon model (centerline, radius profile, folds, polyps, fluid pools).
//
// Everything here is in "anatomy" millimetres: a 380 mm cube with x in [-190, 190] (+x patient
// Right), y in [-190, 190] (+y Anterior) and z in [0, 380] (+z Superior). Phantom.cpp maps it to
// the volume's world space with a uniform scale, so a seed gives the same anatomy at any resolution.
#pragma once

#include <openvdb/math/Vec3.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace vdbslab::phantom_detail {

using Vec3d = openvdb::math::Vec3<double>;

/// Mixes two 64-bit values into a well-spread seed (splitmix64 finaliser).
std::uint64_t mixSeed(std::uint64_t a, std::uint64_t b);

/// Small deterministic RNG (splitmix64); the same sequence on every platform and compiler.
class Rng
{
public:
    explicit Rng(std::uint64_t seed) : mState(seed) {}
    std::uint64_t next()
    {
        std::uint64_t z = (mState += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    /// Uniform in [0, 1).
    double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }
    double uniform(double a, double b) { return a + (b - a) * uniform(); }
    /// Standard normal (Box-Muller, both values used).
    double normal()
    {
        if (mHasSpare) {
            mHasSpare = false;
            return mSpare;
        }
        const double u1 = 1.0 - uniform(); // (0, 1]
        const double u2 = uniform();
        const double r = std::sqrt(-2.0 * std::log(u1));
        const double a = 6.283185307179586 * u2;
        mSpare = r * std::sin(a);
        mHasSpare = true;
        return r * std::cos(a);
    }

private:
    std::uint64_t mState;
    double mSpare = 0.0;
    bool mHasSpare = false;
};

struct ColonSegment
{
    std::string name;
    double begin = 0.0, end = 0.0; ///< arc length, anatomy mm
};

struct ColonSample
{
    Vec3d p;         ///< centerline point
    Vec3d tangent;   ///< unit
    double s = 0.0;  ///< arc length
    double r0 = 0.0; ///< base lumen radius (without folds or collapse)
    double rl = 0.0; ///< lumen radius (folds, collapse)
    double ro = 0.0; ///< outer wall radius
    /// Tagged fluid fills lumen below this anatomy y (dependent = posterior); -inf for none.
    double fluidLevelY = -1e300;
};

struct ColonPolyp
{
    Vec3d center;
    double radius = 0.0;
    double s = 0.0;
};

struct ColonModel
{
    std::vector<ColonSample> samples; ///< one per mm of arc length, rectum to caecum
    std::vector<ColonSegment> segments;
    std::vector<double> folds; ///< arc lengths of haustral folds
    std::vector<ColonPolyp> polyps;
    std::vector<std::pair<double, double>> open;  ///< open-lumen intervals
    std::vector<std::pair<double, double>> pools; ///< tagged fluid intervals
    double length = 0.0;
    double wall = 2.5;
    double maxOuterRadius = 0.0;
};

struct ColonParams
{
    std::uint32_t seed = 1;
    bool taggedFluid = false;
    bool collapsed = false;
};

/// Builds the colon for a seed. The path is checked not to touch itself (with wall and a margin);
/// a seed whose jitter breaks that falls back to smaller jitter.
ColonModel buildColon(const ColonParams& params);

/// Smallest gap (mm) between the outer walls of non-neighbouring parts of the colon.
double minSelfGap(const ColonModel& model, double sampleStepMm = 2.0);

} // namespace vdbslab::phantom_detail
