// Fluid components without a level are bone (see FluidLevels.h). Hand-written because OpenVDB's
// segmentation works on grids, and a dense mask of 1-2 % set voxels labelled voxel by voxel cost
// 0.5 s at 384^3 (a 4-byte label per voxel, page-faulted in and scanned twice); runs cost a few
// bytes per run of fluid in a row.
#include "segment/FluidLevels.h"

#include "segment/ConnectedComponents.h"

#include <cmath>
#include <cstring>

namespace vdbslab {

namespace {

struct FluidRun
{
    std::uint32_t begin, end; ///< i range [begin, end) within the row
};

} // namespace

std::uint64_t removeFluidWithoutALevel(std::vector<std::uint8_t>& fluid,
                                       const std::vector<std::uint8_t>& nearAir, const openvdb::Coord& dims)
{
    const std::size_t nx = std::size_t(dims.x()), ny = std::size_t(dims.y()),
                      rows = ny * std::size_t(dims.z());
    // The runs of each row (row = j + ny k), in order; rowStart[r] .. rowStart[r + 1].
    std::vector<FluidRun> runs;
    std::vector<std::size_t> rowStart(rows + 1, 0);
    for (std::size_t r = 0; r < rows; ++r) {
        rowStart[r] = runs.size();
        const std::uint8_t* row = fluid.data() + r * nx;
        for (std::size_t i = 0; i < nx;) {
            if (!row[i]) {
                ++i;
                continue;
            }
            const std::size_t b = i;
            while (i < nx && row[i]) ++i;
            runs.push_back({std::uint32_t(b), std::uint32_t(i)});
        }
    }
    rowStart[rows] = runs.size();
    if (runs.empty()) return 0;

    // Runs of adjacent rows (j - 1, and k - 1) that share an i are 6-connected.
    UnionFind uf(runs.size());
    const auto uniteOverlapping = [&](std::size_t r, std::size_t q) {
        std::size_t a = rowStart[r], b = rowStart[q];
        while (a < rowStart[r + 1] && b < rowStart[q + 1]) {
            if (runs[a].begin < runs[b].end && runs[b].begin < runs[a].end)
                uf.unite(std::uint32_t(a), std::uint32_t(b));
            if (runs[a].end < runs[b].end)
                ++a;
            else
                ++b;
        }
    };
    for (std::size_t r = 0; r < rows; ++r) {
        if (r % ny) uniteOverlapping(r, r - 1);
        if (r >= ny) uniteOverlapping(r, r - ny);
    }

    std::vector<std::uint64_t> voxels(runs.size(), 0), contact(runs.size(), 0);
    for (std::size_t r = 0; r < rows; ++r)
        for (std::size_t a = rowStart[r]; a < rowStart[r + 1]; ++a) {
            const std::uint32_t root = uf.find(std::uint32_t(a));
            voxels[root] += runs[a].end - runs[a].begin;
            const std::uint8_t* near = nearAir.data() + r * nx;
            for (std::uint32_t i = runs[a].begin; i < runs[a].end; ++i) contact[root] += near[i] != 0;
        }
    std::uint64_t cleared = 0;
    for (std::size_t r = 0; r < rows; ++r)
        for (std::size_t a = rowStart[r]; a < rowStart[r + 1]; ++a) {
            const std::uint32_t root = uf.find(std::uint32_t(a));
            const double v = double(voxels[root]);
            if (double(contact[root]) >= kMinFluidLevelContact * std::cbrt(v * v)) continue;
            std::memset(fluid.data() + r * nx + runs[a].begin, 0, runs[a].end - runs[a].begin);
            cleared += runs[a].end - runs[a].begin;
        }
    return cleared;
}

} // namespace vdbslab
