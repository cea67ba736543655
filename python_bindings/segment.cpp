// vdbslab Python module: the convert pipeline (asset/Convert.h convertVolume, which `vdbslab
// convert` runs too), from a file (convert), a numpy array (convert_array) or a
// FloatGrid of HU in a .vdb file, e.g. one a user made with pyopenvdb (convert_grid).
#include "common.h"

#include <vdbslab/asset/Convert.h>
#include <vdbslab/io/VolumeIO.h>

#include <openvdb/io/File.h>
#include <openvdb/tools/Dense.h>

#include <filesystem>

namespace vdbslab::python {

namespace {

/// convertVolume with the progress callback told of its stages (GIL released: inside intr.run);
/// without `read`, o.input is read with readVolume.
ConvertResult convert(ConvertOptions o, PyInterrupter& intr, const VolumeReader& read = {})
{
    o.interrupter = &intr;
    o.onStage = [&intr](const char* stage, bool end) { end ? intr.done() : intr.stage(stage); };
    return read ? convertVolume(o, read) : convertVolume(o);
}

py::dict resultDict(const ConvertOptions& o, const ConvertResult& r)
{
    py::dict d;
    d["input"] = o.input;
    d["output"] = o.output;
    d["dims"] = fromCoord(r.stats.dims);
    d["spacing_mm"] = fromVec3(r.stats.spacing);
    d["total_voxels"] = r.stats.totalVoxels;
    d["lumen_voxels"] = r.stats.lumenVoxels;
    d["density_active_voxels"] = r.stats.densityActiveVoxels;
    d["memory_bytes"] = r.stats.memoryBytes;
    std::error_code ec;
    d["file_bytes"] = std::uint64_t(std::filesystem::file_size(o.output, ec));
    py::list kept, rejected;
    for (const auto& s : r.kept) kept.append(fromSegment(s));
    for (const auto& s : r.rejected) rejected.append(fromSegment(s));
    d["segments"] = kept;
    d["rejected"] = rejected;
    d["fluid_voxels"] = r.fluidVoxels;
    py::dict sec;
    sec["read"] = r.readSeconds;
    sec["segment"] = r.segmentSeconds;
    sec["build"] = r.buildSeconds;
    sec["write"] = r.writeSeconds;
    sec["total"] = r.totalSeconds;
    d["seconds"] = sec;
    return d;
}

ConvertOptions makeOptions(float air, bool cleanse, float fluid, const py::object& seed, bool seedMm,
                           const py::object& mask, double minMl, double neckMm, double band, double budget,
                           bool fullFloat)
{
    ConvertOptions o;
    o.airThresholdHU = air;
    o.cleanseFluid = cleanse;
    o.fluidThresholdHU = fluid;
    if (!seed.is_none()) o.seed = toVec3(seed, "seed");
    o.seedIsWorld = seedMm;
    if (!mask.is_none()) o.maskPath = pathText(mask);
    o.minSegmentMl = minMl;
    if (!(neckMm >= 0.0 && neckMm <= 100.0)) throw py::value_error("outside_neck_mm must be in [0, 100] mm");
    o.outsideNeckMm = neckMm;
    if (!(band >= 0.0 && band <= 100.0)) throw py::value_error("wall_band must be in [0, 100] mm");
    o.wallBandMm = band;
    o.memoryBudgetBytes = gibBytes(budget, "memory_budget_gib");
    o.densityHalfFloat = !fullFloat;
    return o;
}

} // namespace

CtVolume densifyGrid(const std::string& path, const std::string& requested, const ReadOptions& ro)
{
    if (!std::filesystem::exists(path)) throw InputError(path, "no such file");
    openvdb::io::File file(path);
    try {
        file.open();
    } catch (const openvdb::Exception& e) {
        throw InputError(path, std::string("not a readable .vdb file (") + e.what() + ")");
    }
    std::string name = requested;
    std::string names;
    for (auto it = file.beginName(); it != file.endName(); ++it) {
        names += (names.empty() ? "" : ", ") + it.gridName();
        if (name.empty() && file.readGridMetadata(it.gridName())->isType<openvdb::FloatGrid>())
            name = it.gridName();
    }
    if (name.empty()) throw InputError(path, "no FloatGrid in the file (grids: " + names + ")");
    if (!file.hasGrid(name)) throw InputError(path, "no grid named '" + name + "' (grids: " + names + ")");
    const openvdb::GridBase::Ptr base = file.readGrid(name);
    file.close();
    const openvdb::FloatGrid::Ptr grid = openvdb::GridBase::grid<openvdb::FloatGrid>(base);
    if (!grid)
        throw InputError(path, "grid '" + name + "' is a " + base->type() + ", expected a FloatGrid of HU");
    if (!grid->transform().isLinear())
        throw InputError(path, "grid '" + name + "' has a non-linear (frustum) transform");
    const openvdb::CoordBBox bbox = grid->evalActiveVoxelBoundingBox();
    if (bbox.empty()) throw InputError(path, "grid '" + name + "' has no active voxels");

    checkMemoryBudget(bbox.volume(), ro, path);
    CtVolume v;
    v.dims = bbox.dim();
    v.hu.resize(v.voxelCount());
    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(bbox, v.hu.data());
    openvdb::tools::copyToDense(*grid, dense);
    // Voxel (0, 0, 0) of the volume is the bbox's min corner: same world positions as the grid.
    openvdb::math::Mat4d m = grid->transform().baseMap()->getAffineMap()->getMat4();
    const openvdb::Vec3d o = m.transform(bbox.min().asVec3d());
    m.setRow(3, openvdb::Vec4d(o.x(), o.y(), o.z(), 1.0));
    v.indexToWorld = m;
    v.source = path + ":" + name;
    validateVolume(v, path);
    return v;
}

#define VDBSLAB_CONVERT_ARGS                                                                                 \
    py::kw_only(), py::arg("air") = -800.0f, py::arg("cleanse") = false, py::arg("fluid") = 200.0f,          \
                   py::arg("seed") = py::none(), py::arg("seed_mm") = false, py::arg("mask") = py::none(),   \
                   py::arg("min_segment_ml") = 2.0, py::arg("outside_neck_mm") = 8.0,                        \
                   py::arg("wall_band") = 3.0, py::arg("memory_budget_gib") = 8.0,                           \
                   py::arg("full_float") = false, py::arg("progress") = py::none()

const char* const kConvertDoc = R"(
Options (as `vdbslab convert`): air (HU threshold, -800), cleanse (electronic cleansing of tagged
fluid), fluid (its HU threshold, 200), seed ((i, j, k) voxel, or (x, y, z) mm with seed_mm: keep only
that component), mask (a segmentation file on the same grid, non-zero = lumen), min_segment_ml (2),
outside_neck_mm (8: air joined to the outside air only through a neck narrower than this, as the
rectal catheter joins the colon, is cut off it; 0 keeps such necks),
wall_band (mm of density kept around the lumen, 3), memory_budget_gib (8: the conversion's peak, about
10 bytes a voxel; convert_array also counts the array given), full_float (store density
as float32 instead of half), progress (callable(stage, percent); stages "reading", "segmenting",
"building asset", "writing").
Returns a stats dict: input, output, dims, spacing_mm, total_voxels, lumen_voxels,
density_active_voxels, memory_bytes, file_bytes, segments, rejected, fluid_voxels, seconds.
Raises InputError (bad input; the message names it), OutputError, ResourceError, EmptyResultError
(no lumen), KeyboardInterrupt (Ctrl-C; no output file is left).)";

