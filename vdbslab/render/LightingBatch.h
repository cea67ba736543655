// vdbslab (internal): the reference ray caster's headlight Phong lighting (Phong 1975; normals
// from the interpolated gradient, Levoy 1988 §3), deferred to the end of an 8x8 ray packet and
// done for all of its rays together.
//
// Lighting one sample is a chain of dependent operations (a double matrix product, square root
// and division, the specular power) about a hundred cycles long. Lit one by one as the march finds
// them, these chains sit on each ray's path; here the march only appends its shaded samples (ray,
// weight, unlit colour, gradient), and flush() lights them 4 at a time in lane-wise vector
// operations (GCC vector extensions: AVX in the AVX2 build, SSE2 pairs in the baseline one), then
// adds each to its ray's sums in the order appended. That is each ray's sample order, and each
// lane does the scalar operations in their order, so the sums are the same floats as lighting
// every sample at once. Isa: the instruction set this copy is built for (InstructionSet.h).
#pragma once

#include <vdbslab/render/ReferenceRenderer.h>

#include "BlockStore.h"
#include "SpecularPower.h"

#include <cmath>
#include <cstdint>
#include <cstring>

namespace vdbslab::render_detail {

template <class Isa> class LightingBatch
{
public:
    static constexpr int kRays = 64;      ///< rays of a packet (RayPacket::kRays)
    static constexpr int kCapacity = 512; ///< samples held before a flush (a multiple of 4)

    /// `shading`: Phong-lit colours (else the unlit ones); `normals`: sum the weighted world-
    /// space normals too (ReferenceRenderOptions::normals).
    LightingBatch(const openvdb::math::Mat3d& gradientToWorld, const ShadingParameters& shading, bool lit,
                  bool normals)
        : mM(gradientToWorld), mSp(shading), mLit(lit), mNormals(normals),
          mIntegral(integralShininess(shading.shininess))
    {
    }

    /// Clears the sums of rays 0 .. kRays - 1 for the next packet; each ray's world direction
    /// is set by direction() before its first add().
    void reset()
    {
        std::memset(mRgb, 0, sizeof(mRgb));
        std::memset(mNormal, 0, sizeof(mNormal));
    }
    void direction(int ray, const openvdb::Vec3d& dirWorld)
    {
        for (int a = 0; a < 3; ++a) mDir[a][ray] = dirWorld[a];
    }

    /// Appends shaded sample of weight w, unlit colour c and index-space gradient g[1..3] of ray.
    VDBSLAB_ALWAYS_INLINE void add(int ray, float w, const openvdb::math::Vec4<float>& c, const V4& g)
    {
        const int s = mCount;
        mRay[s] = ray, mW[s] = w;
        for (int i = 0; i < 3; ++i) mC[i][s] = c[i], mG[i][s] = g[i + 1];
        if (++mCount == kCapacity) flush();
    }

    /// Lights the samples appended and adds them to their rays' sums.
    void flush()
    {
        typedef double D4 __attribute__((vector_size(32)));
        typedef std::int64_t L4 __attribute__((vector_size(32)));
        const int n = mCount;
        mCount = 0;
        if (n == 0) return;
        for (int s = n; s < ((n + 3) & ~3); ++s) { // zero lanes, lit as facing the light, not summed
            mRay[s] = mRay[n - 1];                 // a ray whose direction is set
            for (int i = 0; i < 3; ++i) mC[i][s] = 0.0f, mG[i][s] = 0.0f;
        }
        const openvdb::math::Mat3d& m = mM;
        for (int g = 0; g < n; g += 4) {
            F4 q[3];
            for (int i = 0; i < 3; ++i) std::memcpy(&q[i], &mG[i][g], sizeof(F4));
            const D4 gx = __builtin_convertvector(q[0], D4), gy = __builtin_convertvector(q[1], D4),
                     gz = __builtin_convertvector(q[2], D4);
            const D4 x = m(0, 0) * gx + m(0, 1) * gy + m(0, 2) * gz;
            const D4 y = m(1, 0) * gx + m(1, 1) * gy + m(1, 2) * gz;
            const D4 z = m(2, 0) * gx + m(2, 1) * gy + m(2, 2) * gz;
            const D4 sq = x * x + y * y + z * z;
            D4 l = sq;
            for (int i = 0; i < 4; ++i) l[i] = std::sqrt(sq[i]); // vsqrtpd with -fno-math-errno
            // Headlight: light and view both along -ray; two-sided (|N.L|) since the camera sits
            // inside the lumen. A vanishing or non-finite gradient (flat or non-finite data) is
            // lit as if facing the light: never a NaN. (l - l == 0: l is finite.)
            const L4 ok = (l > 1e-20) & (l - l == 0.0);
            D4 dx, dy, dz;
            for (int i = 0; i < 4; ++i) {
                const int r = mRay[g + i];
                dx[i] = mDir[0][r], dy[i] = mDir[1][r], dz[i] = mDir[2][r];
            }
            const D4 dot = x * dx + y * dy + z * dz;
            const D4 absDot = (D4)((L4)dot & ~(L4)D4{-0.0, -0.0, -0.0, -0.0});
            const D4 c = absDot / (ok ? l : 1.0); // std::min(1.0, c) is c < 1 ? c : 1
            const D4 ndl = ok ? (c < 1.0 ? c : 1.0) : 1.0;
            std::memcpy(&mNx[0][g], &x, sizeof(D4)), std::memcpy(&mNx[1][g], &y, sizeof(D4));
            std::memcpy(&mNx[2][g], &z, sizeof(D4)), std::memcpy(&mLen[g], &l, sizeof(D4));
            std::memcpy(&mOriented[g], &ok, sizeof(L4));
            mNdl[g / 4] = __builtin_convertvector(ndl, F4);
        }
        if (mLit) {
            const int groups = (n + 3) / 4;
            F4* spec = mSpec;
            if (mIntegral) { // binaryPower (SpecularPower.h), its exponent loop outermost
                F4* base = mBase;
                for (int g = 0; g < groups; ++g) spec[g] = F4{1, 1, 1, 1}, base[g] = mNdl[g];
                for (unsigned e = unsigned(mSp.shininess); e; e >>= 1) {
                    if (e & 1)
                        for (int g = 0; g < groups; ++g) spec[g] *= base[g];
                    for (int g = 0; g < groups; ++g) base[g] *= base[g];
                }
            } else {
                for (int g = 0; g < groups; ++g)
                    for (int i = 0; i < 4; ++i) spec[g][i] = std::pow(mNdl[g][i], mSp.shininess);
            }
            for (int g = 0; g < groups; ++g) {
                const F4 sp = mSp.specular * spec[g], diffuse = mSp.ambient + mSp.diffuse * mNdl[g];
                for (int i = 0; i < 3; ++i) {
                    F4 col;
                    std::memcpy(&col, &mC[i][4 * g], sizeof(F4));
                    const F4 v = col * diffuse + sp;
                    col = v < 1.0f ? v : 1.0f; // std::min(1.0f, v)
                    std::memcpy(&mC[i][4 * g], &col, sizeof(F4));
                }
            }
        }
        for (int s = 0; s < n; ++s) { // in the order appended: each ray's sample order
            const int r = mRay[s];
            const float w = mW[s];
            if (mNormals && mOriented[s]) {
                const double k = double(w) / mLen[s];
                for (int a = 0; a < 3; ++a) mNormal[r][a] += float(k * mNx[a][s]);
            }
            for (int i = 0; i < 3; ++i) mRgb[r][i] += w * mC[i][s];
        }
    }

    /// A ray's sums after the last flush(): composited colour and weighted normal.
    const float* rgb(int ray) const { return mRgb[ray]; }
    const float* normal(int ray) const { return mNormal[ray]; }

private:
    typedef float F4 __attribute__((vector_size(16)));
    const openvdb::math::Mat3d& mM; ///< index-space gradient -> world-space gradient
    const ShadingParameters& mSp;
    const bool mLit, mNormals, mIntegral;
    int mCount = 0;
    alignas(32) double mDir[3][kRays];
    float mRgb[kRays][3], mNormal[kRays][3];
    // Per sample; lit colours replace the unlit ones in mC.
    int mRay[kCapacity];
    alignas(16) float mW[kCapacity], mC[3][kCapacity], mG[3][kCapacity];
    alignas(32) double mNx[3][kCapacity], mLen[kCapacity];
    alignas(32) std::int64_t mOriented[kCapacity];
    /// Per group of 4 samples: |N.L| as float, its specular power and the powers of it.
    F4 mNdl[kCapacity / 4], mSpec[kCapacity / 4], mBase[kCapacity / 4];
};

} // namespace vdbslab::render_detail
