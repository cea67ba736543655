// Two-pass 6-connected labelling with union-find (see ConnectedComponents.h).
#include "segment/ConnectedComponents.h"

#include <numeric>

namespace vdbslab {

Labelling labelComponents(const std::vector<std::uint8_t>& mask, const openvdb::Coord& dims,
                          Interrupter* interrupter)
{
    const std::size_t nx = dims.x(), ny = dims.y(), nz = dims.z();
    const std::size_t sliceSize = nx * ny;
    Labelling out;
    out.labels.assign(mask.size(), 0);
    std::uint32_t* lab = out.labels.data();
    UnionFind uf;

    for (std::size_t k = 0; k < nz; ++k) {
        checkInterrupt(interrupter, int(50 * k / nz));
        for (std::size_t j = 0; j < ny; ++j) {
            const std::size_t row = nx * (j + ny * k);
            for (std::size_t i = 0; i < nx; ++i) {
                const std::size_t o = row + i;
                if (!mask[o]) continue;
                const std::uint32_t a = i ? lab[o - 1] : 0;
                const std::uint32_t b = j ? lab[o - nx] : 0;
                const std::uint32_t c = k ? lab[o - sliceSize] : 0;
                std::uint32_t l = a ? a : (b ? b : c);
                if (!l) {
                    l = uf.make();
                } else {
                    if (b && b != l) l = uf.unite(l, b);
                    if (c && c != l) l = uf.unite(l, c);
                }
                lab[o] = l;
            }
        }
    }

    // Compact roots to 1..n in order of first appearance (raster order, hence deterministic).
    std::vector<std::uint32_t> compact(uf.parent.size(), 0);
    std::uint32_t next = 0;
    for (std::uint32_t l = 1; l < uf.parent.size(); ++l) {
        const std::uint32_t r = uf.find(l);
        if (!compact[r]) compact[r] = ++next;
        compact[l] = compact[r];
    }
    out.components.resize(next);
    for (std::size_t k = 0; k < nz; ++k) {
        checkInterrupt(interrupter, 50 + int(50 * k / nz));
        for (std::size_t j = 0; j < ny; ++j) {
            const std::size_t row = nx * (j + ny * k);
            for (std::size_t i = 0; i < nx; ++i) {
                std::uint32_t& l = lab[row + i];
                if (!l) continue;
                l = compact[l];
                out.components[l - 1].add(i, j, k, dims);
            }
        }
    }
    return out;
}

} // namespace vdbslab
