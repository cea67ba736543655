// vdbslab Python module: the convert pipeline (io -> segment/LumenSegmentation.h -> asset), as
// `vdbslab convert` composes it, from a file (convert), a numpy array (convert_array) or a
// FloatGrid of HU in a .vdb file, e.g. one a user made with pyopenvdb (convert_grid).
#include "common.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/util/AtomicFile.h>

#include <openvdb/io/File.h>
#include <openvdb/tools/Dense.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <functional>
#include <sstream>

namespace vdbslab::python {

namespace {

struct ConvertParams
{
    float airHU = -800.0f;
    bool cleanse = false;
    float fluidHU = 200.0f;
    std::optional<openvdb::Vec3d> seed;
    bool seedWorld = false;
    std::string mask;
    double minMl = 2.0;
    double bandMm = 3.0;
    double budgetGiB = 8.0;
    bool fullFloat = false;

    std::uint64_t budgetBytes() const { return std::uint64_t(budgetGiB * 1024.0 * 1024.0 * 1024.0); }
};

struct ConvertResult
{
    std::string input, output;
    AssetStats stats;
    std::vector<SegmentInfo> kept, rejected;
    std::uint64_t fluidVoxels = 0;
    double tRead = 0.0, tSegment = 0.0, tBuild = 0.0, tWrite = 0.0, tTotal = 0.0;
};

double since(std::chrono::steady_clock::time_point t)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

/// The CLI's convert with the GIL released: `read` produces the volume (stage "reading").
ConvertResult pipeline(const std::string& input, const std::string& dst, const ConvertParams& p,
                       PyInterrupter& intr, const std::function<CtVolume()>& read)
{
    const auto t0 = std::chrono::steady_clock::now();
    ConvertResult r;
    r.input = input;
    r.output = dst;
    checkWritable(dst); // fail before the expensive work

    intr.stage("reading");
    const CtVolume volume = read();
    intr.done();
    r.tRead = since(t0);

    SegmentOptions so;
    so.airThresholdHU = p.airHU;
    so.cleanseFluid = p.cleanse;
    so.fluidThresholdHU = p.fluidHU;
    so.maskPath = p.mask;
    so.minSegmentMl = p.minMl;
    so.seed = p.seed;
    so.seedIsWorld = p.seedWorld;
    so.interrupter = &intr;
    auto t = std::chrono::steady_clock::now();
    intr.stage("segmenting");
    const LumenSegmentation seg = segmentLumen(volume, so);
    intr.done();
    r.tSegment = since(t);

    AssetOptions ao;
    ao.wallBandMm = p.bandMm;
    ao.saveFloatAsHalf = !p.fullFloat;
    ao.interrupter = &intr;
    std::string seedText;
    if (p.seed) {
        std::ostringstream s;
        s << (*p.seed)[0] << "," << (*p.seed)[1] << "," << (*p.seed)[2];
        seedText = s.str();
    }
    const nlohmann::json params = {{"air_threshold_hu", p.airHU},
                                   {"cleanse_fluid", p.cleanse},
                                   {"fluid_threshold_hu", p.fluidHU},
                                   {"mask", p.mask},
                                   {"seed", seedText},
                                   {"seed_is_world", p.seedWorld},
                                   {"min_segment_ml", p.minMl},
                                   {"wall_band_mm", p.bandMm},
                                   {"density_half_float", !p.fullFloat}};
    ao.parametersJson = params.dump();
    t = std::chrono::steady_clock::now();
    intr.stage("building asset");
    Asset asset = buildAsset(volume, seg, ao);
    intr.done();
    r.tBuild = since(t);

    t = std::chrono::steady_clock::now();
    intr.stage("writing");
    writeAsset(asset, dst);
    intr.done();
    r.tWrite = since(t);

    r.stats = computeStats(asset);
    r.kept = seg.kept;
    r.rejected = seg.rejected;
    r.fluidVoxels = seg.fluidVoxels;
    r.tTotal = since(t0);
    return r;
}

py::dict resultDict(const ConvertResult& r)
{
    py::dict d;
    d["input"] = r.input;
    d["output"] = r.output;
    d["dims"] = fromCoord(r.stats.dims);
    d["spacing_mm"] = fromVec3(r.stats.spacing);
    d["total_voxels"] = r.stats.totalVoxels;
    d["lumen_voxels"] = r.stats.lumenVoxels;
    d["density_active_voxels"] = r.stats.densityActiveVoxels;
    d["memory_bytes"] = r.stats.memoryBytes;
    std::error_code ec;
    d["file_bytes"] = std::uint64_t(std::filesystem::file_size(r.output, ec));
    py::list kept, rejected;
    for (const auto& s : r.kept) kept.append(fromSegment(s));
    for (const auto& s : r.rejected) rejected.append(fromSegment(s));
    d["segments"] = kept;
    d["rejected"] = rejected;
    d["fluid_voxels"] = r.fluidVoxels;
    py::dict sec;
    sec["read"] = r.tRead;
    sec["segment"] = r.tSegment;
    sec["build"] = r.tBuild;
    sec["write"] = r.tWrite;
    sec["total"] = r.tTotal;
    d["seconds"] = sec;
    return d;
}

ConvertParams makeParams(float air, bool cleanse, float fluid, const py::object& seed, bool seedMm,
                         const py::object& mask, double minMl, double band, double budget, bool fullFloat)
{
    ConvertParams p;
    p.airHU = air;
    p.cleanse = cleanse;
    p.fluidHU = fluid;
    if (!seed.is_none()) p.seed = toVec3(seed, "seed");
    p.seedWorld = seedMm;
    if (!mask.is_none()) p.mask = py::str(mask).cast<std::string>();
    p.minMl = minMl;
    if (!(band >= 0.0 && band <= 100.0)) throw py::value_error("wall_band must be in [0, 100] mm");
    p.bandMm = band;
    if (!(budget > 0.0)) throw py::value_error("memory_budget_gib must be positive");
    p.budgetGiB = budget;
    p.fullFloat = fullFloat;
    return p;
}

std::string pathText(const py::object& p)
{
    return py::str(py::module_::import("os").attr("fspath")(p)).cast<std::string>();
}

} // namespace

CtVolume densifyGrid(const std::string& path, const std::string& requested, std::uint64_t budgetBytes)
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

