// vdbslab Python module: phantom/Phantom.h (the synthetic CT colonography volume).
#include "common.h"

#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/util/AtomicFile.h>

#include <cmath>
#include <fstream>

namespace vdbslab::python {

namespace {
/// The CLI's rule: <output without .nii/.nii.gz/extension>.truth.json.
std::string defaultTruthPath(const std::string& out)
{
    std::string::size_type cut = out.rfind(".nii");
    if (cut == std::string::npos) cut = out.find_last_of('.');
    const std::string::size_type slash = out.find_last_of('/');
    if (cut == std::string::npos || (slash != std::string::npos && cut < slash)) cut = out.size();
    return out.substr(0, cut) + ".truth.json";
}
} // namespace

void bindPhantom(py::module_& m)
{
    m.def(
        "phantom",
        [](py::object path, int size, py::object dims, py::object spacing, std::uint32_t seed, bool fluid,
           bool collapsed, bool rectalTube, double noise, py::object truthPath, double budget,
           py::object progress) {
            PhantomOptions opt;
            opt.dims = openvdb::Coord(size);
            if (!dims.is_none()) {
                const openvdb::Vec3d d = toVec3(dims, "dims");
                for (int a = 0; a < 3; ++a) // before the conversion to int, undefined beyond its range
                    if (!(d[a] >= 1.0 && d[a] < 2147483648.0 && d[a] == std::floor(d[a])))
                        throw py::value_error("phantom: dims must be whole numbers in [1, 2^31)");
                opt.dims = openvdb::Coord(int(d[0]), int(d[1]), int(d[2]));
            }
            if (!spacing.is_none()) opt.spacingMm = toVec3(spacing, "spacing");
            opt.seed = seed;
            opt.noiseSigmaHU = noise;
            opt.taggedFluid = fluid;
            opt.collapsedSegment = collapsed;
            opt.rectalTube = rectalTube;
            opt.memoryBudgetBytes = gibBytes(budget, "memory_budget_gib");
            const std::string out = path.is_none() ? std::string() : pathText(path);
            const std::string truthOut =
                out.empty() ? std::string()
                            : (truthPath.is_none() ? defaultTruthPath(out) : pathText(truthPath));
            PyInterrupter intr(std::move(progress));
            opt.interrupter = &intr;
            std::string truthJson;
            Phantom ph = intr.run([&] {
                if (!out.empty()) checkWritable(out), checkWritable(truthOut);
                intr.stage("phantom");
                Phantom p = makePhantom(opt);
                intr.done();
                truthJson = phantomTruthToJson(p);
                if (!out.empty()) {
                    intr.stage("writing");
                    writeVolume(p.volume, out, false, &intr);
                    writeAtomically(truthOut, [&](const std::string& temp) {
                        std::ofstream f(temp);
                        f << truthJson << '\n';
                        if (!f) throw OutputError(truthOut, "write failed");
                    });
                    intr.done();
                }
                return p;
            });
            py::dict d = volumeDict(std::move(ph.volume));
            d["truth"] = fromJson(truthJson);
            d["path"] = out.empty() ? py::object(py::none()) : py::object(py::str(out));
            d["truth_path"] = truthOut.empty() ? py::object(py::none()) : py::object(py::str(truthOut));
            return d;
        },
        py::arg("path") = py::none(), py::arg("size") = 128, py::arg("dims") = py::none(),
        py::arg("spacing") = py::none(), py::arg("seed") = 1, py::arg("fluid") = false,
        py::arg("collapsed") = false, py::arg("rectal_tube") = false, py::arg("noise") = 15.0,
        py::arg("truth_path") = py::none(), py::arg("memory_budget_gib") = 8.0,
        py::arg("progress") = py::none(),
        R"(Makes the synthetic CT colonography phantom (the built-in test data).

size: voxels per axis (or dims=(x, y, z)); spacing: mm per voxel (default: a 380 mm field of
view); fluid: tagged fluid pools; collapsed: a collapsed stretch (two segments); rectal_tube:
the rectal catheter, an air-filled tube from the rectum out through the skin; noise: HU sigma;
memory_budget_gib: phantoms that would need more (7 bytes a voxel) raise ResourceError first.
With path (.nii, .nii.gz, .mha, .nrrd) the volume is written there and the ground truth JSON
next to it (truth_path, default <path stem>.truth.json), as `vdbslab phantom` does.
Returns a dict like read_volume's (hu [z, y, x] float32, dims, spacing_mm, index_to_world,
source) plus truth (the ground truth as parsed JSON), path and truth_path.
progress: callable(stage, percent), stages "phantom" and "writing".)");
}

} // namespace vdbslab::python
