// vdbslab (internal): one ray of the exact reference ray caster (included by ReferenceRenderer.cpp).
//
// Emission-absorption front-to-back compositing on a lattice fixed per ray (Levoy 1988), early
// ray termination (Levoy 1990), and exact empty-space skipping by the SkipStructure: proximity-
// cloud leaps over blocks whose mask is zero (Cohen & Sheffer 1994) and, inside occupied blocks,
// over cubes of transparent trilinear cells (BlockStore cell distances), or one occupancy bit per
// 2^3 brick (unstored blocks). Skipping
// only decides which lattice samples are evaluated, and every skipped sample provably classifies
// zero, so the composited sums are the same floats as the exhaustive march.
#pragma once

#include <vdbslab/render/ReferenceRenderer.h>

#include "BlockStore.h"
#include "LightingBatch.h"
#include "SkipStructure.h"
#include "TrilinearSampler.h"

#include <algorithm>
#include <climits>
#include <cmath>

namespace vdbslab {

using render_detail::BlockStore;
using render_detail::floorToInt;
using render_detail::TrilinearSampler;
using render_detail::V4;

/// Everything one ray needs: its index-space line, the sample lattice and the accumulators.
/// Sample k lies at t_k = tNear + k * step (depth) and at index position p_k = a + k * s with
/// a = o + tNear * d and s = step * d (o, d: the index-space image of the world ray).
template <class Isa> struct ReferenceRenderer::RayContext
{
    const ReferenceRenderer& r;
    TrilinearSampler& sampler;
    const SkipStructure* skip; ///< null: exhaustive march from the tree only
    openvdb::Vec3d o, d;
    double tNear, step, tClip0;
    float stepRatio, termination;
    /// Set before a march: a = o + tNear d, s = step d, invS = 1 / s (0 where s = 0).
    double a[3], s[3], invS[3];

    // A constructor rather than aggregate initialisation: that zeroes the whole struct first
    // (a rep stos per ray, 2 % of a frame), while these members are all set here or before use.
    RayContext(const ReferenceRenderer& renderer, TrilinearSampler& trilinear,
               const SkipStructure* skipStructure, const openvdb::Vec3d& origin,
               const openvdb::Vec3d& direction, double latticeOrigin, double stepMm, double clip0,
               float stepRatioK, float terminationAlpha)
        : r(renderer), sampler(trilinear), skip(skipStructure), o(origin), d(direction), tNear(latticeOrigin),
          step(stepMm), tClip0(clip0), stepRatio(stepRatioK), termination(terminationAlpha)
    {
    }
    /// The skipping march's place and the look-ups of the block it is in.
    struct MarchState
    {
        long k = 0;
        int cur[3] = {INT_MIN, INT_MIN, INT_MIN};
        std::uint64_t mask = ~std::uint64_t(0);
        int dist = 0;
        const V4* vox = nullptr;
        const std::uint8_t* cellDist = nullptr;
        float uniform = NAN; ///< the block's constant value (SkipStructure::uniformValue), if any
    };
    /// The skipping march's state, kept after it ends (null before it starts): densityAt()
    /// reuses the look-ups of the block it is in.
    MarchState state;
    const MarchState* march = nullptr;
    long kBegin = 0, kEnd = 0;
    float rgb[3] = {0, 0, 0}, alpha = 0;
    float depth = Image::kNoHit; ///< set by the refinement after the march
    /// The first shaded sample and the march's last transparent one then, which refineBegin()
    /// reads after the march.
    long hitK = -1;
    float hitV = NAN;
    long hitLastK = LONG_MIN;
    float hitLastV = NAN;
    /// A refinement between its stages: the bracket, the regula falsi position and its density.
    struct Refinement
    {
        double tLo, tHi, tm;
        float vLo, vHi, edge, vm;
        bool pending;
    };
    Refinement refine{0, 0, 0, 0, 0, 0, 0, false};
    bool terminated = false;
    /// The last transparent lattice sample evaluated and its density: the first hit's lower
    /// bracket end when it is the sample just before the hit (both marches evaluate it at the
    /// same position, so reusing it keeps skipping and exhaustive equal bit for bit).
    long lastK = LONG_MIN;
    float lastV = NAN;
    std::uint64_t samples = 0, shaded = 0, leaps = 0, cellTests = 0;
    /// Where shaded samples go for their lighting (LightingBatch.h; null without shading and
    /// normals: rgb sums the unlit colours) and this ray's index there. composite() adds each
    /// sample's opacity at once, since the march's termination needs it; with a batch rgb stays
    /// 0 and the batch holds the ray's colour.
    render_detail::LightingBatch<Isa>* lighting = nullptr;
    int lightingRay = 0;

    /// Interpolated {density, gx, gy, gz} from the tree (the definition the store reproduces):
    /// density by TrilinearSampler, gradient by interpolating the per-voxel central differences.
    V4 treeSample(double px, double py, double pz, bool gradient)
    {
        V4 out = {sampler.sample(px, py, pz), 0.0f, 0.0f, 0.0f};
        if (!gradient) return out;
        const int i = floorToInt(px), j = floorToInt(py), l = floorToInt(pz);
        V4 c[8];
        for (int n = 0; n < 8; ++n) {
            const int x = i + (n >> 2), y = j + ((n >> 1) & 1), z = l + (n & 1);
            c[n] =
                V4{0.0f,
                   render_detail::centralDifference(sampler.value(x + 1, y, z), sampler.value(x - 1, y, z)),
                   render_detail::centralDifference(sampler.value(x, y + 1, z), sampler.value(x, y - 1, z)),
                   render_detail::centralDifference(sampler.value(x, y, z + 1), sampler.value(x, y, z - 1))};
        }
        const V4 g =
            render_detail::trilinear4(c, float(px - double(i)), float(py - double(j)), float(pz - double(l)));
        out[1] = g[1], out[2] = g[2], out[3] = g[3];
        return out;
    }

    /// The density at t (block store when the block is stored, else the tree: the same bits).
    float densityAt(double t) { return densityAt(o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]); }

