// vdbslab Python module: asset/Asset.h (Asset.open, info like `vdbslab info --json`, lumen_mask).
#include "common.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/asset/AssetInfo.h>
#include <vdbslab/render/DefaultView.h>

#include <openvdb/tools/Dense.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>

namespace vdbslab::python {

namespace {

openvdb::math::Mat4d assetMatrix(const Asset& a)
{
    return a.density->transform().baseMap()->getAffineMap()->getMat4();
}

/// `vdbslab info --json`'s object.
std::string infoJson(const PyAsset& pa)
{
    const std::unique_lock<std::mutex> lock = lockReleasingGil(pa.mutex); // reads in place, no copy
    return assetInfoJson(pa.asset, pa.path);
}

} // namespace

AssetClass bindAsset(py::module_& m)
{
    AssetClass cls(m, "Asset", R"(A sparse colon asset (.vdb): density (HU) and lumen grids plus metadata.

Open one with Asset.open(path). Index (i, j, k) is voxel (i, j, k) of the source volume; dense
arrays returned by this class are indexed [k, j, i] = [z, y, x] with shape (dims[2], dims[1], dims[0]).)");

    cls.def_static(
           "open",
           [](py::object path) {
               auto pa = std::make_shared<PyAsset>();
               pa->path = pathText(path);
               {
                   py::gil_scoped_release nogil;
                   pa->asset = readAsset(pa->path);
               }
               return pa;
           },
           py::arg("path"),
           "Reads and validates an asset (InputError naming the file on anything unexpected).")
        .def(
            "save",
            [](PyAsset& pa, py::object path) {
                const std::string p = pathText(path);
                const Asset a = pa.snapshot();
                {
                    py::gil_scoped_release nogil;
                    writeAsset(a, p);
                }
                pa.path = p;
            },
            py::arg("path"),
            "Writes the asset (with a computed centerline or slab tables) atomically to path; path becomes "
            "this object's path.")
        .def_property_readonly("path", [](const PyAsset& pa) { return pa.path; })
        .def_property_readonly(
            "info", [](const PyAsset& pa) { return fromJson(infoJson(pa)); },
            "Dict with the fields of `vdbslab info --json`.")
        .def_property_readonly(
            "dims", [](const PyAsset& pa) { return fromCoord(pa.asset.dims); },
            "(x, y, z) voxels of the source volume.")
        .def_property_readonly(
            "shape",
            [](const PyAsset& pa) {
                const openvdb::Coord& d = pa.asset.dims;
                return py::make_tuple(d.z(), d.y(), d.x());
            },
            "(z, y, x): the shape of lumen_mask() and density_array().")
        .def_property_readonly("spacing_mm",
                               [](const PyAsset& pa) { return fromVec3(pa.asset.density->voxelSize()); })
        .def_property_readonly(
            "index_to_world", [](const PyAsset& pa) { return fromMat4(assetMatrix(pa.asset)); },
            "4x4 rows, OpenVDB row-vector convention: world = (i, j, k, 1) @ M (RAS mm).")
        .def_property_readonly("source", [](const PyAsset& pa) { return pa.asset.source; })
        .def_property_readonly("parameters",
                               [](const PyAsset& pa) { return fromJson(pa.asset.parametersJson); })
        .def_property_readonly("segments",
                               [](const PyAsset& pa) {
                                   py::list l;
                                   for (const auto& s : pa.asset.segments) l.append(fromSegment(s));
                                   return l;
                               })
        .def_property_readonly("grids",
                               [](const PyAsset& pa) {
                                   py::list l;
                                   l.append("density");
                                   l.append("lumen");
                                   for (const auto& g : pa.asset.extraGrids) l.append(g->getName());
                                   return l;
                               })
        .def_property_readonly(
            "metadata",
            [](const PyAsset& pa) {
                py::dict d;
                const std::unique_lock<std::mutex> lock = lockReleasingGil(pa.mutex);
                const openvdb::MetaMap& meta = pa.asset.extraMetadata;
                for (auto it = meta.beginMeta(); it != meta.endMeta(); ++it)
                    d[py::str(it->first)] = it->second->str();
                return d;
            },
            "The later stages' file metadata (centerline, slab tables...) as text.")
        .def(
            "lumen_mask",
            [](const PyAsset& pa) {
                const openvdb::Coord d = pa.asset.dims;
                py::array_t<bool> mask({py::ssize_t(d.z()), py::ssize_t(d.y()), py::ssize_t(d.x())});
                bool* out = mask.mutable_data();
                {
                    py::gil_scoped_release nogil;
                    std::fill(out, out + mask.size(), false);
                    const openvdb::CoordBBox dense(openvdb::Coord(0), d - openvdb::Coord(1));
                    for (auto it = pa.asset.lumen->cbeginValueOn(); it; ++it) {
                        openvdb::CoordBBox b;
                        it.getBoundingBox(b);
                        b.intersect(dense);
                        if (b.empty()) continue;
                        for (int k = b.min().z(); k <= b.max().z(); ++k)
                            for (int j = b.min().y(); j <= b.max().y(); ++j)
                                for (int i = b.min().x(); i <= b.max().x(); ++i)
                                    out[std::size_t(i) +
                                        std::size_t(d.x()) *
                                            (std::size_t(j) + std::size_t(d.y()) * std::size_t(k))] = true;
                    }
                }
                return mask;
            },
            "The lumen as a dense bool array indexed [z, y, x] (shape (dims[2], dims[1], dims[0])); "
            "mask.sum() == info['lumen_voxels'].")
        .def(
            "density_array",
            [](const PyAsset& pa) {
                const openvdb::Coord d = pa.asset.dims;
                py::array_t<float> arr({py::ssize_t(d.z()), py::ssize_t(d.y()), py::ssize_t(d.x())});
                float* out = arr.mutable_data();
                {
                    py::gil_scoped_release nogil;
                    const openvdb::CoordBBox box(openvdb::Coord(0), d - openvdb::Coord(1));
                    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, out);
                    openvdb::tools::copyToDense(*pa.asset.density, dense);
                }
                return arr;
            },
            "The density grid (HU) as a dense float32 array [z, y, x]; outside the wall band it holds the "
            "grid's background (0 HU).")
        .def(
            "default_view",
            [](const PyAsset& pa) {
                CameraView view;
                const Asset a = pa.snapshot(); // the stored centerline, if any, places the view
                try {
                    py::gil_scoped_release nogil;
                    view = defaultView(a);
                } catch (const EmptyResultError& e) {
                    throw EmptyResultError(std::string(e.what()) + ": give the camera's eye and lookat");
                }
                py::dict v;
                v["eye"] = fromVec3(view.eye);
                v["direction"] = fromVec3(view.direction);
                v["up"] = fromVec3(view.up);
                return v;
            },
            "The view `vdbslab render` uses without --eye: dict eye, direction, up (world mm), for "
            "Camera(eye=..., direction=..., up=...).")
        .def("__repr__", [](const PyAsset& pa) {
            const openvdb::Coord& d = pa.asset.dims;
            return "<vdbslab.Asset '" + pa.path + "' " + std::to_string(d.x()) + "x" + std::to_string(d.y()) +
                   "x" + std::to_string(d.z()) + ", " + std::to_string(pa.asset.lumen->activeVoxelCount()) +
                   " lumen voxels>";
        });
    return cls;
}

} // namespace vdbslab::python
