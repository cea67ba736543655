// Cutting thin necks off the outside air (see OutsideAirNecks.h for the method and its source).
//
// Hand-written on the dense labels rather than with openvdb::tools::erodeActiveValues and
// segmentActiveVoxels: the outside air is half the volume, and building a grid of it to erode and
// relabel it would cost more memory than the labels the segmentation already holds, which this
// relabels in place (segmentationBytesPerVoxel counts no more for it).
#include "segment/OutsideAirNecks.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace vdbslab {

namespace {

/// 1-D erosion along `axis`: a voxel stays on when no off voxel lies within r of it on its line.
/// Beyond the volume counts as on: the scan's range cuts the air, it is no wall. Whole rows are
/// eroded at once (a running count of off voxels per column over a window of rows, in place, with
/// the rows that leave the window kept aside), so the strided axes run at the speed of memory.
void erodeRows(std::uint8_t* base, std::size_t rowLen, std::size_t rowStride, std::size_t rows, int r,
               std::vector<std::uint16_t>& count, std::vector<std::uint8_t>& ring)
{
    const std::size_t keep = std::size_t(r) + 1;
    count.assign(rowLen, 0);
    ring.resize(keep * rowLen);
    auto add = [&](const std::uint8_t* row, int sign) {
        for (std::size_t i = 0; i < rowLen; ++i) count[i] = std::uint16_t(count[i] + sign * (row[i] == 0));
    };
    for (std::size_t j = 0; j < std::min(rows, std::size_t(r)); ++j) add(base + j * rowStride, 1);
    for (std::size_t j = 0; j < rows; ++j) {
        std::uint8_t* slot = ring.data() + (j % keep) * rowLen;
        if (j >= keep) add(slot, -1); // row j - r - 1, as it was
        if (j + r < rows) add(base + (j + r) * rowStride, 1);
        std::uint8_t* row = base + j * rowStride;
        std::copy(row, row + rowLen, slot);
        for (std::size_t i = 0; i < rowLen; ++i) row[i] = count[i] == 0;
    }
}

void erodeAxis(std::vector<std::uint8_t>& m, const openvdb::Coord& d, int axis, int r, bool threaded)
{
    const std::size_t nx = d.x(), ny = d.y(), nz = d.z();
    // x: each row is one line (its "rows" are single voxels); y: the rows of a slice; z: the rows
    // at one j through all slices. Threads share out the slices (x, y) or the rows (z).
    const std::size_t outer = axis == 2 ? ny : nz;
    auto part = [&](std::size_t a) {
        std::vector<std::uint16_t> count;
        std::vector<std::uint8_t> ring;
        if (axis == 0)
            for (std::size_t j = 0; j < ny; ++j) erodeRows(&m[nx * (j + ny * a)], 1, 1, nx, r, count, ring);
        else if (axis == 1)
            erodeRows(&m[nx * ny * a], nx, nx, ny, r, count, ring);
        else
            erodeRows(&m[nx * a], nx, nx * ny, nz, r, count, ring);
    };
    if (threaded)
        tbb::parallel_for(std::size_t(0), outer, part);
    else
        for (std::size_t a = 0; a < outer; ++a) part(a);
}

} // namespace