    /// The density at index position (px, py, pz).
    float densityAt(double px, double py, double pz)
    {
        if (skip) {
            const int i = floorToInt(px), j = floorToInt(py), l = floorToInt(pz);
            const V4* vox = nullptr;
            if (march && march->vox && (i >> 3) == march->cur[0] && (j >> 3) == march->cur[1] &&
                (l >> 3) == march->cur[2]) {
                vox = march->vox;
            } else {
                const long b = skip->blockIndex(i >> 3, j >> 3, l >> 3);
                const int slot = b < 0 ? -1 : skip->slot(b);
                if (slot >= 0) {
                    vox = skip->store().voxels(slot);
                } else {
                    const float u = b < 0 ? NAN : skip->uniformValue(b);
                    if (u == u) return u; // the tree's value there, exactly
                }
            }
            if (vox)
                return BlockStore::sample(vox, i & 7, j & 7, l & 7, float(px - double(i)),
                                          float(py - double(j)), float(pz - double(l)))[0];
        }
        return sampler.sample(px, py, pz);
    }

    /// Non-zero opacity at density v (exactly opacity(v) > 0, cheaply for zero-interval values).
    bool opaqueAt(float v) const
    {
        openvdb::math::Vec4<float> c;
        return r.mTf.classify(v, c);
    }

    /// The first hit's depth: the first point of the ray with non-zero opacity before its first
    /// shaded lattice sample k (depth tHi, density vHi): in (t_{k-1}, tHi], or (tClip0, tHi] when
    /// sample k - 1 lies before the clipped range. Along a bracket of one step the interpolated
    /// density is close to linear, so one regula falsi step on it against the edge of the
    /// zero-opacity interval that holds the lower end's density, then the secant on the narrowed
    /// bracket, finds the edge within 0.002 mm on average (docs/reference-renderer.md); that
    /// costs 1-2 density samples (the lower end is usually the march's previous sample) instead
    /// of bisection's 6. Bisection (5 halvings: step / 32) remains for the cases without such an
    /// edge (a NaN end, an end classified zero only by rounding).
    ///
    /// In three stages, refineBegin(), refineSample() and refineEnd(), so that a packet's rays
    /// run each stage in turn (ReferenceTile.h): one ray's refinement is a chain of dependent
    /// operations (secant, density sample, classification, secant) that waits on itself, while
    /// the rays' chains of one stage are independent and overlap. Each ray's operations are the
    /// same in the same order as refining it alone.

