// Small synthetic CT volumes for segmentation and asset tests (built in code, exact geometry).
#pragma once

#include <vdbslab/Volume.h>

#include <cmath>

namespace vdbslab::test {

/// A body (soft tissue, 40 HU) inside outside air, holding a straight air tube along k of radius
/// `tubeRadius` voxels centred in the volume, and (optionally) a compact "lung" ball of radius
/// `lungRadius` near the top. Anisotropic spacing is allowed. The tube runs over n / 8 <= k <=
/// `tubeLast` (-1: n - 1 - n / 8; n - 1: out through the volume's face), except [tubeGapBegin, tubeGapEnd).
inline CtVolume bodyWithTube(int n, double tubeRadius, double lungRadius,
                             const openvdb::Vec3d& spacing = {1, 1, 1}, int tubeGapBegin = -1,
                             int tubeGapEnd = -1, int tubeLast = -1)
{
    CtVolume v;
    v.dims = openvdb::Coord(n, n, n);
    v.hu.assign(v.voxelCount(), 40.0f);
    v.indexToWorld = makeIndexToWorld(spacing, openvdb::Vec3d(-10, 20, 30));
    v.source = "synthetic";
    const double c = (n - 1) / 2.0;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                float& h = v.hu[v.offset(i, j, k)];
                const double bx = (i - c) / (0.45 * n), by = (j - c) / (0.45 * n);
                if (bx * bx + by * by > 1.0) h = -1000.0f; // outside air touching the border
                const double ti = i - (c - n * 0.18), tj = j - c;
                const bool inTubeZ = k >= n / 8 && k <= (tubeLast < 0 ? n - 1 - n / 8 : tubeLast) &&
                                     !(k >= tubeGapBegin && k < tubeGapEnd);
                if (inTubeZ && ti * ti + tj * tj <= tubeRadius * tubeRadius) h = -1000.0f;
                const double li = i - (c + n * 0.18), lj = j - c, lk = k - (n * 0.7);
                if (lungRadius > 0 && li * li + lj * lj + lk * lk <= lungRadius * lungRadius) h = -870.0f;
            }
    return v;
}

} // namespace vdbslab::test
