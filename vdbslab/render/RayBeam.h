// vdbslab (internal): one common start for a packet of rays, by traversing their bounding beam.
//
// Reshetov, Soupikov & Hurley, "Multi-level ray tracing algorithm", SIGGRAPH 2005, §3 (entry
// point search): a bundle of coherent rays is traversed once, as the volume that bounds it, to
// the first place where any of its rays may meet something; every ray then starts there. Here
// that "something" is a sample the SkipStructure cannot prove transparent. Every ray i of a
// packet is o_i + t d_i in index space (t: world distance along the unit world direction), so per
// axis |p_i(t) - p_c(t)| <= alpha + t * delta around a centre line p_c(t) = o_c + t d_c: the beam
// is a box whose half-width grows linearly with t. It leaps through the same transparent cubes
// as one ray does (proximity clouds of blocks and, inside stored blocks, of cells), but only as
// far as the whole box stays inside them. So every sample a ray skips before the beam's end is
// one its own march would have skipped too: the images and the classified sample counts do not
// change, while the packet shares the leaps and cell tests of the air in front of the wall.
#pragma once

#include "SkipStructure.h"

#include <algorithm>
#include <cmath>

namespace vdbslab::render_detail {

struct RayBeam
{
    double o[3] = {0, 0, 0}, d[3] = {0, 0, 0};         ///< centre line, index space
    double alpha[3] = {0, 0, 0}, delta[3] = {0, 0, 0}; ///< half-width alpha + t * delta per axis

    /// The beam around n rays (index-space origins and directions, the same t for all).
    static RayBeam around(const openvdb::Vec3d* origins, const openvdb::Vec3d* directions, int n)
    {
        RayBeam b;
        for (int a = 0; a < 3; ++a) {
            double olo = INFINITY, ohi = -INFINITY, dlo = INFINITY, dhi = -INFINITY;
            for (int i = 0; i < n; ++i) {
                olo = std::min(olo, origins[i][a]), ohi = std::max(ohi, origins[i][a]);
                dlo = std::min(dlo, directions[i][a]), dhi = std::max(dhi, directions[i][a]);
            }
            b.o[a] = 0.5 * (olo + ohi), b.d[a] = 0.5 * (dlo + dhi);
            // Rounding of the centre and of each ray's own sample positions is covered by the
            // relative widening here and the 1e-4 voxel margin of the cubes.
            b.alpha[a] = 0.5 * (ohi - olo) * (1.0 + 1e-9) + 1e-9 * std::abs(b.o[a]);
            b.delta[a] = 0.5 * (dhi - dlo) * (1.0 + 1e-9) + 1e-12;
        }
        return b;
    }

