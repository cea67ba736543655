// vdbslab Python module: segment/Centerline.h (Asset.centerline, Asset.compute_centerline).
#include "common.h"

#include <vdbslab/segment/Centerline.h>

namespace vdbslab::python {

namespace {

/// One path as a dict of numpy arrays (each moved into its array, no further copy).
py::dict pathDict(const std::vector<CameraPathPoint>& path)
{
    const std::size_t n = path.size();
    std::vector<double> pos(3 * n), dir(3 * n), up(3 * n), arc(n), radius(n);
    for (std::size_t i = 0; i < n; ++i) {
        for (int c = 0; c < 3; ++c) {
            pos[3 * i + c] = path[i].position[c];
            dir[3 * i + c] = path[i].direction[c];
            up[3 * i + c] = path[i].up[c];
        }
        arc[i] = path[i].arcLengthMm;
        radius[i] = path[i].radiusMm;
    }
    const auto rows = py::ssize_t(n);
    py::dict d;
    d["position"] = adoptVector(std::move(pos), {rows, 3});
    d["direction"] = adoptVector(std::move(dir), {rows, 3});
    d["up"] = adoptVector(std::move(up), {rows, 3});
    d["arc_length"] = adoptVector(std::move(arc), {rows});
    d["radius"] = adoptVector(std::move(radius), {rows});
    return d;
}

py::list pathsList(const Centerline& cl)
{
    py::list l;
    for (const auto& p : cl.paths) l.append(pathDict(p));
    return l;
}

} // namespace

void bindCenterline(AssetClass& cls)
{
    cls.def_property_readonly(
           "centerline",
           [](const PyAsset& pa) -> py::object {
               std::optional<Centerline> cl;
               {
                   const std::unique_lock<std::mutex> lock = lockReleasingGil(pa.mutex);
                   cl = loadCenterline(pa.asset);
               }
               if (!cl) return py::none();
               return pathsList(*cl);
           },
           R"(The stored centerline (`vdbslab centerline`, or compute_centerline()), or None: a list of
paths, largest lumen component first, each a dict of numpy arrays position (N, 3), direction (N, 3),
up (N, 3) (world RAS mm, unit vectors), arc_length (N,) and radius (N,) in mm.)")
        .def(
            "compute_centerline",
            [](PyAsset& pa, double stepMm, double smoothingMm, double lookAheadMm, double centreWeight,
               std::uint64_t minComponentVoxels, py::object from, py::object to, bool store,
               py::object progress) {
                CenterlineOptions opt;
                opt.stepMm = stepMm;
                opt.smoothingMm = smoothingMm;
                opt.lookAheadMm = lookAheadMm;
                opt.centreWeight = centreWeight;
                opt.minComponentVoxels = minComponentVoxels;
                if (from.is_none() != to.is_none())
                    throw py::value_error("give both start and end, or neither");
                if (!from.is_none()) opt.from = toVec3(from, "start"), opt.to = toVec3(to, "end");
                PyInterrupter intr(std::move(progress));
                opt.interrupter = &intr;
                const Centerline cl = intr.run([&] {
                    intr.stage("centerline");
                    Centerline c = computeCenterline(*pa.asset.lumen, opt);
                    intr.done();
                    if (store) {
                        std::lock_guard<std::mutex> lock(pa.mutex); // GIL released: a plain lock
                        storeCenterline(pa.asset, c);
                    }
                    return c;
                });
                return pathsList(cl);
            },
            py::kw_only(), py::arg("step_mm") = 1.0, py::arg("smoothing_mm") = 0.0,
            py::arg("look_ahead_mm") = 3.0, py::arg("centre_weight") = 4.0,
            py::arg("min_component_voxels") = 64, py::arg("start") = py::none(), py::arg("end") = py::none(),
            py::arg("store") = true, py::arg("progress") = py::none(),
            R"(Computes the centerline (computeCenterline; options as `vdbslab centerline`) and returns
its paths like `centerline`. start/end: given endpoints (world mm) for one path. With store (default)
it replaces the asset's centerline in memory; save() writes it.)");
}

} // namespace vdbslab::python