    /// Up to the regula falsi step's position (or the whole refinement where it needs none).
    [[gnu::noinline]] void refineBegin() // out of line: see leapTo()
    {
        if (hitK < 0) return;
        const long k = hitK;
        double tLo = tNear + double(k - 1) * step, tHi = tNear + double(k) * step;
        float vLo;
        const float vHi = hitV;
        if (tLo < tClip0)
            tLo = tClip0, vLo = densityAt(tLo);
        else if (hitLastK == k - 1)
            vLo = hitLastV;
        else
            vLo = densityAt(a[0] + double(k - 1) * s[0], a[1] + double(k - 1) * s[1],
                            a[2] + double(k - 1) * s[2]);
        if (opaqueAt(vLo)) {
            depth = float(tLo);
            return;
        }
        float edge = NAN;
        if (std::isfinite(vLo) && std::isfinite(vHi))
            for (const auto& z : r.mTf.zeroOpacityIntervals())
                if (vLo >= z.first && vLo <= z.second)
                    edge = vHi > z.second ? z.second : (vHi < z.first ? z.first : NAN);
        if (std::isfinite(edge)) {
            const double tm = tLo + (tHi - tLo) * secant(edge, vLo, vHi, 0.01, 0.99);
            refine = Refinement{tLo, tHi, tm, vLo, vHi, edge, NAN, true};
            return;
        }
        for (int i = 0; i < 5; ++i) {
            const double tm = 0.5 * (tLo + tHi);
            if (opaqueAt(densityAt(tm)))
                tHi = tm;
            else
                tLo = tm;
        }
        depth = float(tHi);
    }
    /// The density at the regula falsi step's position.
    void refineSample()
    {
        if (refine.pending) refine.vm = densityAt(refine.tm);
    }
    /// The narrowed bracket and the secant on it.
    void refineEnd()
    {
        if (!refine.pending) return;
        Refinement& h = refine;
        h.pending = false;
        if (opaqueAt(h.vm))
            h.tHi = h.tm, h.vHi = h.vm;
        else
            h.tLo = h.tm, h.vLo = h.vm;
        depth = float(h.tLo + (h.tHi - h.tLo) * secant(h.edge, h.vLo, h.vHi, 0.0, 1.0));
    }
    /// Where the line through densities vLo, vHi (bracket ends 0, 1) meets `edge`, clamped to
    /// [lo, hi]; the midpoint where that is not finite (non-finite densities met on the way).
    static double secant(float edge, float vLo, float vHi, double lo, double hi)
    {
        const double f = double(edge - vLo) / double(vHi - vLo);
        return std::isfinite(f) ? std::clamp(f, lo, hi) : 0.5;
    }

    /// Classifies, shades and composites sample k of density `v`; `gradient()` yields the
    /// interpolated index-space gradient in lanes 1..3. True once the ray terminates.
    template <class GradientFn> bool composite(long k, float v, const GradientFn& gradient)
    {
        ++samples;
        openvdb::math::Vec4<float> c;
        if (!r.mTf.classify(v, c)) {
            lastK = k, lastV = v;
            return false;
        }
        ++shaded;
        const float alphaK = TransferFunction::correctOpacity(c[3], stepRatio);
        if (hitK < 0) hitK = k, hitV = v, hitLastK = lastK, hitLastV = lastV;
        const float w = (1.0f - alpha) * alphaK;
        if (lighting) {
            lighting->add(lightingRay, w, c, gradient());
        } else {
            rgb[0] += w * c[0], rgb[1] += w * c[1], rgb[2] += w * c[2];
        }
        alpha += w;
        if (alpha >= termination) terminated = true;
        return terminated;
    }

    /// Every lattice sample from the tree (the exactness baseline).
    void marchExhaustive()
    {
        for (long k = kBegin; k < kEnd; ++k) {
            const double px = a[0] + double(k) * s[0], py = a[1] + double(k) * s[1],
                         pz = a[2] + double(k) * s[2];
            const V4 v = treeSample(px, py, pz, false);
            if (composite(k, v[0], [&] { return treeSample(px, py, pz, true); })) return;
        }
    }

    /// First lattice index at or past the exit of the cube [lo, hi) (index space) that the ray
    /// is inside at sample k, planes moved inward by `shrink` (never before k + 1).
    // Kept out of line, as refineBegin() and RayBeam's transparentCube(): GCC 12 inlined all
    // three into the march loops, and the frame is 1.5 % faster without (Clang, which keeps them
    // out of line, built the caster 3 % faster); the same arithmetic, so the same bits.
    [[gnu::noinline]] long leapTo(long k, const double* lo, const double* hi, double shrink) const
    {
        double kx = INFINITY;
        for (int i = 0; i < 3; ++i) {
            if (s[i] > 0.0)
                kx = std::min(kx, (hi[i] - shrink - a[i]) * invS[i]);
            else if (s[i] < 0.0)
                kx = std::min(kx, (lo[i] + shrink - a[i]) * invS[i]);
        }
        if (!(kx < double(kEnd))) return kEnd;
        if (!(kx > double(k))) return k + 1;
        return render_detail::ceilToLong(kx);
    }

