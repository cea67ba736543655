// vdbslab Python module: render/Camera.h, render/ReferenceRenderer.h, render/Image.h.
// The slab renderer is in slab_renderer.cpp.
#include "common.h"

#include <vdbslab/render/ImageMetrics.h>

#include <vdbslab/render/Camera.h>
#include <vdbslab/render/FrameMemory.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/render/ReferenceRenderer.h>
#include <vdbslab/render/TransferFunction.h>

#include <chrono>
#include <cmath>

namespace vdbslab::python {

namespace {

struct PyRenderer
{
    std::shared_ptr<PyAsset> asset; ///< kept alive for the renderer's lifetime
    std::unique_ptr<ReferenceRenderer> renderer;
    ReferenceRenderOptions options;
    std::string preset;
    ReferenceRenderStats stats;
    double milliseconds = 0.0;
    int width = 0, height = 0;
    std::uint64_t memoryBudgetBytes = 0; ///< a frame over it is refused (FrameMemory.h)
};

/// Up vector the CLI would use: the given one, or the most perpendicular world axis when it is
/// (nearly) parallel to the view direction.
Image imageFromArrays(const py::array& rgba, const py::object& depth)
{
    const auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(rgba);
    if (!a || a.ndim() != 3 || (a.shape(2) != 4 && a.shape(2) != 3))
        throw py::value_error(
            "rgba must be an (H, W, 4) (or (H, W, 3)) float array, premultiplied, in [0, 1]");
    const int h = int(a.shape(0)), w = int(a.shape(1)), c = int(a.shape(2));
    Image img(w, h);
    const float* src = a.data();
    for (std::size_t p = 0; p < std::size_t(w) * h; ++p) {
        for (int k = 0; k < c; ++k) img.rgba[4 * p + k] = src[c * p + k];
        if (c == 3) img.rgba[4 * p + 3] = 1.0f;
    }
    if (!depth.is_none()) {
        const auto d = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(depth);
        if (!d || d.ndim() != 2 || d.shape(0) != h || d.shape(1) != w)
            throw py::value_error("depth must be an (H, W) float array matching rgba");
        img.depth.assign(d.data(), d.data() + d.size());
    }
    return img;
}

py::dict statsDict(const PyRenderer& r)
{
    py::dict d;
    d["rays"] = r.stats.rays;
    d["samples"] = r.stats.samples;
    d["shaded_samples"] = r.stats.shadedSamples;
    d["terminated_rays"] = r.stats.terminatedRays;
    d["milliseconds"] = r.milliseconds;
    d["width"] = r.width;
    d["height"] = r.height;
    d["samples_per_ray"] = r.stats.rays ? double(r.stats.samples) / double(r.stats.rays) : 0.0;
    return d;
}

} // namespace

void bindRender(py::module_& m)
{
    py::class_<Camera>(m, "Camera", R"(Pinhole or orthographic camera in world RAS millimetres (the CLI's).

Camera(eye, lookat=None, direction=None, up=(0, 0, 1), fov=60, width=512, height=512, near=0,
ortho=False, frame=80): give lookat (a point) or direction. up need not be orthogonal to the view
direction; if parallel, the most perpendicular world axis is used (as `vdbslab render` does).
fov: vertical field of view (degrees); near: rays start on this plane (mm from the eye); frame:
orthographic window width in mm (its height is frame * height / width). Image row 0 is the top.)")
        .def(py::init([](py::object eye, py::object lookat, py::object direction, py::object up, double fov,
                         int width, int height, double nearMm, bool ortho, double frame) {
                 Camera c;
                 c.eye = toVec3(eye, "eye");
                 if (lookat.is_none() == direction.is_none())
                     throw py::value_error("Camera: give exactly one of lookat (a point) and direction");
                 c.direction =
                     lookat.is_none() ? toVec3(direction, "direction") : toVec3(lookat, "lookat") - c.eye;
                 c.up = perpendicularUp(c.direction, toVec3(up, "up"));
                 c.fovYDegrees = fov;
                 c.width = width;
                 c.height = height;
                 c.nearMm = nearMm;
                 c.orthographic = ortho;
                 if (!(frame > 0.0)) throw py::value_error("Camera: frame must be positive (mm)");
                 c.orthoHeightMm = frame * height / std::max(width, 1);
                 c.validate();
                 return c;
             }),
             py::arg("eye"), py::arg("lookat") = py::none(), py::arg("direction") = py::none(),
             py::arg("up") = py::make_tuple(0.0, 0.0, 1.0), py::arg("fov") = 60.0, py::arg("width") = 512,
             py::arg("height") = 512, py::arg("near") = 0.0, py::arg("ortho") = false,
             py::arg("frame") = 80.0)
        .def_property(
            "eye", [](const Camera& c) { return fromVec3(c.eye); },
            [](Camera& c, py::handle v) { c.eye = toVec3(v, "eye"); })
        .def_property(
            "direction", [](const Camera& c) { return fromVec3(c.direction); },
            [](Camera& c, py::handle v) { c.direction = toVec3(v, "direction"); })
        .def_property(
            "up", [](const Camera& c) { return fromVec3(c.up); },
            [](Camera& c, py::handle v) { c.up = toVec3(v, "up"); })
        .def_readwrite("fov", &Camera::fovYDegrees)
        .def_readwrite("width", &Camera::width)
        .def_readwrite("height", &Camera::height)
        .def_readwrite("near", &Camera::nearMm)
        .def_readwrite("ortho", &Camera::orthographic)
        .def_readwrite("ortho_height", &Camera::orthoHeightMm)
        .def("validate", &Camera::validate, "Raises vdbslab.Error (naming the field) on an unusable camera.")
        .def(
            "basis",
            [](const Camera& c) {
                openvdb::Vec3d f, r, u;
                c.basis(f, r, u);
                return py::make_tuple(fromVec3(f), fromVec3(r), fromVec3(u));
            },
            "(forward, right, up) unit vectors.")
        .def(
            "ray",
            [](const Camera& c, double px, double py_) {
                c.validate();
                const CameraRay r = c.generateRay(px, py_);
                py::dict d;
                d["origin"] = fromVec3(r.origin);
                d["direction"] = fromVec3(r.direction);
                d["t_min"] = r.tMin;
                d["t_max"] = r.tMax;
                return d;
            },
            py::arg("x"), py::arg("y"),
            "The ray through image point (x, y) in pixels (pixel centres at +0.5).")
        .def("__repr__", [](const Camera& c) {
            return "<vdbslab.Camera " + std::to_string(c.width) + "x" + std::to_string(c.height) +
                   (c.orthographic ? " ortho" : " fov " + std::to_string(c.fovYDegrees)) + ">";
        });

    py::class_<PyRenderer>(m, "ReferenceRenderer", R"(The exact reference ray caster of an asset's density.

ReferenceRenderer(asset, step=0.5, preset='ctc', exhaustive=False, shading=True, tile=32,
termination_alpha=0.99, threaded=True, pixel_pitch=1, refine_threshold=0, beams=True, cpu_dispatch=True,
memory_budget_gib=8). step: sample distance in voxels of the smallest spacing;
preset: transfer function ('ctc' endoluminal, 'soft-tissue', a .json file of control points, or the points [[HU, r, g, b, opacity], ...]: transfer_function()); exhaustive: no empty-space skipping
(same bits, slower); beams: packets of 8x8 rays cross the air as one beam (same bits, faster; off
to measure them); cpu_dispatch: run the march built for AVX2 where the CPU has it (same bits;
march_instruction_set() says which runs; off to measure it); pixel_pitch: one ray per pitch x pitch pixels, upsampled (a preview speed);
refine_threshold: with pixel_pitch > 1, adaptive refinement: rays are cast level by level where
the coarser image bends by more than this (premultiplied RGBA, 0..1); memory_budget_gib: render()
raises ResourceError, before any work, for a camera whose frame with the asset would need more
(the count of `vdbslab render --memory-budget`, docs/python.md).)")
        .def(py::init([](std::shared_ptr<PyAsset> asset, double step, const py::object& preset,
                         bool exhaustive, bool shading, int tile, float terminationAlpha, bool threaded,
                         int pixelPitch, float refineThreshold, bool beams, bool cpuDispatch,
                         double budgetGiB) {
                 if (!asset) throw py::type_error("ReferenceRenderer: asset must be a vdbslab.Asset");
                 auto r = std::make_unique<PyRenderer>();
                 r->asset = asset;
                 TransferFunction tf = transferFunctionArg(preset);
                 r->preset = tf.name();
                 r->renderer = std::make_unique<ReferenceRenderer>(asset->asset.density, std::move(tf));
                 r->options.stepVoxels = step;
                 r->options.exhaustive = exhaustive;
                 r->options.shading = shading;
                 r->options.tileSize = tile;
                 r->options.terminationAlpha = terminationAlpha;
                 r->options.threaded = threaded;
                 r->options.pixelPitch = pixelPitch;
                 r->options.refineThreshold = refineThreshold;
                 r->options.beamSkipping = beams;
                 r->options.cpuDispatch = cpuDispatch;
                 r->options.validate(); // here, not at the first render
                 r->memoryBudgetBytes = gibBytes(budgetGiB, "memory_budget_gib");
                 return r;
             }),
             py::arg("asset"), py::arg("step") = 0.5, py::arg("preset") = "ctc",
             py::arg("exhaustive") = false, py::arg("shading") = true, py::arg("tile") = 32,
             py::arg("termination_alpha") = 0.99f, py::arg("threaded") = true, py::arg("pixel_pitch") = 1,
             py::arg("refine_threshold") = 0.0f, py::arg("beams") = true, py::arg("cpu_dispatch") = true,
             py::arg("memory_budget_gib") = 8.0)
        .def_static("march_instruction_set", &ReferenceRenderer::marchInstructionSet,
                    "The march renders with cpu_dispatch run: 'avx2' (GCC and Clang builds for x86-64, CPUs "
                    "with AVX2) or 'baseline'.")
        .def(
            "render",
            [](PyRenderer& self, const Camera& camera, bool withDepth) -> py::object {
                camera.validate();
                checkFrameMemory(referenceFrameCost(), camera.width, camera.height, self.asset->asset,
                                 self.memoryBudgetBytes, "raise the renderer's memory_budget_gib");
                PyInterrupter intr;
                ReferenceRenderOptions opt = self.options;
                opt.interrupter = &intr;
                // The C++ renderer is thread-safe; the figures of the last frame are this object's,
                // so they are set with the GIL held, never by the released render of another thread.
                ReferenceRenderStats stats;
                double milliseconds = 0.0;
                Image img = intr.run([&] {
                    const auto t0 = std::chrono::steady_clock::now();
                    Image i = self.renderer->render(camera, opt, &stats);
                    milliseconds =
                        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                            .count();
                    return i;
                });
                self.stats = stats;
                self.milliseconds = milliseconds;
                self.width = img.width;
                self.height = img.height;
                const py::ssize_t h = img.height, w = img.width;
                py::array_t<float> rgba = adoptVector(std::move(img.rgba), {h, w, 4});
                if (!withDepth) return rgba;
                return py::make_tuple(rgba, adoptVector(std::move(img.depth), {h, w}));
            },
            py::arg("camera"), py::arg("depth") = false,
            R"(Renders one frame: float32 array (height, width, 4), premultiplied RGBA, row 0 = top (the
C++ image buffer itself, no copy). With depth=True, (rgba, depth) where depth (height, width) is the
first-hit distance in mm along the ray (inf where nothing was hit). Ctrl-C raises KeyboardInterrupt.)")
        .def_property_readonly(
            "stats", [](const PyRenderer& r) { return statsDict(r); },
            "Of the last render: rays, samples, shaded_samples, terminated_rays, "
            "samples_per_ray, milliseconds, width, height.")
        .def_property_readonly("asset", [](const PyRenderer& r) { return r.asset; })
        .def_property_readonly("preset", [](const PyRenderer& r) { return r.preset; })
        .def_property_readonly("step", [](const PyRenderer& r) { return r.options.stepVoxels; })
        .def_property_readonly("exhaustive", [](const PyRenderer& r) { return r.options.exhaustive; })
        .def_property_readonly("voxel_size_mm", [](const PyRenderer& r) { return r.renderer->voxelSizeMm(); })
        .def_property_readonly("index_bounds",
                               [](const PyRenderer& r) {
                                   const openvdb::BBoxd b = r.renderer->indexBounds();
                                   return py::make_tuple(fromVec3(b.min()), fromVec3(b.max()));
                               })
        .def(
            "occupied_brick_fraction",
            [](const PyRenderer& r) {
                py::gil_scoped_release nogil;
                return r.renderer->occupiedBrickFraction();
            },
            "Fraction of 2^3 bricks inside the bounds that must be sampled (builds the skip structure).")
        .def(
            "acceleration_bytes",
            [](const PyRenderer& r) {
                py::gil_scoped_release nogil;
                return r.renderer->accelerationBytes();
            },
            "Memory of the empty-space-skipping structure (builds it).");

