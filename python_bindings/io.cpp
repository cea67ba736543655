// vdbslab Python module: io/VolumeIO.h (read_volume, write_volume).
#include "common.h"

#include <vdbslab/io/VolumeIO.h>

namespace vdbslab::python {

void bindIo(py::module_& m)
{
    m.def(
        "read_volume",
        [](const py::object& pathArg, double memoryBudgetGiB, py::object progress, py::object series) {
            const std::string path = pathText(pathArg);
            ReadOptions ro;
            ro.memoryBudgetBytes = gibBytes(memoryBudgetGiB, "memory_budget_gib");
            if (!series.is_none()) ro.dicomSeries = series.cast<std::string>();
            PyInterrupter intr(std::move(progress));
            ro.interrupter = &intr;
            CtVolume v = intr.run([&] {
                intr.stage("reading");
                CtVolume r = readVolume(path, ro);
                intr.done();
                return r;
            });
            return volumeDict(std::move(v));
        },
        py::arg("path"), py::arg("memory_budget_gib") = 8.0, py::arg("progress") = py::none(),
        py::arg("series") = py::none(),
        R"(Reads a CT volume (DICOM series folder, .nii/.nii.gz, .mhd/.mha, .nrrd/.nhdr).
series: for a DICOM folder of several series, the SeriesInstanceUID to read (or a unique start of it).

Returns a dict: hu (float32 array [z, y, x], HU), dims (x, y, z), spacing_mm, index_to_world
(4x4 rows, OpenVDB row-vector convention: world = (i, j, k, 1) @ M, RAS mm), source.)");

    m.def(
        "write_volume",
        [](const py::object& pathArg, const py::array& hu, py::object indexToWorld, py::object spacing,
           py::object origin, bool asFloat) {
            const std::string path = pathText(pathArg);
            const CtVolume v = volumeFromArray(hu, indexToWorldFrom(indexToWorld, spacing, origin), path);
            py::gil_scoped_release nogil;
            writeVolume(v, path, asFloat);
        },
        py::arg("path"), py::arg("hu"), py::arg("index_to_world") = py::none(),
        py::arg("spacing") = py::none(), py::arg("origin") = py::none(), py::arg("as_float") = false,
        R"(Writes hu ([z, y, x]) as NIfTI (.nii, .nii.gz), MetaImage (.mha) or NRRD (.nrrd), int16 HU
(rounded, clamped) or float32 with as_float. Geometry: index_to_world (4x4), or spacing and origin
(RAS mm, axis-aligned; default 1 mm and 0). Atomic: a failed write leaves no file.)");
}

} // namespace vdbslab::python