    /// Past the cube of blocks within `dist - 1` of block b (all mask 0, transparent up to one
    /// voxel beyond: rounding of the exit needs no margin).
    long leapBlocks(long k, const int* b, int dist) const
    {
        double lo[3], hi[3];
        SkipStructure::blockCube(b, dist, lo, hi);
        return leapTo(k, lo, hi, 0.0);
    }

    /// Past the cube of cells within `dist - 1` of cell c (every cell transparent, nothing beyond:
    /// the exit planes move 1e-4 voxel inward so that no rounded sample position escapes it).
    long leapCells(long k, const int* c, int dist) const
    {
        double lo[3], hi[3];
        BlockStore::cellCube(c, dist, lo, hi);
        return leapTo(k, lo, hi, 1e-4);
    }

    /// One step of the skipping march from st.k: a leap or one lattice sample. False once the
    /// ray is done (past kEnd, or terminated).
    VDBSLAB_ALWAYS_INLINE bool stepSkipping(MarchState& st)
    {
        if (st.k >= kEnd) return false;
        const SkipStructure& sk = *skip;
        const long k = st.k;
        const double px = a[0] + double(k) * s[0], py = a[1] + double(k) * s[1], pz = a[2] + double(k) * s[2];
        const int i = floorToInt(px), j = floorToInt(py), l = floorToInt(pz);
        const int b[3] = {i >> 3, j >> 3, l >> 3};
        if (b[0] != st.cur[0] || b[1] != st.cur[1] || b[2] != st.cur[2]) {
            st.cur[0] = b[0], st.cur[1] = b[1], st.cur[2] = b[2];
            const long bi = sk.blockIndex(b[0], b[1], b[2]);
            const int slot = bi < 0 ? -1 : sk.slot(bi);
            st.mask = bi < 0 ? ~std::uint64_t(0) : sk.mask(bi);
            st.dist = bi < 0 ? 0 : sk.distance(bi);
            st.vox = slot < 0 ? nullptr : sk.store().voxels(slot);
            st.cellDist = slot < 0 ? nullptr : sk.store().distances(slot);
            st.uniform = bi < 0 ? NAN : sk.uniformValue(bi); // NaN for stored (leaf) blocks
        }
        if (st.mask == 0) {
            st.k = leapBlocks(k, b, st.dist);
            ++leaps;
            return true;
        }
        ++cellTests;
        const int lx = i & 7, ly = j & 7, lz = l & 7;
        if (st.vox) {
            const int cd = st.cellDist[BlockStore::cellIndex(lx, ly, lz)];
            if (cd == 0) {
                const V4 v = BlockStore::sample(st.vox, lx, ly, lz, float(px - double(i)),
                                                float(py - double(j)), float(pz - double(l)));
                if (composite(k, v[0], [&] { return v; })) return false;
            } else { // cd >= 1: this cell (and any within cd - 1) is transparent
                const int c[3] = {i, j, l};
                st.k = leapCells(k, c, cd);
                ++leaps;
                return true;
            }
        } else if ((st.mask >> SkipStructure::brickBit(lx >> 1, ly >> 1, lz >> 1)) & 1) {
            if (st.uniform == st.uniform) { // the tree path's density and its exactly zero gradient
                const V4 v = {st.uniform, 0.0f, 0.0f, 0.0f};
                if (composite(k, st.uniform, [&] { return v; })) return false;
            } else {
                const V4 v = treeSample(px, py, pz, false);
                if (composite(k, v[0], [&] { return treeSample(px, py, pz, true); })) return false;
            }
        }
        st.k = k + 1;
        return true;
    }

    /// The skipping march: the same samples as marchExhaustive less provably transparent ones.
    void marchSkipping()
    {
        state.k = kBegin;
        march = &state;
        while (stepSkipping(state)) {
        }
    }

    /// The skipping marches of two rays, step by step in turn. Each step waits on its own ray's
    /// previous one (the sample position, the block and cell look-ups, the opacity the
    /// termination tests), and one ray's march leaves the core mostly waiting; two independent
    /// chains side by side fill it. Each ray's own operations and their order are unchanged.
    static void marchSkippingPair(RayContext& r0, RayContext& r1)
    {
        MarchState &s0 = r0.state, &s1 = r1.state;
        s0.k = r0.kBegin, s1.k = r1.kBegin;
        r0.march = &s0, r1.march = &s1;
        bool on0 = true, on1 = true;
        while (on0 && on1) on0 = r0.stepSkipping(s0), on1 = r1.stepSkipping(s1);
        while (on0) on0 = r0.stepSkipping(s0);
        while (on1) on1 = r1.stepSkipping(s1);
    }
};

} // namespace vdbslab