    m.def("presets", &TransferFunction::presetNames, "Transfer function preset names.");
    m.def(
        "transfer_function",
        [](const py::object& preset) {
            return fromJson(transferFunctionToJson(transferFunctionArg(preset)));
        },
        py::arg("preset"),
        "The transfer function a renderer's `preset` names (a preset, a .json file, or points) as the dict "
        "a .json file holds: format, version, name, reference_step_voxels, points [[HU, r, g, b, opacity], "
        "...]. json.dump it to start a transfer function of one's own from a preset.");

    m.def(
        "write_image",
        [](py::object path, const py::array& rgba, py::object depth) {
            const std::string p = pathText(path);
            const Image img = imageFromArrays(rgba, depth);
            py::gil_scoped_release nogil;
            writeImage(img, p);
        },
        py::arg("path"), py::arg("rgba"), py::arg("depth") = py::none(),
        "Writes (H, W, 4) premultiplied RGBA by extension through OpenImageIO: 8-bit PNG/JPEG/TIFF, or half "
        "float EXR (with depth as a float Z channel when given). Atomic; OutputError on failure.");
    m.def(
        "write_depth",
        [](py::object path, const py::array& depth) {
            const std::string p = pathText(path);
            const auto d = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(depth);
            if (!d || d.ndim() != 2) throw py::value_error("depth must be an (H, W) float array");
            Image img(int(d.shape(1)), int(d.shape(0)));
            img.depth.assign(d.data(), d.data() + d.size());
            py::gil_scoped_release nogil;
            writeDepth(img, p);
        },
        py::arg("path"), py::arg("depth"),
        "Writes depth alone: EXR float Z (inf kept), or 16-bit PNG ([min hit, max hit] -> [1, 65535], no hit "
        "0).");
    m.def(
        "read_image",
        [](py::object path) {
            const std::string p = pathText(path);
            Image img;
            {
                py::gil_scoped_release nogil;
                img = readImage(p);
            }
            const py::ssize_t h = img.height, w = img.width;
            return adoptVector(std::move(img.rgba), {h, w, 4});
        },
        py::arg("path"), "Reads any OpenImageIO image as premultiplied RGBA float32 (H, W, 4); InputError.");

