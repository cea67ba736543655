// vdbslab (internal): a packet of up to 8x8 camera rays of the reference ray caster, set up
// together and given a common start by their beams (included by ReferenceRenderer.cpp).
//
// Set-up: each ray's index-space line, its clip to the data bounds (Kay & Kajiya 1986 slabs) and
// its sample lattice, in structure-of-arrays loops over the packet that the compiler vectorizes
// (two rays per instruction at the x86-64 baseline; one ray at a time these divisions were a
// fifth of a frame). Each value comes from the one-ray operations in their order, so the bits are
// those of a ray set up alone. Start: the beam of the packet, then of its quarters down to 4x4
// rays (2x2 where a beam grew too wide), leaps through the air in front of the wall once for all
// of its rays (RayBeam.h, Reshetov, Soupikov & Hurley 2005).
#pragma once

#include <vdbslab/render/ReferenceRenderer.h>

#include "FastRounding.h"
#include "RayBeam.h"
#include "SkipStructure.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace vdbslab::render_detail {

/// Isa: the instruction set this copy is built for (InstructionSet.h).
template <class Isa> struct RayPacket
{
    static constexpr int kSide = 8, kLeaf = 4, kRays = kSide * kSide;

    struct Ray
    {
        CameraRay ray;
        openvdb::Vec3d o, d;              ///< index-space origin and direction
        double tNear = 0, t0 = 0, t1 = 0; ///< lattice origin, clipped range
        long kBegin = 0, kEnd = 0;        ///< lattice samples in the range
        double tFirst = 0;                ///< its depth
        double tBeam = -INFINITY;         ///< every sample of the ray before it is transparent
        bool inside = false;              ///< it meets the data bounds
    };

    int x0 = 0, y0 = 0, w = 0, h = 0; ///< the packet's pixels [x0, x0 + w) x [y0, y0 + h)
    Ray ray[kRays];                   ///< by slot (y - y0) * kSide + (x - x0)
    int slot[kRays];                  ///< the slot of the k-th ray, rows top to bottom
    /// Per k: RayContext's lattice a = o + tNear d, s = step d and invS = 1 / s (0 where s = 0).
    alignas(16) double la[3][kRays], ls[3][kRays], li[3][kRays];

    /// The rays, w * h.
    int count() const { return w * h; }
    /// The k-th ray (k < count()).
    const Ray& at(int k) const { return ray[slot[k]]; }

    /// Sets up the rays of pixels [px, x1) x [py, y1) (at most kSide each way).
    void setUp(const ReferenceRenderer::RaySource& rays, int px, int py, int x1, int y1,
               const openvdb::math::Mat4d& worldToIndex, const openvdb::BBoxd& indexBounds, double step)
    {
        x0 = px, y0 = py, w = x1 - px, h = y1 - py;
        int n = 0;
        alignas(16) double O[3][kRays], W[3][kRays], D[3][kRays], T0[kRays], T1[kRays], TN[kRays],
            miss[kRays];
        for (int y = py; y < y1; ++y) {
            CameraRay row[kSide];
            rays.rayRow(px, y, w, row);
            for (int x = px; x < x1; ++x, ++n) {
                Ray& r = ray[(y - py) * kSide + (x - px)];
                r.ray = row[x - px];
                // A pinhole's rays share their origin: its transform is the previous ray's when
                // the bits are the same.
                if (std::memcmp(&r.ray.origin, &mLastOrigin, sizeof(mLastOrigin)) != 0)
                    mLastOrigin = r.ray.origin, mLastO = worldToIndex.transform(r.ray.origin);
                r.o = mLastO;
                r.tBeam = -INFINITY;
                r.tNear = std::isnan(r.ray.tLattice) ? r.ray.tMin : r.ray.tLattice;
                slot[n] = (y - py) * kSide + (x - px);
                for (int a = 0; a < 3; ++a) O[a][n] = r.o[a], W[a][n] = r.ray.direction[a];
                T0[n] = r.ray.tMin, T1[n] = r.ray.tMax, TN[n] = r.tNear, miss[n] = 0.0;
            }
        }
        // Index-space directions: Mat4d::transform3x3's sums, in its order.
        const double* m = worldToIndex.asPointer();
        for (int a = 0; a < 3; ++a)
            for (int k = 0; k < n; ++k) D[a][k] = W[0][k] * m[a] + W[1][k] * m[4 + a] + W[2][k] * m[8 + a];
        for (int k = 0; k < n; ++k) ray[slot[k]].d = openvdb::Vec3d(D[0][k], D[1][k], D[2][k]);
        const bool bounded = !indexBounds.empty();
        if (bounded)
            for (int a = 0; a < 3; ++a) {
                const double lo = indexBounds.min()[a], hi = indexBounds.max()[a];
                for (int k = 0; k < n; ++k) {
                    // An axis the ray is parallel to (d = 0: ta, tb infinite or NaN, unused) only
                    // tells whether it misses.
                    const double o = O[a][k], d = D[a][k];
                    const double ta = (lo - o) / d, tb = (hi - o) / d;
                    const double tIn = ta > tb ? tb : ta, tOut = ta > tb ? ta : tb;
                    // Bitwise, not short-circuit: every comparison is made, so the loop has no
                    // branches to keep it from vectorizing.
                    const bool flat = d == 0.0;
                    miss[k] = (flat & ((o < lo) | (o > hi))) ? 1.0 : miss[k];
                    T0[k] = (!flat & (T0[k] < tIn)) ? tIn : T0[k];   // std::max(t0, tIn)
                    T1[k] = (!flat & (tOut < T1[k])) ? tOut : T1[k]; // std::min(t1, tOut)
                }
            }
        alignas(16) double QB[kRays], QE[kRays];
        for (int k = 0; k < n; ++k) QB[k] = (T0[k] - TN[k]) / step, QE[k] = (T1[k] - TN[k]) / step;
        for (int a = 0; a < 3; ++a) {
            for (int k = 0; k < n; ++k)
                la[a][k] = O[a][k] + TN[k] * D[a][k], ls[a][k] = step * D[a][k], li[a][k] = 1.0 / ls[a][k];
            for (int k = 0; k < n; ++k) li[a][k] = ls[a][k] != 0.0 ? li[a][k] : 0.0;
        }
        for (int k = 0; k < n; ++k) {
            Ray& r = ray[slot[k]];
            r.t0 = T0[k], r.t1 = T1[k];
            r.inside = bounded && miss[k] == 0.0 && T0[k] < T1[k];
            if (!r.inside) continue;
            r.kBegin = ceilToLong(QB[k]);
            r.kEnd = std::max(r.kBegin, ceilToLong(QE[k]));
            r.tFirst = r.tNear + double(r.kBegin) * step;
        }
    }

    /// Sets each inside ray's tBeam: the end of the beam of its leaf.
    void startFromBeams(const ReferenceRenderer::SkipStructure& skip) { beams(skip, 0, 0, kSide, -INFINITY); }

private:
    /// Beams of the square [bx, bx + size) x [by, by + size) of the packet (clipped to w x h),
    /// each from where its parent's ended.
    void beams(const ReferenceRenderer::SkipStructure& skip, int bx, int by, int size, double tFrom)
    {
        openvdb::Vec3d bo[kRays], bd[kRays];
        int inside = 0;
        double tStart = INFINITY, tEnd = -INFINITY;
        for (int y = by; y < std::min(h, by + size); ++y)
            for (int x = bx; x < std::min(w, bx + size); ++x) {
                const Ray& r = ray[y * kSide + x];
                if (!r.inside) continue;
                bo[inside] = r.o, bd[inside] = r.d, ++inside;
                tStart = std::min(tStart, r.tFirst), tEnd = std::max(tEnd, r.t1);
            }
        if (inside == 0) return;
        const double t0 = std::max(tFrom, tStart);
        double t = t0;
        bool tooWide = false;
        if (inside > 1) t = RayBeam::around(bo, bd, inside).transparentUntil(skip, t0, tEnd, &tooWide);
        // Narrower beams where this one grew too wide on the way; one too wide from its start
        // (parallel rays spread over more than a cell) is left to the rays.
        if (size > kLeaf || (tooWide && t > t0 && size > 2)) {
            const int half = size / 2;
            for (int q = 0; q < 4; ++q) beams(skip, bx + (q & 1) * half, by + (q >> 1) * half, half, t);
            return;
        }
        for (int y = by; y < std::min(h, by + size); ++y)
            for (int x = bx; x < std::min(w, bx + size); ++x) ray[y * kSide + x].tBeam = t;
    }

    /// The last ray origin transformed and its image (kept from packet to packet of a tile).
    openvdb::Vec3d mLastOrigin{NAN}, mLastO{NAN};
};

} // namespace vdbslab::render_detail
