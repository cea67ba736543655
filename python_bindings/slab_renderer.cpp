// vdbslab Python module: render/SlabRenderer.h (the slab renderer, same Camera and image layout
// as ReferenceRenderer).
#include "common.h"

#include <vdbslab/bench/FlythroughBench.h>
#include <vdbslab/render/FrameMemory.h>
#include <vdbslab/render/SlabRenderer.h>
#include <vdbslab/segment/Centerline.h>

#include <chrono>

namespace vdbslab::python {

namespace {

struct PySlabRenderer
{
    std::shared_ptr<PyAsset> asset; ///< kept alive for the renderer's lifetime
    std::unique_ptr<SlabRenderer> renderer;
    /// The renderer's caches are state (not thread-safe): calls from several Python threads, each
    /// running with the GIL released, take turns.
    std::mutex mutex;
    SlabFrameStats stats; ///< of the last frame; set with the GIL held
    double milliseconds = 0.0;
    std::uint64_t memoryBudgetBytes = 0; ///< a frame over it is refused (FrameMemory.h)
};

py::dict statsDict(const PySlabRenderer& r)
{
    const SlabFrameStats& s = r.stats;
    py::dict d;
    d["axis"] = s.axis;
    d["milliseconds"] = r.milliseconds;
    d["ms_visibility"] = s.msVisibility;
    d["ms_eye_layer"] = s.msEyeLayer;
    d["ms_slab_render"] = s.msSlabRender;
    d["ms_warp"] = s.msWarp;
    d["ms_composite"] = s.msComposite;
    d["slabs_visible"] = s.slabsVisible;
    d["slabs_exact"] = s.slabsExact;
    d["hole_pixels"] = s.holePixels;
    d["ms_holes"] = s.msHoles;
    d["near_field_rays"] = s.nearFieldRays;
    d["ms_near_field"] = s.msNearField;
    d["slabs_rendered"] = s.slabsRendered;
    d["slabs_reused"] = s.slabsReused;
    d["prefetch_hits"] = s.prefetchHits;
    d["disk_hits"] = s.diskHits;
    d["disk_writes"] = s.diskWrites;
    d["disk_evictions"] = s.diskEvictions;
    d["host_hits"] = s.hostHits;
    d["host_misses"] = s.hostMisses;
    d["host_evictions"] = s.hostEvictions;
    d["texture_hits"] = s.textureHits;
    d["texture_misses"] = s.textureMisses;
    d["texture_evictions"] = s.textureEvictions;
    d["triangles"] = s.triangles;
    d["fragments"] = s.fragments;
    d["bytes_uploaded"] = s.bytesUploaded;
    d["compositor"] = s.compositor;
    return d;
}

} // namespace

/// The renderer polls `intr` (Ctrl-C) for the length of one call, and nothing after it.
struct InterrupterForCall
{
    InterrupterForCall(SlabRenderer& r, Interrupter& intr) : renderer(r) { renderer.setInterrupter(&intr); }
    ~InterrupterForCall() { renderer.setInterrupter(nullptr); }
    SlabRenderer& renderer;
};

void bindSlabRenderer(py::module_& m)
{
    py::class_<PySlabRenderer>(m, "SlabRenderer",
                               R"(The slab renderer (Li, Kaufman, Kreeger 2001; docs/slab-renderer.md).

SlabRenderer(asset, warp='mesh', cache='host+texture', compositor='auto', tolerance=3.0,
exact_layers=0, step=0.5, preset='ctc', per_slab_direction=False, threaded=True,
exact_pixel_pitch=1, shading=True, exact_refine_threshold=0, disk_cache='', disk_cache_bytes=4 GiB,
mesh_merge=1.0, switch_blend_degrees=None, switch_fade_frames=0, deferred_shading=True,
hole_fill=0.5, thickness=0, mesh_grid=4, pixel_spacing=0.5, margin=2, termination_alpha=0.99,
mipmesh_error_px=1.0, host_cache_bytes=512 MiB, texture_cache_bytes=256 MiB, memory_budget_gib=8,
near_field_mm=50, near_field_pitch=8).
warp: 'plane', 'portal', 'mesh', 'mipmesh'; cache: 'none', 'host', 'host+texture'; compositor: 'auto' (GL on a
hardware driver, else cpu), 'cpu', 'gl'; tolerance: slab image reuse, degrees; exact_layers: layers
nearest the eye ray cast exactly in perspective, with one ray per exact_pixel_pitch^2 pixels
(upsampled), refined adaptively with exact_refine_threshold (as ReferenceRenderer's
refine_threshold); shading: gradient Phong shading of the slab images
(as ReferenceRenderer's); disk_cache: a folder for the on-disk slab image database (L3: read
before casting, filled by every cast, keyed by the inputs so never stale; least recently used
images deleted beyond disk_cache_bytes); mesh_merge: the mesh warp draws grid blocks planar within
this many voxels as two triangles (0: the paper's regular grid); switch_blend_degrees: blend the
two nearest slab sets within this many degrees of their boundary (None: 10, or 0 with a fade);
switch_fade_frames: cross-fade each set switch over this many frames instead (both 0: switch at
once; docs/slab-renderer.md);
deferred_shading: light each fragment with its own pixel's ray instead of the slab's projection
direction (False: the paper's baked lighting; docs/slab-renderer.md, "Deferred shading");
hole_fill: ray cast exactly the pixels the slabs left below this opacity (0: off; docs/slab-renderer.md,
"Holes"). The defaults of the last three are the least popping, most accurate setting measured
(docs/slab-renderer.md, "Defaults"); switch_blend_degrees=0, deferred_shading=False, hole_fill=0 is
the paper's method; thickness: slab thickness in voxels (0: the asset's stored sets, else the
default of about 12 mm; the sets are shared with Asset.slabs()); mesh_grid: the mesh and mipmesh
warps' vertex spacing in slab image pixels (4: 2 voxels, the paper's 2x2 grid); pixel_spacing: slab
image pixel spacing in voxels (the paper's 0.5); margin: voxels the slab boxes grow by (the wall
beyond the lumen); termination_alpha: where the slab casts and the CPU compositor stop;
mipmesh_error_px: the mipmesh's largest projected geometric error; host_cache_bytes,
texture_cache_bytes: the L2 and GL texture cache budgets; memory_budget_gib: render() raises
ResourceError, before any work, for a camera whose frame with the asset would need more (the
count of `vdbslab render --memory-budget`; the caches' budgets are apart); near_field_mm: ray cast
exactly, in front of the slabs, what lies within this many mm of the eye, one ray per
near_field_pitch^2 pixels (0: off; it moves with the eye, so plane crossings and set switches do
not pop; docs/slab-renderer.md, "Exact near field"). Keeps caches between
frames: calls from several threads take turns (one renderer per thread renders in parallel; any
thread may use a renderer, a GL one too).)")
        .def(py::init([](std::shared_ptr<PyAsset> asset, const std::string& warp, const std::string& cache,
                         const std::string& compositor, double tolerance, int exactLayers, double step,
                         const py::object& preset, bool perSlabDirection, bool threaded, int exactPixelPitch,
                         bool shading, float exactRefineThreshold, const std::string& diskCache,
                         std::uint64_t diskCacheBytes, double meshMerge, py::object switchBlendDegrees,
                         int switchFadeFrames, bool deferredShading, float holeFill, int thickness,
                         int meshGrid, double pixelSpacing, int margin, float terminationAlpha,
                         double mipmeshError, std::uint64_t hostCacheBytes, std::uint64_t textureCacheBytes,
                         double budgetGiB, double nearFieldMm, int nearFieldPitch) {
                 if (!asset) throw py::type_error("SlabRenderer: asset must be a vdbslab.Asset");
                 SlabRenderOptions o;
                 o.warp = parseWarpMode(warp);
                 o.cache = parseCacheMode(cache);
                 o.compositor = parseCompositor(compositor);
                 o.toleranceDeg = tolerance;
                 o.exactLayers = exactLayers;
                 o.exactPixelPitch = exactPixelPitch;
                 o.exactRefineThreshold = exactRefineThreshold;
                 o.stepVoxels = step;
                 o.perSlabDirection = perSlabDirection;
                 o.threaded = threaded;
                 o.shading = shading;
                 o.diskCachePath = diskCache;
                 o.diskCacheBytes = diskCacheBytes;
                 o.meshPlanarToleranceVoxels = meshMerge;
                 // None: the default blend, which gives way to a fade (its alternative); both given
                 // and non-zero, the renderer refuses them.
                 if (switchBlendDegrees.is_none()) {
                     o = o.withSwitchFade(switchFadeFrames);
                 } else {
                     o.switchBlendDegrees = switchBlendDegrees.cast<double>();
                     o.switchFadeFrames = switchFadeFrames;
                 }
                 o.deferredShading = deferredShading;
                 o.holeFillAlpha = holeFill;
                 o.nearFieldMm = nearFieldMm;
                 o.nearFieldPixelPitch = nearFieldPitch;
                 o.meshGridPixels = meshGrid;
                 o.mipmeshBaseGridPixels = meshGrid;
                 o.pixelSpacingVoxels = pixelSpacing;
                 o.marginVoxels = margin;
                 o.terminationAlpha = terminationAlpha;
                 o.mipmeshScreenErrorPx = mipmeshError;
                 o.hostCacheBytes = std::size_t(hostCacheBytes);
                 o.textureCacheBytes = std::size_t(textureCacheBytes);
                 if (thickness < 0) throw py::value_error("SlabRenderer: thickness must be >= 0 voxels");
                 auto r = std::make_unique<PySlabRenderer>();
                 r->asset = asset;
                 r->memoryBudgetBytes = gibBytes(budgetGiB, "memory_budget_gib");
                 const TransferFunction tf = transferFunctionArg(preset);
                 PyInterrupter intr; // building slab sets of a large lumen takes a while
                 intr.run([&] {
                     // The asset's own sets (Asset.slabs() shares them): stored, cached or built.
                     const std::shared_ptr<const SlabSets> sets = assetSlabSets(*asset, thickness, &intr);
                     r->renderer = std::make_unique<SlabRenderer>(asset->asset.density, asset->asset.lumen,
                                                                  sets, tf, o);
                 });
                 return r;
             }),
             py::arg("asset"), py::arg("warp") = "mesh", py::arg("cache") = "host+texture",
             py::arg("compositor") = "auto", py::arg("tolerance") = 3.0, py::arg("exact_layers") = 0,
             py::arg("step") = 0.5, py::arg("preset") = "ctc", py::arg("per_slab_direction") = false,
             py::arg("threaded") = true, py::arg("exact_pixel_pitch") = 1, py::arg("shading") = true,
             py::arg("exact_refine_threshold") = 0.0f, py::arg("disk_cache") = "",
             py::arg("disk_cache_bytes") = std::uint64_t(4) << 30, py::arg("mesh_merge") = 1.0,
             py::arg("switch_blend_degrees") = py::none(), py::arg("switch_fade_frames") = 0,
             py::arg("deferred_shading") = SlabRenderOptions{}.deferredShading,
             py::arg("hole_fill") = SlabRenderOptions{}.holeFillAlpha, py::arg("thickness") = 0,
             py::arg("mesh_grid") = SlabRenderOptions{}.meshGridPixels,
             py::arg("pixel_spacing") = SlabRenderOptions{}.pixelSpacingVoxels,
             py::arg("margin") = SlabRenderOptions{}.marginVoxels,
             py::arg("termination_alpha") = SlabRenderOptions{}.terminationAlpha,
             py::arg("mipmesh_error_px") = SlabRenderOptions{}.mipmeshScreenErrorPx,
             py::arg("host_cache_bytes") = std::uint64_t(SlabRenderOptions{}.hostCacheBytes),
             py::arg("texture_cache_bytes") = std::uint64_t(SlabRenderOptions{}.textureCacheBytes),
             py::arg("memory_budget_gib") = 8.0, py::arg("near_field_mm") = SlabRenderOptions{}.nearFieldMm,
             py::arg("near_field_pitch") = SlabRenderOptions{}.nearFieldPixelPitch)
        .def(
            "render",
            [](PySlabRenderer& self, const Camera& camera, bool withDepth) -> py::object {
                camera.validate();
                checkFrameMemory(slabFrameCost(self.renderer->options()), camera.width, camera.height,
                                 self.asset->asset, self.memoryBudgetBytes,
                                 "raise the renderer's memory_budget_gib");
                Image img;
                SlabFrameStats stats;
                double milliseconds = 0.0;
                {
                    const std::unique_lock<std::mutex> lock = lockReleasingGil(self.mutex);
                    PyInterrupter intr;
                    const InterrupterForCall polled(*self.renderer, intr);
                    intr.run([&] {
                        const auto t0 = std::chrono::steady_clock::now();
                        img = self.renderer->render(camera, &stats);
                        milliseconds =
                            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                                .count();
                    });
                }
                self.stats = stats;
                self.milliseconds = milliseconds;
                const py::ssize_t h = img.height, w = img.width;
                py::array_t<float> rgba = adoptVector(std::move(img.rgba), {h, w, 4});
                if (!withDepth) return rgba;
                return py::make_tuple(rgba, adoptVector(std::move(img.depth), {h, w}));
            },
            py::arg("camera"), py::arg("depth") = false,
            R"(Renders one frame: float32 (height, width, 4) premultiplied RGBA, row 0 = top, as
ReferenceRenderer.render (depth=True: also the first-hit distance in mm, inf where none).)")
        .def(
            "prefetch",
            [](PySlabRenderer& self, const std::vector<Camera>& upcoming, std::size_t maxImages) {
                const std::unique_lock<std::mutex> lock = lockReleasingGil(self.mutex);
                PyInterrupter intr;
                const InterrupterForCall polled(*self.renderer, intr);
                return intr.run([&] { return self.renderer->prefetch(upcoming, maxImages); });
            },
            py::arg("cameras"), py::arg("max_images") = 4,
            R"(Casts into the host cache, ahead, the slab images that render() will need for `cameras`
(nearest first: the next frames of a path) and does not hold yet, at most max_images of them;
returns how many (the paper's future work; frames are the same with or without it). stats
['prefetch_hits'] counts the later hits on them.)")
        .def_property_readonly(
            "stats", [](const PySlabRenderer& r) { return statsDict(r); },
            "Of the last frame: slabs visible / exact / rendered / reused, cache hits and misses, "
            "triangles, fragments, bytes uploaded, ms per stage, compositor.")
        .def_property_readonly("compositor",
                               [](const PySlabRenderer& r) { return r.renderer->compositorName(); })
        .def_property_readonly("compositor_reason",
                               [](const PySlabRenderer& r) { return r.renderer->compositorReason(); })
        .def("clear_caches",
             [](PySlabRenderer& r) {
                 const std::unique_lock<std::mutex> lock = lockReleasingGil(r.mutex);
                 r.renderer->clearCaches();
             })
        .def_property_readonly("asset", [](const PySlabRenderer& r) { return r.asset; });

    m.def(
        "bench",
        [](std::shared_ptr<PyAsset> asset, int frames, int width, int height, double fov,
           const std::string& sweep, const std::string& preset, double memoryMib, double budgetGiB) {
            if (!asset) throw py::type_error("bench: asset must be a vdbslab.Asset");
            if (!(memoryMib >= 0.0 && memoryMib <= 1e9))
                throw py::value_error("bench: memory_mib must be in [0, 1e9]");
            BenchOptions o;
            o.frames = frames, o.width = width, o.height = height, o.fovDeg = fov, o.preset = preset;
            o.memoryBudgetBytes = std::uint64_t(memoryMib * double(1 << 20)); // in range: checked above
            o.configs = benchSweep(sweep);
            o.frameBudgetBytes = gibBytes(budgetGiB, "memory_budget_gib");
            checkBenchFrameMemory(o.configs, width, height, o.frameBudgetBytes, "raise memory_budget_gib");
            PyInterrupter intr;
            o.interrupter = &intr;
            const Asset a = asset->snapshot();
            const BenchReport rep = intr.run([&] { return runFlythroughBench(a, o); });
            // The same dictionary as bench.json (one definition of the report's fields).
            return py::module_::import("json").attr("loads")(benchJson(rep));
        },
        py::arg("asset"), py::arg("frames") = 300, py::arg("width") = 512, py::arg("height") = 512,
        py::arg("fov") = 60.0, py::arg("sweep") = "default", py::arg("preset") = BenchOptions{}.preset,
        py::arg("memory_mib") = 0.0, py::arg("memory_budget_gib") = 8.0,
        R"(The fly-through benchmark (`vdbslab bench`): every frame along the centerline by the exact
reference and by each configuration of the sweep families in `sweep` (comma-separated: default,
thickness, tolerance, step, grid, switch, pitch, prefetch, disk, warm, shading, or all; as `vdbslab bench --sweep`),
all with the transfer function `preset` ('ctc' or 'soft-tissue', as `--preset`). Rows whose cache
budgets exceed `memory_mib` together run in later passes along the path (0: three fifths of the
memory available; as `--memory-mib`), and so do rows whose frames exceed `memory_budget_gib`
beside the reference's (as `--memory-budget`: 128 bytes a pixel for the reference's, 40 a
reference row, 84 a slab row, 20 more with exact layers, and 256 MiB); a width x height at which even one row alone would
not fit raises ResourceError before any work.
Returns the bench.json dictionary:
{'reference_median_ms', 'frames', 'preset', 'configs': [{'config', 'median_ms', 'fps', 'psnr_median_db'
(None when identical to the reference), 'ssim_median', ..., 'per_frame': [{'ms', 'psnr_db',
'ssim', 'change', 'event', 'slabs_cast'}]}]}.
The GIL is released while it runs; Ctrl-C raises KeyboardInterrupt.)");
}

} // namespace vdbslab::python