    // The error half of every speed figure, as the bench measures it, for frames made in Python.
    m.def(
        "compare_images",
        [](const py::array& test, const py::array& reference) {
            const Image a = imageFromArrays(test, py::none()), b = imageFromArrays(reference, py::none());
            ImageError e;
            {
                py::gil_scoped_release nogil;
                e = compareImages(a, b);
            }
            py::dict d;
            d["psnr_db"] = e.psnrDb;
            d["ssim"] = e.ssim;
            d["max_abs"] = e.maxAbs;
            d["fraction_off_4"] = e.fractionOff4;
            return d;
        },
        py::arg("test"), py::arg("reference"),
        "Error of `test` against `reference`, (H, W, 4) premultiplied RGBA (or (H, W, 3)), compared as "
        "displayed (RGB over black; alpha is not compared), as `vdbslab bench` measures every frame: "
        "dict psnr_db (inf when identical), ssim (of the luma, 8x8 windows), max_abs, fraction_off_4 "
        "(pixels with a channel off by more than 4/255). Error when the sizes differ or a value is not "
        "finite.");
    m.def(
        "mean_abs_difference",
        [](const py::array& a, const py::array& b) {
            const Image x = imageFromArrays(a, py::none()), y = imageFromArrays(b, py::none());
            py::gil_scoped_release nogil;
            return meanAbsDifference(x, y);
        },
        py::arg("a"), py::arg("b"),
        "Mean |a - b| over the R, G, B values: the frame-to-frame change `vdbslab bench` reports for "
        "temporal stability (popping). Error when the sizes differ.");
}

} // namespace vdbslab::python