    ReadOptions ro;
    ro.memoryBudgetBytes = budgetBytes;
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
                   py::arg("min_segment_ml") = 2.0, py::arg("wall_band") = 3.0,                              \
                   py::arg("memory_budget_gib") = 8.0, py::arg("full_float") = false,                        \
                   py::arg("progress") = py::none()

const char* const kConvertDoc = R"(
Options (as `vdbslab convert`): air (HU threshold, -800), cleanse (electronic cleansing of tagged
fluid), fluid (its HU threshold, 200), seed ((i, j, k) voxel, or (x, y, z) mm with seed_mm: keep only
that component), mask (a segmentation file on the same grid, non-zero = lumen), min_segment_ml (2),
wall_band (mm of density kept around the lumen, 3), memory_budget_gib (8), full_float (store density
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
           py::object mask, double minMl, double band, double budget, bool fullFloat, py::object progress) {
            const ConvertParams p =
                makeParams(air, cleanse, fluid, seed, seedMm, mask, minMl, band, budget, fullFloat);
            const std::string in = pathText(src), out = pathText(dst);
            PyInterrupter intr(std::move(progress));
            const ConvertResult r = intr.run([&] {
                return pipeline(in, out, p, intr, [&] {
                    ReadOptions ro;
                    ro.memoryBudgetBytes = p.budgetBytes();
                    ro.interrupter = &intr;
                    return readVolume(in, ro);
                });
            });
            return resultDict(r);
        },
        py::arg("src"), py::arg("dst"), VDBSLAB_CONVERT_ARGS,
        (std::string(
             "Converts a CT volume (DICOM series folder, .nii/.nii.gz, .mhd/.mha, .nrrd/.nhdr) into a sparse "
             "colon asset (.vdb) at dst.") +
         kConvertDoc)
            .c_str());

    m.def(
        "convert_array",
        [](const py::array& hu, py::object dst, py::object indexToWorld, py::object spacing,
           py::object origin, const std::string& source, float air, bool cleanse, float fluid,
           py::object seed, bool seedMm, py::object mask, double minMl, double band, double budget,
           bool fullFloat, py::object progress) {
            const ConvertParams p =
                makeParams(air, cleanse, fluid, seed, seedMm, mask, minMl, band, budget, fullFloat);
            const std::string out = pathText(dst);
            CtVolume v = volumeFromArray(hu, indexToWorldFrom(indexToWorld, spacing, origin), source);
            PyInterrupter intr(std::move(progress));
            const ConvertResult r = intr.run([&] {
                ReadOptions ro;
                ro.memoryBudgetBytes = p.budgetBytes();
                checkMemoryBudget(v.voxelCount(), ro, source);
                return pipeline(source, out, p, intr, [&] { return std::move(v); });
            });
            return resultDict(r);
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
           py::object seed, bool seedMm, py::object mask, double minMl, double band, double budget,
           bool fullFloat, py::object progress) {
            const ConvertParams p =
                makeParams(air, cleanse, fluid, seed, seedMm, mask, minMl, band, budget, fullFloat);
            const std::string in = pathText(vdbPath), out = pathText(dst);
            const std::string name = gridName.is_none() ? std::string() : gridName.cast<std::string>();
            PyInterrupter intr(std::move(progress));
            const ConvertResult r = intr.run([&] {
                return pipeline(in, out, p, intr, [&] { return densifyGrid(in, name, p.budgetBytes()); });
            });
            return resultDict(r);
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
