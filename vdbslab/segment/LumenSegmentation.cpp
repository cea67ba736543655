// Colon lumen segmentation for CT colonography (see LumenSegmentation.h for the method).
//
// Threshold and component rules follow common CTC practice (e.g. Frimmel et al., "Centerline-based
// colon segmentation for CT colonography", Med. Phys. 2005): air below about -800 HU, discard the
// component(s) connected to the outside of the body, then the lungs; electronic cleansing adds
// tagged fluid touching the colon air, bridging the partial-volume layer at the air/fluid level.
#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/segment/DistanceTransform.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include "segment/ConnectedComponents.h"
#include "segment/FluidLevels.h"
#include "segment/OutsideAirNecks.h"

#include <openvdb/tools/Dense.h>

#include <tbb/parallel_for.h>

#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

namespace vdbslab {

const char* roleName(SegmentInfo::Role role)
{
    switch (role) {
    case SegmentInfo::Role::Colon:
        return "colon";
    case SegmentInfo::Role::Outside:
        return "outside";
    case SegmentInfo::Role::Lung:
        return "lung";
    case SegmentInfo::Role::Small:
        return "small";
    case SegmentInfo::Role::NotSeeded:
        return "not-seeded";
    case SegmentInfo::Role::NoAir:
        return "no-air";
    }
    return "unknown";
}

namespace {

using Mask = std::vector<std::uint8_t>;

template <typename F> void forSlices(int nz, bool threaded, F&& f)
{
    if (threaded)
        tbb::parallel_for(0, nz, [&](int k) { f(k); });
    else
        for (int k = 0; k < nz; ++k) f(k);
}

/// Box dilation of radius r (Chebyshev), separable: three 1-D running-max passes.
Mask dilateBox(const Mask& in, const openvdb::Coord& d, int r, bool threaded)
{
    Mask a = in, b(in.size());
    const std::size_t nx = d.x(), ny = d.y(), nz = d.z();
    const std::size_t strides[3] = {1, nx, nx * ny};
    const std::size_t lens[3] = {nx, ny, nz};
    for (int axis = 0; axis < 3; ++axis) {
        const std::size_t s = strides[axis], n = lens[axis];
        forSlices(int(nz), threaded, [&](int kk) {
            for (std::size_t j = 0; j < ny; ++j)
                for (std::size_t i = 0; i < nx; ++i) {
                    const std::size_t o = i + nx * (j + ny * std::size_t(kk));
                    const std::size_t c = axis == 0 ? i : axis == 1 ? j : std::size_t(kk);
                    std::uint8_t v = 0;
                    const std::size_t lo = c >= std::size_t(r) ? c - r : 0, hi = std::min(n - 1, c + r);
                    for (std::size_t t = lo; t <= hi && !v; ++t) v = a[o - c * s + t * s];
                    b[o] = v;
                }
        });
        std::swap(a, b);
    }
    return a;
}

SegmentInfo describe(const Component& c, const openvdb::Vec3d& spacing)
{
    SegmentInfo s;
    s.voxels = c.voxels;
    s.volumeMl = double(c.voxels) * spacing[0] * spacing[1] * spacing[2] / 1000.0;
    s.bbox = c.bbox;
    return s;
}

/// Largest inscribed radius (mm) of component `label`, by an exact EDT of a majority-vote
/// downsampling of the component over its bounding box. The vote (a coarse cell is inside when
/// at least half its fine voxels are) removes the pinholes CT noise leaves inside lung parenchyma,
/// which would otherwise make every distance to "outside" tiny; the coarse grid (at least 2x,
/// at most ~2 M cells) keeps the cost small for a colon spanning the abdomen. The radius is
/// accurate to about one coarse cell, which is all the tube-versus-blob test needs.
double maxInscribedRadius(const Labelling& lab, std::uint32_t label, const openvdb::Coord& dims,
                          const openvdb::Vec3d& spacing, bool threaded)
{
    const openvdb::CoordBBox box = lab.components[label - 1].bbox;
    const openvdb::Coord fine = box.dim();
    const int f = std::max(2, int(std::ceil(std::cbrt(double(box.volume()) / 2.0e6))));
    DenseMask m;
    const openvdb::Coord coarse((fine.x() + f - 1) / f, (fine.y() + f - 1) / f, (fine.z() + f - 1) / f);
    m.box = openvdb::CoordBBox(openvdb::Coord(0), coarse - openvdb::Coord(1));
    std::vector<std::uint32_t> votes(m.box.volume(), 0), cells(m.box.volume(), 0);
    forSlices(coarse.z(), threaded, [&](int ck) { // each coarse slice owns its fine slices
        for (int k = box.min().z() + ck * f; k <= std::min(box.max().z(), box.min().z() + ck * f + f - 1);
             ++k)
            for (int j = box.min().y(); j <= box.max().y(); ++j) {
                const std::size_t row = std::size_t(dims.x()) * (std::size_t(j) + std::size_t(dims.y()) * k);
                for (int i = box.min().x(); i <= box.max().x(); ++i) {
                    const std::size_t c =
                        m.offset(openvdb::Coord((i - box.min().x()) / f, (j - box.min().y()) / f, ck));
                    votes[c] += lab.labels[row + i] == label;
                    ++cells[c];
                }
            }
    });
    m.on.resize(votes.size());
    for (std::size_t c = 0; c < votes.size(); ++c) m.on[c] = 2 * votes[c] >= cells[c] && votes[c] > 0;
    const std::vector<float> dist = distanceToOff(m, spacing * double(f), threaded);
    return dist.empty() ? 0.0 : double(*std::max_element(dist.begin(), dist.end()));
}

/// Fills s's largest inscribed radius and elongation (V / r^3) from component `label`; true when
/// that makes it a lung (large and compact, see LumenSegmentation.h).
bool measureShapeIsLung(SegmentInfo& s, const Labelling& lab, std::uint32_t label, const openvdb::Coord& dims,
                        const openvdb::Vec3d& spacing, const SegmentOptions& opt)
{
    s.maxRadiusMm = maxInscribedRadius(lab, label, dims, spacing, opt.threaded);
    const double r = std::max(s.maxRadiusMm, 1e-3);
    s.elongation = s.volumeMl * 1000.0 / (r * r * r);
    return s.volumeMl >= opt.lungMinMl && s.elongation < opt.tubeMinElongation;
}

/// The index axis closest to the body's (superior) axis: a scan's range along it cuts through the
/// colon and lungs, so only the faces of the two other axes mark a component as outside air.
std::uint8_t facesAcrossBody(const CtVolume& volume)
{
    const openvdb::Vec3d spacing = volume.spacing();
    int bodyAxis = 2;
    for (int a = 0; a < 3; ++a)
        if (std::abs(volume.indexToWorld(a, 2)) / spacing[a] >
            std::abs(volume.indexToWorld(bodyAxis, 2)) / spacing[bodyAxis])
            bodyAxis = a;
    return std::uint8_t(0x3f & ~(3u << (2 * bodyAxis)));
}

/// Outside air and lungs, found on the air voxels alone before cleansing adds the voxels above the
/// fluid threshold: bone is above it too, and a bone near both the skin and the colon (the sacrum
/// of a thin patient, the spine of a coarse scan) would otherwise join the colon to the outside air
/// through the fluid candidates, and the colon would be rejected with it. Clears their voxels in
/// `air` (except the seed's component, rejected later with its own message) and returns them.
std::vector<SegmentInfo> removeOutsideAirAndLungs(Mask& air, const CtVolume& volume,
                                                  const SegmentOptions& opt, std::uint8_t acrossBody,
                                                  std::optional<std::size_t> seedOffset)
{
    const openvdb::Coord dims = volume.dims;
    const openvdb::Vec3d spacing = volume.spacing();
    Labelling lab = labelComponents(air, dims, nullptr);
    splitOffOutsideAirNecks(lab, air, dims, spacing, acrossBody, opt.outsideNeckMm, opt.threaded);
    const std::uint32_t seedLabel = seedOffset ? lab.labels[*seedOffset] : 0u;
    std::vector<SegmentInfo> removed;
    std::vector<std::uint8_t> remove(lab.components.size() + 1, 0);
    for (std::uint32_t l = 1; l <= lab.components.size(); ++l) {
        if (l == seedLabel) continue;
        SegmentInfo s = describe(lab.components[l - 1], spacing);
        if (lab.components[l - 1].faces & acrossBody) {
            s.role = SegmentInfo::Role::Outside;
        } else if (s.volumeMl >= opt.lungMinMl) { // the radius only for what may be a lung
            if (!measureShapeIsLung(s, lab, l, dims, spacing, opt)) continue;
            s.role = SegmentInfo::Role::Lung;
        } else {
            continue;
        }
        remove[l] = 1;
        removed.push_back(s);
    }
    for (std::size_t o = 0; o < air.size(); ++o)
        if (remove[lab.labels[o]]) air[o] = 0;
    return removed;
}

} // namespace

std::uint32_t segmentationBytesPerVoxel(const SegmentOptions& options)
{
    // The air mask and the 32-bit component labels; with cleansing also the candidate mask (the
    // masks of the dilation before the labels exist are no more: air, fluid, near air, the
    // dilation's two). The labels are freed before the lumen tree is built. One byte more for
    // what is not a voxel array: the union-find of provisional labels, the tree built from the
    // dense view (0.25 bytes a voxel on the 512^3 phantom).
    const bool cleansing = options.cleanseFluid && options.maskPath.empty();
    const std::uint32_t labelling =
        std::uint32_t(sizeof(std::uint8_t) + sizeof(std::uint32_t) + (cleansing ? 1 : 0) + 1);
    // A mask is read beside the air mask before the labels exist; its own read is checked when its
    // header is known. Counted here as an int16 NIfTI's (6 bytes a voxel), so that a scan whose
    // usual mask would not fit is refused before the scan is read rather than after.
    const std::uint32_t maskRead = options.maskPath.empty() ? 0u : std::uint32_t(sizeof(std::uint8_t)) + 6u;
    return std::max(labelling, maskRead);
}

LumenSegmentation segmentLumen(const CtVolume& volume, const SegmentOptions& opt)
{
    const openvdb::Coord dims = volume.dims;
    const std::size_t n = volume.voxelCount();
    const openvdb::Vec3d spacing = volume.spacing();
    if (!std::isfinite(opt.airThresholdHU) || (opt.cleanseFluid && !std::isfinite(opt.fluidThresholdHU)))
        throw InputError("segmentation options", "thresholds must be finite");
    if (!(opt.outsideNeckMm >= 0.0 && opt.outsideNeckMm <= 100.0))
        throw InputError("segmentation options", "the outside neck width must be between 0 and 100 mm");
    if (opt.cleanseFluid && opt.fluidThresholdHU <= opt.airThresholdHU)
        throw InputError("segmentation options", "the fluid threshold must be above the air threshold");

    // Outside air surrounds the body and reaches the faces of the two axes across the body.
    const std::uint8_t acrossBodyFaces = facesAcrossBody(volume);
    // The seed's voxel, if any.
    std::optional<std::size_t> seedOffset;
    std::string seedName;
    if (opt.seed) {
        openvdb::Vec3d ijk = *opt.seed;
        if (opt.seedIsWorld) ijk = volume.indexToWorld.inverse().transform(*opt.seed);
        std::ostringstream where;
        where << "seed (" << (*opt.seed)[0] << ", " << (*opt.seed)[1] << ", " << (*opt.seed)[2] << ")"
              << (opt.seedIsWorld ? " mm" : "");
        seedName = where.str();
        for (int a = 0; a < 3; ++a) // before rounding to int: NaN or beyond int is undefined there
            if (!(ijk[a] > -0.5 && ijk[a] < double(dims[a]) - 0.5))
                throw EmptyResultError(seedName + " lies outside the volume");
        seedOffset =
            volume.offset(int(std::lround(ijk[0])), int(std::lround(ijk[1])), int(std::lround(ijk[2])));
    }

    // 1. Candidate lumen voxels.
    Mask air(n, 0);
    if (!opt.maskPath.empty()) {
        ReadOptions ro;
        ro.memoryBudgetBytes = opt.memoryBudgetBytes;
        ro.heldBytesPerVoxel = std::uint32_t(sizeof(float) + sizeof(std::uint8_t)); // volume, air
        ro.interrupter = opt.interrupter;
        const CtVolume given = readVolume(opt.maskPath, ro);
        if (given.dims != dims) throw InputError(opt.maskPath, "mask dimensions differ from the CT volume's");
        // The same voxels, not only as many: a mask flipped, shifted or resampled onto another grid
        // of the same size would mark the wrong voxels silently. Its 8 corners must lie within
        // 1 % of a voxel of the volume's (files store spacing and origin as float32).
        const openvdb::Vec3d vs = volume.spacing();
        const double tolerance = 0.01 * std::min({vs[0], vs[1], vs[2]});
        for (int c = 0; c < 8; ++c) {
            const openvdb::Vec3d ijk(c & 1 ? dims.x() - 1 : 0, c & 2 ? dims.y() - 1 : 0,
                                     c & 4 ? dims.z() - 1 : 0);
            if ((given.indexToWorld.transform(ijk) - volume.indexToWorld.transform(ijk)).length() > tolerance)
                throw InputError(opt.maskPath,
                                 "mask geometry (origin, spacing or orientation) differs from the "
                                 "CT volume's: its voxels are not the volume's");
        }
        for (std::size_t o = 0; o < n; ++o) air[o] = given.hu[o] != 0.0f;
    } else {
        const std::size_t slice = std::size_t(dims.x()) * std::size_t(dims.y());
        forSlices(dims.z(), opt.threaded, [&](int k) {
            for (std::size_t o = slice * k; o < slice * (k + 1); ++o)
                air[o] = volume.hu[o] < opt.airThresholdHU;
        });
    }
    checkInterrupt(opt.interrupter, 5);

    // Without cleansing the candidates are the air voxels themselves (no second mask).
    const bool cleansing = opt.cleanseFluid && opt.maskPath.empty();
    Mask candidate;
    std::uint64_t fluidVoxels = 0;
    std::vector<SegmentInfo> removedAir;
    if (cleansing) {
        removedAir = removeOutsideAirAndLungs(air, volume, opt, acrossBodyFaces, seedOffset);
        checkInterrupt(opt.interrupter, 10);
        Mask fluid(n, 0);
        for (std::size_t o = 0; o < n; ++o) fluid[o] = volume.hu[o] > opt.fluidThresholdHU;
        // The air/fluid level is a layer of intermediate (partial-volume) values; voxels near
        // both air and fluid bridge it. Bone (above the threshold too) without a level is left out.
        candidate = dilateBox(air, dims, 2, opt.threaded); // near air, then the candidates
        removeFluidWithoutALevel(fluid, candidate, dims);
        checkInterrupt(opt.interrupter, 12);
        const Mask nearFluid = dilateBox(fluid, dims, 2, opt.threaded);
        for (std::size_t o = 0; o < n; ++o)
            candidate[o] = air[o] || fluid[o] || (candidate[o] && nearFluid[o]);
    }
#ifdef __GLIBC__
    // The masks just freed are the size of the labels allocated next. glibc raised its mmap
    // threshold when the first was freed, so the rest came from its heap and stay resident after
    // free: 2 bytes a voxel more at the peak than segmentationBytesPerVoxel counts (measured on a
    // 256x256x192 phantom with cleansing). Handing the free pages back keeps the count true.
    malloc_trim(0);
#endif
    checkInterrupt(opt.interrupter, 15);

    // 2. Components.
    Labelling lab = labelComponents(cleansing ? candidate : air, dims, nullptr);
    checkInterrupt(opt.interrupter, 30);
    splitOffOutsideAirNecks(lab, cleansing ? candidate : air, dims, spacing, acrossBodyFaces,
                            opt.outsideNeckMm, opt.threaded);
    checkInterrupt(opt.interrupter, 40);
    std::vector<std::uint64_t> airCount(lab.components.size(), 0);
    for (std::size_t o = 0; o < n; ++o)
        if (lab.labels[o] && air[o]) ++airCount[lab.labels[o] - 1];

    // The seed's component, if any.
    std::uint32_t seedLabel = 0;
    if (seedOffset) {
        seedLabel = lab.labels[*seedOffset];
        if (!seedLabel) throw EmptyResultError(seedName + " is not in an air region");
    }

    // 3. Classify: outside, no air, lung (compact and large), small, colon.
    std::vector<SegmentInfo> infos(lab.components.size());
    double largest = 0.0;
    for (std::uint32_t l = 1; l <= lab.components.size(); ++l) {
        SegmentInfo& s = infos[l - 1];
        s = describe(lab.components[l - 1], spacing);
        if (lab.components[l - 1].faces & acrossBodyFaces)
            s.role = SegmentInfo::Role::Outside;
        else if (airCount[l - 1] * 2 < s.voxels)
            s.role = SegmentInfo::Role::NoAir;
        else if (seedLabel && l != seedLabel)
            s.role = SegmentInfo::Role::NotSeeded;
        else if (s.volumeMl < opt.minSegmentMl && l != seedLabel)
            s.role = SegmentInfo::Role::Small;
        else {
            if (measureShapeIsLung(s, lab, l, dims, spacing, opt) && l != seedLabel)
                s.role = SegmentInfo::Role::Lung;
            else
                largest = std::max(largest, s.volumeMl);
        }
        checkInterrupt(opt.interrupter, 40 + int(40.0 * l / lab.components.size()));
    }

    LumenSegmentation out;
    std::vector<std::uint32_t> keptLabels;
    for (std::uint32_t l = 1; l <= infos.size(); ++l) {
        SegmentInfo& s = infos[l - 1];
        if (s.role == SegmentInfo::Role::Colon && s.volumeMl < opt.minFractionOfLargest * largest &&
            l != seedLabel)
            s.role = SegmentInfo::Role::Small;
        if (s.role == SegmentInfo::Role::Colon) keptLabels.push_back(l);
    }
    std::sort(keptLabels.begin(), keptLabels.end(),
              [&](std::uint32_t a, std::uint32_t b) { return infos[a - 1].voxels > infos[b - 1].voxels; });
    std::vector<int> keptId(infos.size() + 1, 0);
    for (std::size_t i = 0; i < keptLabels.size(); ++i) {
        keptId[keptLabels[i]] = int(i) + 1;
        infos[keptLabels[i] - 1].id = int(i) + 1;
        out.kept.push_back(infos[keptLabels[i] - 1]);
    }
    for (const SegmentInfo& s : infos)
        if (s.role != SegmentInfo::Role::Colon) out.rejected.push_back(s);
    out.rejected.insert(out.rejected.end(), removedAir.begin(), removedAir.end());
    std::sort(out.rejected.begin(), out.rejected.end(),
              [](const SegmentInfo& a, const SegmentInfo& b) { return a.voxels > b.voxels; });
    if (out.rejected.size() > 16) out.rejected.resize(16);

    if (out.kept.empty()) {
        std::ostringstream s;
        s << volume.source << ": no colon lumen found (" << lab.components.size() + removedAir.size()
          << " air components";
        if (!out.rejected.empty())
            s << "; largest rejected: " << roleName(out.rejected[0].role) << ", " << out.rejected[0].volumeMl
              << " ml";
        s << "); check the air threshold (" << opt.airThresholdHU << " HU) or give --seed";
        throw EmptyResultError(s.str());
    }

    // 4. The lumen grid, built from a dense byte view of the kept components (OpenVDB's
    //    copyFromDense is threaded and produces a compact tree). The view reuses the candidate
    //    mask (or, without cleansing, the air mask, no longer needed), and the labels are freed
    //    before the tree is built: segmentationBytesPerVoxel counts this peak.
    Mask& lumenDense = cleansing ? candidate : air;
    for (std::size_t o = 0; o < n; ++o) {
        const std::uint32_t l = lab.labels[o];
        const bool on = l && keptId[l];
        fluidVoxels += on && !air[o];
        lumenDense[o] = on;
    }
    std::vector<std::uint32_t>().swap(lab.labels);
    const openvdb::CoordBBox box(openvdb::Coord(0), dims - openvdb::Coord(1));
    openvdb::tools::Dense<std::uint8_t, openvdb::tools::LayoutXYZ> dense(box, lumenDense.data());
    out.lumen = openvdb::BoolGrid::create(false);
    openvdb::tools::copyFromDense(dense, out.lumen->tree(), false, opt.threaded);
    out.lumen->setTransform(volume.transform());
    out.lumen->setName("lumen");
    out.fluidVoxels = fluidVoxels;
    if (opt.cleanseFluid && opt.maskPath.empty()) out.cleansedAboveHU = opt.airThresholdHU;
    checkInterrupt(opt.interrupter, 100);
    return out;
}

} // namespace vdbslab
