// vdbslab Python module: slab/SlabSet.h (Asset.slabs, Asset.portals, Asset.build_slabs).
#include "common.h"

#include <vdbslab/slab/SlabSet.h>

namespace vdbslab::python {

namespace {

py::dict setSummary(const SlabSet& set)
{
    py::dict d;
    d["axis"] = "xyz"[set.axis];
    d["thickness"] = set.thickness;
    d["first_layer"] = set.firstLayer;
    d["layers"] = set.layerCount();
    d["slabs"] = set.slabs.size();
    d["portals"] = set.portals.size();
    d["box_voxels"] = set.boxVoxels();
    d["memory_bytes"] = set.memoryBytes();
    return d;
}

/// A thickness argument: 0 (the stored sets, else the default) or a voxel count.
void checkThickness(int thickness)
{
    if (thickness < 0)
        throw py::value_error("thickness must be >= 0 voxels (0: the stored sets, else the default)");
}

} // namespace

std::shared_ptr<const SlabSets> assetSlabSets(PyAsset& pa, int thickness, Interrupter* interrupter)
{
    std::lock_guard<std::mutex> lock(pa.mutex); // GIL released: a plain lock
    if (pa.slabs && (thickness <= 0 || pa.slabs->thickness == thickness)) return pa.slabs;
    std::optional<SlabSets> stored = loadSlabSets(pa.asset);
    if (stored && (thickness <= 0 || stored->thickness == thickness)) {
        pa.slabs = std::make_shared<const SlabSets>(std::move(*stored));
        return pa.slabs;
    }
    SlabOptions opt;
    opt.thickness = thickness > 0 ? thickness : 0; // 0: the lumen's default (about 12 mm)
    opt.interrupter = interrupter;
    pa.slabs = std::make_shared<const SlabSets>(buildSlabSets(*pa.asset.lumen, opt));
    return pa.slabs;
}

void bindSlabs(py::module_& m, AssetClass& cls)
{
    m.def(
        "default_slab_thickness",
        [](py::handle spacing) { return defaultSlabThickness(toVec3(spacing, "spacing_mm")); },
        py::arg("spacing_mm"),
        "Slab thickness in voxels that Asset.slabs() and the renderers use when none is given or stored: "
        "about 12 mm (kDefaultSlabThicknessMm) over the finest spacing, within [2, 64].");
    m.attr("DEFAULT_SLAB_THICKNESS_MM") = kDefaultSlabThicknessMm;
    cls.def(
           "slabs",
           [](PyAsset& pa, py::handle axis, int thickness) {
               const int a = toAxis(axis);
               checkThickness(thickness);
               PyInterrupter intr;
               const std::shared_ptr<const SlabSets> sets =
                   intr.run([&] { return assetSlabSets(pa, thickness, &intr); });
               const SlabSet& set = (*sets)[a];
               py::list out;
               for (std::size_t s = 0; s < set.slabs.size(); ++s) {
                   const Slab& slab = set.slabs[s];
                   py::dict d;
                   d["index"] = s;
                   d["box"] = fromBBox(slab.box);
                   d["layer"] = slab.layer;
                   d["voxels"] = slab.voxels;
                   d["runs"] = slab.runCount;
                   out.append(d);
               }
               return out;
           },
           py::arg("axis") = 2, py::arg("thickness") = 0,
           R"(The slabs of the set along axis (0/1/2 or 'x'/'y'/'z'), one dict each: index, box
((i0, j0, k0), (i1, j1, k1)) inclusive index space, layer, voxels (lumen voxels of its region), runs.
From the tables stored in the asset (`vdbslab slabs`) when they match its lumen, else built now
(buildSlabSets) and cached. thickness: voxels between cutting planes (0 = stored, else the default of about 12 mm: 16 voxels at 0.74 mm, 8 at 1.5 mm).)")
        .def(
            "portals",
            [](PyAsset& pa, py::handle axis, int thickness) {
                const int a = toAxis(axis);
                checkThickness(thickness);
                PyInterrupter intr;
                const std::shared_ptr<const SlabSets> sets =
                    intr.run([&] { return assetSlabSets(pa, thickness, &intr); });
                const SlabSet& set = (*sets)[a];
                py::list out;
                for (const Portal& p : set.portals) {
                    py::dict d;
                    d["lower"] = p.lower;
                    d["upper"] = p.upper;
                    d["plane"] = p.plane;
                    d["rect"] = py::make_tuple(p.u0, p.v0, p.u1, p.v1);
                    d["columns"] = p.columns;
                    out.append(d);
                }
                return out;
            },
            py::arg("axis") = 2, py::arg("thickness") = 0,
            "The portals between slabs of consecutive layers: lower, upper (slab indices), plane (first w "
            "of the upper layer), rect (u0, v0, u1, v1) with (u, v) = ((axis+1)%3, (axis+2)%3), columns.")
        .def(
            "slab_summary",
            [](PyAsset& pa, int thickness) {
                checkThickness(thickness);
                PyInterrupter intr;
                const std::shared_ptr<const SlabSets> sets =
                    intr.run([&] { return assetSlabSets(pa, thickness, &intr); });
                py::dict d;
                d["thickness"] = sets->thickness;
                d["lumen_voxels"] = sets->lumenVoxels;
                d["lumen_bbox"] = fromBBox(sets->lumenBBox);
                d["build_seconds"] = sets->buildSeconds;
                d["memory_bytes"] = sets->memoryBytes();
                py::list l;
                for (int a = 0; a < 3; ++a) l.append(setSummary((*sets)[a]));
                d["sets"] = l;
                return d;
            },
            py::arg("thickness") = 0,
            "Counts per set (axis, layers, slabs, portals, box_voxels, memory_bytes).")
        .def(
            "store_slabs",
            [](PyAsset& pa, int thickness) {
                checkThickness(thickness);
                PyInterrupter intr;
                intr.run([&] {
                    const std::shared_ptr<const SlabSets> sets = assetSlabSets(pa, thickness, &intr);
                    std::lock_guard<std::mutex> lock(pa.mutex);
                    storeSlabSets(pa.asset, *sets);
                });
            },
            py::arg("thickness") = 0, "Puts the slab tables into the asset's metadata (write with save()).");
}

} // namespace vdbslab::python