void bindSegment(py::module_& m)
{
    m.def(
        "convert",
        [](py::object src, py::object dst, float air, bool cleanse, float fluid, py::object seed, bool seedMm,
           py::object mask, double minMl, double neckMm, double band, double budget, bool fullFloat,
           py::object progress, py::object series) {
            ConvertOptions o =
                makeOptions(air, cleanse, fluid, seed, seedMm, mask, minMl, neckMm, band, budget, fullFloat);
            if (!series.is_none()) o.dicomSeries = series.cast<std::string>();
            o.input = pathText(src);
            o.output = pathText(dst);
            PyInterrupter intr(std::move(progress));
            const ConvertResult r = intr.run([&] { return convert(o, intr); });
            return resultDict(o, r);
        },
        py::arg("src"), py::arg("dst"), VDBSLAB_CONVERT_ARGS, py::arg("series") = py::none(),
        (std::string(
             "Converts a CT volume (DICOM series folder, .nii/.nii.gz, .mhd/.mha, .nrrd/.nhdr) into a sparse "
             "colon asset (.vdb) at dst. series: for a DICOM folder of several series (a study's supine and "
             "prone scans), the SeriesInstanceUID to convert, or a unique start of it.") +
         kConvertDoc)
            .c_str());

    m.def(
        "convert_array",
        [](const py::array& hu, py::object dst, py::object indexToWorld, py::object spacing,
           py::object origin, const std::string& source, float air, bool cleanse, float fluid,
           py::object seed, bool seedMm, py::object mask, double minMl, double neckMm, double band,
           double budget, bool fullFloat, py::object progress) {
            ConvertOptions o =
                makeOptions(air, cleanse, fluid, seed, seedMm, mask, minMl, neckMm, band, budget, fullFloat);
            o.input = source;
            o.output = pathText(dst);
            // Checked before the array is copied: the caller's array stays alive beside the
            // copy, and one of another dtype or layout is cast through a float array first.
            ReadOptions ro = conversionReadOptions(o);
            ro.heldBytesPerVoxel = std::uint32_t(hu.itemsize());
            const bool castFirst = !py::isinstance<py::array_t<float, py::array::c_style>>(hu);
            checkMemoryBudget(std::uint64_t(hu.size()), ro, source,
                              castFirst ? 2 * sizeof(float) : sizeof(float));
            CtVolume v = volumeFromArray(hu, indexToWorldFrom(indexToWorld, spacing, origin), source);
            PyInterrupter intr(std::move(progress));
            const ConvertResult r = intr.run([&] { return convert(o, intr, [&] { return std::move(v); }); });
            return resultDict(o, r);
        },
        py::arg("hu"), py::arg("dst"), py::arg("index_to_world") = py::none(),
        py::arg("spacing") = py::none(), py::arg("origin") = py::none(), py::arg("source") = "array",
        VDBSLAB_CONVERT_ARGS,
        (std::string(
             "Converts a numpy volume hu[z, y, x] (HU) into an asset at dst. Geometry: index_to_world (4x4, "
             "row-vector convention, RAS mm) or spacing and origin (default 1 mm, 0).") +
         kConvertDoc)
            .c_str());

    m.def(
        "convert_grid",
        [](py::object vdbPath, py::object dst, py::object gridName, float air, bool cleanse, float fluid,
           py::object seed, bool seedMm, py::object mask, double minMl, double neckMm, double band,
           double budget, bool fullFloat, py::object progress) {
            ConvertOptions o =
                makeOptions(air, cleanse, fluid, seed, seedMm, mask, minMl, neckMm, band, budget, fullFloat);
            o.input = pathText(vdbPath);
            o.output = pathText(dst);
            const std::string name = gridName.is_none() ? std::string() : gridName.cast<std::string>();
            PyInterrupter intr(std::move(progress));
            const ConvertResult r = intr.run([&] {
                return convert(o, intr, [&] { return densifyGrid(o.input, name, conversionReadOptions(o)); });
            });
            return resultDict(o, r);
        },
        py::arg("vdb_path"), py::arg("dst"), py::arg("grid") = py::none(), VDBSLAB_CONVERT_ARGS,
        (std::string(
             "Converts a FloatGrid of HU stored in a .vdb file (e.g. written by pyopenvdb.write) into an "
             "asset at "
             "dst. grid: its name (default: the first FloatGrid). The grid's active bounding box is "
             "densified "
             "(inactive voxels take their tile or background value); voxel (0, 0, 0) of the asset is the "
             "box's "
             "min corner and the grid's (linear) transform is kept, so world positions are unchanged. "
             "seed (i, j, k) is relative to that corner.") +
         kConvertDoc)
            .c_str());
}

} // namespace vdbslab::python