std::size_t splitOffOutsideAirNecks(Labelling& lab, std::vector<std::uint8_t>& labelled,
                                    const openvdb::Coord& dims, const openvdb::Vec3d& spacing,
                                    std::uint8_t acrossBodyFaces, double neckMm, bool threaded)
{
    const std::uint32_t nComp = std::uint32_t(lab.components.size());
    std::vector<std::uint8_t> isOut(nComp + 1, 0);
    bool any = false;
    for (std::uint32_t l = 1; l <= nComp; ++l)
        any |= (isOut[l] = (lab.components[l - 1].faces & acrossBodyFaces) != 0) != 0;
    // The fronts pack a voxel's coordinates in 21 bits each (below); no scan comes near that.
    const bool packable = dims.x() < (1 << 21) && dims.y() < (1 << 21) && dims.z() < (1 << 21);
    if (!any || !(neckMm > 0.0) || !packable) return 0;

    const std::size_t nx = dims.x(), ny = dims.y(), nz = dims.z(), slice = nx * ny;
    std::vector<std::uint32_t>& labels = lab.labels;
    std::vector<std::uint8_t>& e = labelled; // scratch: the eroded outside air
    auto each = [&](auto&& f) {              // over z slices, threaded
        auto body = [&](std::size_t k) {
            for (std::size_t o = slice * k; o < slice * (k + 1); ++o) f(o);
        };
        if (threaded)
            tbb::parallel_for(std::size_t(0), nz, body);
        else
            for (std::size_t k = 0; k < nz; ++k) body(k);
    };
    auto restoreMask = [&] { each([&](std::size_t o) { e[o] = labels[o] != 0; }); };

    // 1. Erode by a box of side 2r + 1 voxels per axis, about neckMm.
    each([&](std::size_t o) { e[o] = isOut[labels[o]]; });
    for (int a = 0; a < 3; ++a)
        erodeAxis(e, dims, a, std::max(1, int(std::lround((neckMm / spacing[a] - 1.0) / 2.0))), threaded);

    // 2. The eroded pieces, flooded a row's run at a time (the outside air is half the volume) in
    //    raster order of their first voxel; their ids follow the components'. Voxels are packed
    //    (i, j, k), 21 bits each, so that stepping to a neighbour needs no division.
    constexpr std::uint64_t kJ = std::uint64_t(1) << 21, kK = std::uint64_t(1) << 42, kMask = kJ - 1;
    auto offsetOf = [&](std::uint64_t c) {
        return (c & kMask) + nx * (((c >> 21) & kMask) + ny * (c >> 42));
    };
    auto facesOf = [&](std::size_t i, std::size_t j, std::size_t k) { return facesOfVoxel(i, j, k, dims); };
    std::vector<std::uint32_t> origin;      // per piece: the outside component it came from
    std::vector<std::uint8_t> coreFaces;    // per piece: the faces its eroded core touches
    std::vector<std::uint64_t> front, next; // the flood's runs to visit, then step 3's fronts
    for (std::size_t k0 = 0; k0 < nz; ++k0)
        for (std::size_t j0 = 0; j0 < ny; ++j0)
            for (std::size_t i0 = 0, o0 = nx * (j0 + ny * k0); i0 < nx; ++i0, ++o0) {
                if (!e[o0]) continue;
                const std::uint32_t piece = nComp + 1 + std::uint32_t(origin.size());
                origin.push_back(labels[o0]);
                std::uint8_t faces = 0;
                front.assign(1, i0 + kJ * j0 + kK * k0);
                while (!front.empty()) {
                    const std::uint64_t c = front.back();
                    front.pop_back();
                    const std::size_t i = c & kMask, j = (c >> 21) & kMask, k = c >> 42,
                                      row = nx * (j + ny * k);
                    if (!e[row + i]) continue;
                    std::size_t a = i, b = i;
                    while (a > 0 && e[row + a - 1]) --a;
                    while (b + 1 < nx && e[row + b + 1]) ++b;
                    for (std::size_t x = a; x <= b; ++x) e[row + x] = 0, labels[row + x] = piece;
                    faces |= std::uint8_t(facesOf(a, j, k) | facesOf(b, j, k));
                    const std::size_t js[4] = {j - 1, j + 1, j, j}, ks[4] = {k, k, k - 1, k + 1};
                    for (int t = 0; t < 4; ++t) {
                        if (js[t] >= ny || ks[t] >= nz) continue; // j - 1 or k - 1 wrapped below 0
                        const std::size_t row2 = nx * (js[t] + ny * ks[t]);
                        for (std::size_t x = a; x <= b; ++x)
                            if (e[row2 + x] && (x == a || !e[row2 + x - 1]))
                                front.push_back(x + kJ * js[t] + kK * ks[t]);
                    }
                }
                coreFaces.push_back(faces);
            }
    auto giveBack = [&] {
        each([&](std::size_t o) {
            if (labels[o] > nComp) labels[o] = origin[labels[o] - nComp - 1];
        });
        restoreMask();
    };
    // A piece whose core touches no face across the body may be inner air; without one, nothing
    // is split (the grow below only adds faces).
    if (std::none_of(coreFaces.begin(), coreFaces.end(),
                     [&](std::uint8_t f) { return !(f & acrossBodyFaces); })) {
        giveBack();
        return 0;
    }

    // 3. Every outside voxel the erosion took goes to its nearest piece (6-connected steps), from
    //    the pieces' voxels beside them, in raster order.
    auto forNeighbours = [&](std::uint64_t c, auto&& f) {
        const std::size_t i = c & kMask, j = (c >> 21) & kMask, k = c >> 42, o = i + nx * (j + ny * k);
        if (i > 0) f(o - 1, c - 1);
        if (i + 1 < nx) f(o + 1, c + 1);
        if (j > 0) f(o - nx, c - kJ);
        if (j + 1 < ny) f(o + nx, c + kJ);
        if (k > 0) f(o - slice, c - kK);
        if (k + 1 < nz) f(o + slice, c + kK);
    };
    auto takenByErosion = [&](std::size_t q) { return labels[q] && labels[q] <= nComp && isOut[labels[q]]; };
    front.clear();
    for (std::size_t k = 0; k < nz; ++k)
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0, o = nx * (j + ny * k); i < nx; ++i, ++o) {
                if (labels[o] <= nComp) continue;
                bool beside = false;
                forNeighbours(i + kJ * j + kK * k,
                              [&](std::size_t q, std::uint64_t) { beside |= takenByErosion(q); });
                if (beside) front.push_back(i + kJ * j + kK * k);
            }
    while (!front.empty()) {
        next.clear();
        for (const std::uint64_t c : front) {
            const std::uint32_t piece = labels[offsetOf(c)];
            forNeighbours(c, [&](std::size_t q, std::uint64_t cq) {
                if (takenByErosion(q)) {
                    labels[q] = piece;
                    next.push_back(cq);
                }
            });
        }
        std::swap(front, next);
    }
    std::vector<std::uint64_t>().swap(front), std::vector<std::uint64_t>().swap(next);

    // 4. Pieces touching a face across the body stay outside air; the others are inner air, and
    //    inner pieces that meet are one.
    std::vector<std::uint8_t> pieceFaces(origin.size(), 0);
    for (std::size_t k = 0; k < nz; ++k)
        for (std::size_t j = 0; j < ny; ++j) {
            const bool wholeRow = k == 0 || j == 0 || k + 1 == nz || j + 1 == ny;
            for (std::size_t i = 0; i < nx; i += wholeRow || i + 1 == nx ? 1 : nx - 1) {
                const std::uint32_t l = labels[i + nx * (j + ny * k)];
                if (l > nComp) pieceFaces[l - nComp - 1] |= facesOf(i, j, k);
            }
        }
    auto inner = [&](std::uint32_t l) { return l > nComp && !(pieceFaces[l - nComp - 1] & acrossBodyFaces); };
    auto outside = [&](std::uint32_t l) { return l > nComp ? !inner(l) : l && isOut[l]; };
    bool anyInner = false;
    for (std::uint32_t p = 0; p < origin.size(); ++p) anyInner |= inner(nComp + 1 + p);
    if (!anyInner) {
        giveBack();
        return 0;
    }
    // Inner pieces that meet are one; what each meets of the outside air is its neck (mm^2).
    UnionFind groups(origin.size());
    std::vector<double> neck(origin.size(), 0.0);
    const double faceArea[3] = {spacing[1] * spacing[2], spacing[0] * spacing[2], spacing[0] * spacing[1]};
    const std::size_t strides[3] = {1, nx, slice};
    for (std::size_t k = 0; k < nz; ++k)
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0, o = nx * (j + ny * k); i < nx; ++i, ++o) {
                const std::uint32_t l = labels[o];
                if (!l || (l <= nComp && !isOut[l])) continue;
                const bool step[3] = {i + 1 < nx, j + 1 < ny, k + 1 < nz};
                for (int a = 0; a < 3; ++a) {
                    if (!step[a]) continue;
                    const std::uint32_t m = labels[o + strides[a]];
                    if (m == l) continue;
                    if (inner(l) && inner(m))
                        groups.unite(l - nComp - 1, m - nComp - 1);
                    else if (inner(l) && outside(m))
                        neck[l - nComp - 1] += faceArea[a];
                    else if (inner(m) && outside(l))
                        neck[m - nComp - 1] += faceArea[a];
                }
            }
    for (std::uint32_t p = 0; p < origin.size(); ++p)
        if (groups.find(p) != p) neck[groups.find(p)] += neck[p];
    // A catheter's lumen meets the outside over its cross-section; air pressed between the arms
    // and the body, or between the thighs, over a slit as long as the scan: that stays outside.
    const double widestNeckMm2 = 3.14159265358979 * neckMm * neckMm;
    std::vector<std::uint32_t> finalLabel(origin.size(), 0);
    std::uint32_t added = 0;
    auto splits = [&](std::uint32_t p) {
        return inner(nComp + 1 + p) && neck[groups.find(p)] <= widestNeckMm2;
    };
    for (std::uint32_t p = 0; p < origin.size(); ++p) {
        if (!splits(p))
            finalLabel[p] = origin[p];
        else if (groups.find(p) == p)
            finalLabel[p] = nComp + 1 + added++;
    }
    for (std::uint32_t p = 0; p < origin.size(); ++p)
        if (splits(p)) finalLabel[p] = finalLabel[groups.find(p)];
    each([&](std::size_t o) {
        if (labels[o] > nComp) labels[o] = finalLabel[labels[o] - nComp - 1];
    });

    // 5. The statistics of the new components and of the outside ones that lost voxels.
    lab.components.resize(nComp + added);
    for (std::uint32_t l = 1; l <= nComp + added; ++l)
        if (l > nComp || isOut[l]) lab.components[l - 1] = Component{};
    for (std::size_t k = 0; k < nz; ++k)
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0, o = nx * (j + ny * k); i < nx; ++i, ++o) {
                const std::uint32_t l = labels[o];
                if (!l || (l <= nComp && !isOut[l])) continue;
                lab.components[l - 1].add(i, j, k, dims);
            }
    restoreMask();
    return added;
}

} // namespace vdbslab