    /// The largest t found such that every point of every ray of the beam with parameter in
    /// [tStart, t) is provably transparent (tStart when there is none; at most tEnd). `tooWide`
    /// (optional) tells whether it stopped because the box grew too wide, where narrower beams
    /// of fewer rays may go on.
    ///
    /// Why it holds: the box, widened by a margin for the rays' own rounding, is kept narrower
    /// than one cell, so every cell it overlaps holds one of its 8 corners. Each corner lies in a
    /// transparent cube of cells (a block cube of mask-0 blocks, or a cell cube of clear cells of a
    /// stored block) until it leaves that cube, so until the first corner leaves its cube the
    /// whole box is transparent. Then the corners' cubes are looked up again.
    double transparentUntil(const ReferenceRenderer::SkipStructure& skip, double tStart, double tEnd,
                            bool* tooWide = nullptr, int maxSteps = 256) const
    {
        if (tooWide) *tooWide = false;
        constexpr double kMargin = 1e-4; // voxels: covers rounding of the rays' sample positions
        double t = tStart;
        for (int n = 0; n < maxSteps && t < tEnd; ++n) {
            double tNext = tEnd;
            for (int a = 0; a < 3; ++a) {
                const double w = alpha[a] + kMargin + t * delta[a];
                if (!(w < 0.5)) { // the 8 corners would no longer cover the box
                    if (tooWide) *tooWide = true;
                    return t;
                }
                if (delta[a] > 0.0) tNext = std::min(tNext, (0.5 - alpha[a] - kMargin) / delta[a]);
            }
            // The box's faces: lower and upper corner lines per axis.
            double base[2][3], speed[2][3];
            for (int a = 0; a < 3; ++a) {
                base[0][a] = o[a] - (alpha[a] + kMargin), speed[0][a] = d[a] - delta[a];
                base[1][a] = o[a] + (alpha[a] + kMargin), speed[1][a] = d[a] + delta[a];
            }
            int cubes = 0,
                sides[8] = {0}; // per cube: bit (2a + s) when it holds a corner on side s of axis a
            double cubeLo[8][3], cubeHi[8][3];
            for (int corner = 0; corner < 8; ++corner) {
                double q[3];
                for (int a = 0; a < 3; ++a) {
                    const int side = (corner >> a) & 1;
                    q[a] = base[side][a] + t * speed[side][a];
                    if (!(std::abs(q[a]) < 1e9)) return t;
                }
                int in = -1; // a cube found for an earlier corner that holds this one
                for (int k = 0; k < cubes && in < 0; ++k)
                    if (q[0] >= cubeLo[k][0] && q[0] < cubeHi[k][0] && q[1] >= cubeLo[k][1] &&
                        q[1] < cubeHi[k][1] && q[2] >= cubeLo[k][2] && q[2] < cubeHi[k][2])
                        in = k;
                if (in < 0) {
                    if (!transparentCube(skip, q, cubeLo[cubes], cubeHi[cubes])) return t;
                    in = cubes++;
                }
                for (int a = 0; a < 3; ++a) sides[in] |= 1 << (2 * a + ((corner >> a) & 1));
            }
            // Until a corner leaves its cube: per cube and axis only the corners ahead (upper
            // side when moving up) can leave first; upper corners are also the faster ones.
            for (int k = 0; k < cubes; ++k)
                for (int a = 0; a < 3; ++a) {
                    const int up = (sides[k] >> (2 * a + 1)) & 1 ? 1 : 0,
                              down = (sides[k] >> (2 * a)) & 1 ? 0 : 1;
                    if (speed[up][a] > 0.0)
                        tNext = std::min(tNext, (cubeHi[k][a] - base[up][a]) / speed[up][a]);
                    if (speed[down][a] < 0.0)
                        tNext = std::min(tNext, (cubeLo[k][a] - base[down][a]) / speed[down][a]);
                }
            // A corner on a face (rounding): move on by far less than the margin, which the box
            // just checked covers.
            const double nudge =
                1e-6 / (std::abs(d[0]) + std::abs(d[1]) + std::abs(d[2]) + delta[0] + delta[1] + delta[2]);
            t = std::max(tNext, t + nudge);
        }
        return std::min(t, tEnd);
    }

    /// The transparent cube of cells holding point q (index space), if there is one: the cube of
    /// mask-0 blocks within its block's distance - 1, or in a stored block the cube of clear cells
    /// within its cell's distance - 1. Out of line: see RayContext::leapTo().
    [[gnu::noinline]] static bool transparentCube(const ReferenceRenderer::SkipStructure& skip,
                                                  const double* q, double* lo, double* hi)
    {
        const int c[3] = {floorToInt(q[0]), floorToInt(q[1]), floorToInt(q[2])};
        const int b[3] = {c[0] >> 3, c[1] >> 3, c[2] >> 3};
        const long bi = skip.blockIndex(b[0], b[1], b[2]);
        if (bi < 0) return false;
        if (skip.mask(bi) == 0) {
            ReferenceRenderer::SkipStructure::blockCube(b, skip.distance(bi), lo, hi);
            return true;
        }
        const int slot = skip.slot(bi);
        if (slot < 0) return false; // unstored: only brick bits, left to the rays
        const int cd = skip.store().distances(slot)[BlockStore::cellIndex(c[0] & 7, c[1] & 7, c[2] & 7)];
        if (cd == 0) return false;
        BlockStore::cellCube(c, cd, lo, hi);
        return true;
    }
};

} // namespace vdbslab::render_detail
