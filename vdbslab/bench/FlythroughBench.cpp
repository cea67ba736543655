// vdbslab: the fly-through benchmark (see include/vdbslab/bench/FlythroughBench.h). Per frame the
// reference is rendered first and every configuration renders the same camera right after it, so
// all are timed under the same machine load; each slab renderer keeps its caches across frames.
// Rows whose caches would not fit in memory together fly the path in later passes
// (bench/BenchMemory.h), each with the reference rendered again.
#include <vdbslab/bench/FlythroughBench.h>
#include <vdbslab/render/FrameMemory.h>
#include <vdbslab/render/TransferFunctionFile.h>

#include <vdbslab/asset/Asset.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/slab/SlabSet.h>
#include <vdbslab/util/Error.h>

#include "bench/BenchMemory.h"
#include "bench/Quantile.h"
#include "render/SkipStructure.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <unistd.h>

namespace vdbslab {

using bench_detail::quantile;

namespace {

std::uint64_t peakRss()
{
    return bench_detail::procBytes("/proc/self/status", "VmHWM:");
}

/// Resets the kernel's resident-set high-water mark to the current resident set (Linux >= 4.0,
/// proc(5) clear_refs "5"), so that the next peakRss() covers only what ran in between. False where
/// the kernel does not allow it.
bool resetPeakRss()
{
    std::ofstream f("/proc/self/clear_refs");
    f << "5";
    f.flush();
    return bool(f);
}

BenchConfig slabConfig(const std::string& name, WarpMode warp, CacheMode cache, int exactLayers)
{
    BenchConfig c;
    c.name = name;
    c.slab.warp = warp;
    c.slab.cache = cache;
    c.slab.exactLayers = exactLayers;
    return c;
}

/// The paper's method in place of the renderer's defaults (SlabRenderOptions::paperMethod).
BenchConfig paperMethod(BenchConfig c)
{
    c.slab = c.slab.paperMethod();
    return c;
}

} // namespace

std::vector<BenchConfig> defaultBenchConfigs()
{
    std::vector<BenchConfig> c;
    BenchConfig ex;
    ex.name = "reference exhaustive";
    ex.reference = ex.exhaustive = true;
    c.push_back(ex);
    for (const auto& [name, cache] :
         {std::pair{"slab mesh, no cache", CacheMode::None},
          std::pair{"slab mesh, host cache", CacheMode::Host},
          std::pair{"slab mesh, host + texture cache", CacheMode::HostAndTexture}})
        c.push_back(slabConfig(name, WarpMode::Mesh, cache, 0));
    // The renderer's defaults against the paper's method, in the same run.
    c.push_back(paperMethod(
        slabConfig("slab mesh, the paper's method", WarpMode::Mesh, CacheMode::HostAndTexture, 0)));
    for (const auto& [name, warp] :
         {std::pair{"slab plane", WarpMode::Plane}, std::pair{"slab portal", WarpMode::Portal},
          std::pair{"slab mipmesh", WarpMode::MipMesh}})
        c.push_back(slabConfig(name, warp, CacheMode::HostAndTexture, 0));
    c.push_back(slabConfig("slab mesh, 1 exact layer", WarpMode::Mesh, CacheMode::HostAndTexture, 1));
    c.push_back(slabConfig("slab mesh, 2 exact layers", WarpMode::Mesh, CacheMode::HostAndTexture, 2));
    return c;
}

std::vector<std::string> benchSweepFamilies()
{
    return {"default", "thickness", "tolerance", "step", "grid",    "switch",
            "pitch",   "prefetch",  "disk",      "warm", "shading", "near"};
}

namespace {

std::vector<BenchConfig> sweepFamily(const std::string& family)
{
    std::vector<BenchConfig> c;
    auto mesh = [](const std::string& name) {
        return slabConfig(name, WarpMode::Mesh, CacheMode::HostAndTexture, 0);
    };
    if (family == "default") return defaultBenchConfigs();
    if (family == "thickness") {
        for (int mm : {6, 12, 24}) { // half, the default (kDefaultSlabThicknessMm) and twice
            BenchConfig b = mesh("slab mesh, thickness " + std::to_string(mm) + " mm");
            b.thicknessMm = mm;
            c.push_back(b);
        }
    } else if (family == "tolerance") {
        for (int deg : {2, 5, 10}) {
            BenchConfig b = mesh("slab mesh, tolerance " + std::to_string(deg) + " deg");
            b.slab.toleranceDeg = deg;
            c.push_back(b);
        }
    } else if (family == "step") {
        for (const auto& [label, step] :
             {std::pair{"1.0", 1.0}, std::pair{"0.5", 0.5}, std::pair{"0.25", 0.25}}) {
            BenchConfig ref;
            ref.name = std::string("reference, step ") + label;
            ref.reference = true;
            ref.stepVoxels = step;
            c.push_back(ref);
            BenchConfig b = mesh(std::string("slab mesh, step ") + label);
            b.stepVoxels = step;
            c.push_back(b);
        }
    } else if (family == "grid") {
        for (int px : {4, 2, 1}) { // the paper's regular grids (Table 2)
            BenchConfig b = mesh("slab mesh, grid " + std::to_string(px) + "x" + std::to_string(px) + " px");
            b.slab.meshGridPixels = px;
            b.slab.meshPlanarToleranceVoxels = 0.0;
            c.push_back(b);
        }
        for (double v : {1.0, 4.0}) { // the default and a looser restricted quadtree
            BenchConfig b = mesh("slab mesh, grid 4x4 px, planar blocks within " + std::to_string(int(v)) +
                                 " voxel" + (v == 1.0 ? "" : "s") + " merged");
            b.slab.meshPlanarToleranceVoxels = v;
            c.push_back(b);
        }
    } else if (family == "switch") { // with the unfaded row, so that the fade is weighed in one run
        for (int n : {0, 4, 8}) {
            BenchConfig b =
                mesh(n == 0 ? std::string("slab mesh, set switch not faded")
                            : "slab mesh, set switch faded over " + std::to_string(n) + " frames");
            b.slab.switchBlendDegrees = 0.0; // the blend would take the fade's place
            b.slab.switchFadeFrames = n;
            c.push_back(b);
        }
        for (int deg : {5, 10, 20}) {
            BenchConfig b =
                mesh("slab mesh, sets blended within " + std::to_string(deg) + " deg of a set boundary");
            b.slab.switchBlendDegrees = deg;
            c.push_back(b);
        }
    } else if (family == "pitch") {
        for (int p : {2, 4, 8}) {
            BenchConfig ref;
            ref.name = "reference, 1 ray per " + std::to_string(p) + "x" + std::to_string(p) + " px";
            ref.reference = true;
            ref.pixelPitch = p;
            c.push_back(ref);
        }
        for (int p : {4, 8}) { // adaptive refinement (Levoy 1990) at 8/255
            BenchConfig ref;
            ref.name = "reference, 1 ray per " + std::to_string(p) + "x" + std::to_string(p) + " px, refined";
            ref.reference = true;
            ref.pixelPitch = p;
            ref.refineThreshold = 8.0f / 255.0f;
            c.push_back(ref);
        }
        for (int layers : {1, 2})
            for (int p : {2, 4}) {
                BenchConfig b =
                    mesh("slab mesh, " + std::to_string(layers) + " exact layer" + (layers > 1 ? "s" : "") +
                         " at 1 ray per " + std::to_string(p) + "x" + std::to_string(p) + " px");
                b.slab.exactLayers = layers;
                b.slab.exactPixelPitch = p;
                c.push_back(b);
            }
    } else if (family == "prefetch") {
        for (int budget : {2, 4}) {
            BenchConfig b =
                mesh("slab mesh, prefetch 8 frames ahead, " + std::to_string(budget) + " images per frame");
            b.prefetchFrames = 8;
            b.prefetchBudget = budget;
            c.push_back(b);
        }
    } else if (family == "disk") {
        BenchConfig b = mesh("slab mesh, L3 disk cache, filling");
        b.diskCache = "l3";
        c.push_back(b);
        b.name = "slab mesh, L3 disk cache, filled by the row above";
        c.push_back(b);
    } else if (family == "warm") {
        for (const CompositorKind k : {CompositorKind::Cpu, CompositorKind::Gl}) {
            BenchConfig b = mesh(std::string("slab mesh, warm caches, ") +
                                 (k == CompositorKind::Cpu ? "CPU" : "GL") + " compositor");
            b.slab.compositor = k;
            b.warm = true;
            c.push_back(b);
        }
        BenchConfig regular = c.front(); // what the merged blocks save, in the same run
        regular.name += ", regular grid";
        regular.slab.meshPlanarToleranceVoxels = 0.0;
        c.push_back(regular);
        for (std::size_t k = 0; k < 2; ++k) { // the paper's method, against each default row
            BenchConfig paper = paperMethod(c[k]);
            paper.name += ", the paper's method"; // lighting baked, holes left, one set
            c.push_back(paper);
        }
    } else if (family == "shading") { // from the paper's method to the defaults, one step a row
        BenchConfig baked =
            paperMethod(mesh("slab mesh, CPU compositor, shading baked into the slab images"));
        baked.slab.compositor = CompositorKind::Cpu;
        c.push_back(baked);
        BenchConfig deferred = baked;
        deferred.name = "slab mesh, CPU compositor, deferred shading";
        deferred.slab.deferredShading = true;
        c.push_back(deferred);
        // The renderer's defaults, one at a time, then both (the last row: the defaults).
        const SlabRenderOptions defaults;
        std::ostringstream holesName, blendName;
        holesName << ", holes below opacity " << defaults.holeFillAlpha << " cast exactly";
        blendName << ", sets blended within " << defaults.switchBlendDegrees << " deg of a set boundary";
        BenchConfig holes = deferred; // the pixels no slab covered, cast exactly
        holes.name += holesName.str();
        holes.slab.holeFillAlpha = defaults.holeFillAlpha;
        deferred.name += blendName.str(); // the least popping
        deferred.slab.switchBlendDegrees = defaults.switchBlendDegrees;
        c.push_back(deferred);
        c.push_back(holes);
        holes.name = deferred.name + holesName.str();
        holes.slab.switchBlendDegrees = defaults.switchBlendDegrees;
        c.push_back(holes);
        holes.name += ", exact near field " + std::to_string(int(defaults.nearFieldMm)) + " mm";
        holes.slab.nearFieldMm = defaults.nearFieldMm;
        c.push_back(holes);
    } else if (family == "near") { // the defaults' row first, so that the near field is weighed in one run
        c.push_back(mesh("slab mesh, host + texture cache"));
        BenchConfig none = mesh("slab mesh, no near field");
        none.slab.nearFieldMm = 0.0;
        c.push_back(none);
        const SlabRenderOptions defaults;
        const int p = defaults.nearFieldPixelPitch;
        for (const auto& [mm, pitch] :
             {std::pair{20.0, p}, std::pair{30.0, p}, std::pair{40.0, p}, std::pair{70.0, p},
              std::pair{defaults.nearFieldMm, 2}, std::pair{defaults.nearFieldMm, 4}}) {
            BenchConfig b =
                mesh("slab mesh, exact near field " + std::to_string(int(mm)) + " mm at 1 ray per " +
                     std::to_string(pitch) + "x" + std::to_string(pitch) + " px");
            b.slab.nearFieldMm = mm;
            b.slab.nearFieldPixelPitch = pitch;
            c.push_back(b);
        }
    } else {
        std::string known;
        for (const std::string& f : benchSweepFamilies()) known += (known.empty() ? "" : ", ") + f;
        throw Error("bench: unknown sweep '" + family + "' (known: " + known + ", all)");
    }
    return c;
}

} // namespace

std::vector<BenchConfig> benchSweep(const std::string& families)
{
    std::vector<std::string> names;
    std::stringstream list(families);
    for (std::string f; std::getline(list, f, ',');) {
        f.erase(0, f.find_first_not_of(" \t"));
        f.erase(f.find_last_not_of(" \t") + 1);
        if (f == "all") {
            for (const std::string& g : benchSweepFamilies()) names.push_back(g);
        } else if (!f.empty()) {
            names.push_back(f);
        }
    }
    if (names.empty()) throw Error("bench: empty sweep list");
    std::vector<BenchConfig> out;
    for (const std::string& f : names)
        for (BenchConfig& b : sweepFamily(f))
            if (std::none_of(out.begin(), out.end(), [&](const BenchConfig& o) { return o.name == b.name; }))
                out.push_back(std::move(b));
    return out;
}

BenchReport runFlythroughBench(const Asset& asset, const BenchOptions& options)
{
    if (!asset.lumen) throw Error("bench: the asset has no lumen grid");
    std::optional<Centerline> cl = loadCenterline(asset);
    if (!cl) {
        CenterlineOptions co;
        co.interrupter = options.interrupter;
        cl = computeCenterline(*asset.lumen, co);
    }
    auto sets = std::make_shared<const SlabSets>(slabSetsOf(asset, 0, options.interrupter));
    if (cl->paths.empty()) throw EmptyResultError("bench: the asset's stored centerline has no path");
    return runFlythroughBench(asset, std::move(sets), cl->paths.front(), options);
}

BenchReport runFlythroughBench(const Asset& asset, std::shared_ptr<const SlabSets> sets,
                               const std::vector<CameraPathPoint>& path, const BenchOptions& o)
{
    if (!asset.density || !asset.lumen) throw Error("bench: the asset has no density or lumen grid");
    if (path.size() < 2) throw Error("bench: the camera path has fewer than two points");
    if (o.frames < 1 || o.width < 1 || o.height < 1) throw Error("bench: frames and image size must be >= 1");
    const TransferFunction tf = loadTransferFunction(o.preset);
    const std::vector<CameraPathPoint> poses = resamplePath(path, o.frames);

    // The configurations' renderers (slab renderers keep their caches over the whole path).
    ReferenceRenderer reference(asset.density, tf);
    reference.skipStructure();
    // Slab sets per thickness: the run's own, and one built set per other thickness swept.
    if (!sets) throw Error("bench: no slab sets");
    std::map<int, std::shared_ptr<const SlabSets>> setsOf{{sets->thickness, sets}};
    std::vector<std::unique_ptr<SlabRenderer>> slab(o.configs.size()); // built per pass
    std::vector<SlabRenderOptions> rowOptions(o.configs.size());
    std::vector<std::shared_ptr<const SlabSets>> rowSets(o.configs.size());
    std::vector<std::string> nameSuffix(o.configs.size()), compositorName(o.configs.size(), "-");
    // L3 databases: one temporary folder per label, removed when the run ends (or fails).
    struct TempFolders
    {
        std::map<std::string, std::string> byLabel;
        ~TempFolders()
        {
            std::error_code ec;
            for (const auto& f : byLabel) std::filesystem::remove_all(f.second, ec);
        }
    } diskFolders;
    std::vector<int> thickness(o.configs.size(), 0);
    for (std::size_t c = 0; c < o.configs.size(); ++c)
        if (!o.configs[c].reference) {
            const double mm = o.configs[c].thicknessMm;
            const int d =
                mm > 0.0 ? slabThicknessForLength(mm, asset.lumen->voxelSize()) : o.configs[c].thickness;
            if (mm > 0.0) nameSuffix[c] += " (" + std::to_string(d) + " voxels)";
            thickness[c] = d == 0 ? sets->thickness : d;
            if (d < 0 || !(mm >= 0.0)) throw Error("bench: slab thickness must be >= 1 (0: the run's own)");
            std::shared_ptr<const SlabSets>& s = setsOf[d == 0 ? sets->thickness : d];
            if (!s) {
                SlabOptions so;
                so.thickness = d;
                so.interrupter = o.interrupter;
                s = std::make_shared<const SlabSets>(buildSlabSets(*asset.lumen, so));
            }
            SlabRenderOptions so = o.configs[c].slab;
            so.stepVoxels = o.configs[c].stepVoxels;
            if (!o.configs[c].diskCache.empty()) {
                std::string& folder = diskFolders.byLabel[o.configs[c].diskCache];
                if (folder.empty()) {
                    const std::filesystem::path p = std::filesystem::temp_directory_path() /
                                                    ("vdbslab-bench-" + std::to_string(::getpid()) + "-" +
                                                     std::to_string(diskFolders.byLabel.size()));
                    std::error_code ec;
                    std::filesystem::remove_all(p, ec);
                    folder = p.string();
                }
                so.diskCachePath = folder;
            }
            if (o.configs[c].warm) { // room for every image and mesh of the path
                so.hostCacheBytes = std::max(so.hostCacheBytes, std::size_t(8) << 30);
                so.textureCacheBytes = std::max(so.textureCacheBytes, std::size_t(4) << 30);
            }
            rowOptions[c] = so, rowSets[c] = s;
        }
    auto buildRenderer = [&](std::size_t c) {
        try {
            slab[c] =
                std::make_unique<SlabRenderer>(asset.density, asset.lumen, rowSets[c], tf, rowOptions[c]);
        } catch (const Error&) {
            if (rowOptions[c].compositor != CompositorKind::Gl) throw;
            // A GL row on a machine without GL: say so in its name and measure the CPU path.
            rowOptions[c].compositor = CompositorKind::Cpu;
            nameSuffix[c] += " (no GL here: CPU)";
            slab[c] =
                std::make_unique<SlabRenderer>(asset.density, asset.lumen, rowSets[c], tf, rowOptions[c]);
        }
        compositorName[c] = slab[c]->compositorName();
    };
    // The memory plan: as many rows side by side as the budget holds (BenchMemory.h).
    const std::uint64_t budget = o.memoryBudgetBytes > 0
                                     ? o.memoryBudgetBytes
                                     : bench_detail::procBytes("/proc/meminfo", "MemAvailable:") / 5 * 3;
    std::vector<std::uint64_t> bounds(o.configs.size(), 0);
    for (std::size_t c = 0; c < o.configs.size(); ++c)
        if (!o.configs[c].reference) bounds[c] = bench_detail::cacheBoundBytes(rowOptions[c]);
    // The frames too, where a frame budget is given: the rows' frames beside the reference's.
    std::vector<std::uint64_t> frameBytes(o.configs.size(), 0);
    std::uint64_t frameBudget = 0;
    if (o.frameBudgetBytes > 0) {
        checkBenchFrameMemory(o.configs, o.width, o.height, o.frameBudgetBytes,
                              "raise the bench's frame budget");
        for (std::size_t c = 0; c < o.configs.size(); ++c)
            frameBytes[c] = benchRowFrameBytes(o.configs[c], o.width, o.height);
        // At least 1 (0 would mean no limit); the check above leaves room for the largest row.
        frameBudget = std::max<std::uint64_t>(
            o.frameBudgetBytes - benchReferenceFrameBytes(o.width, o.height) - kProcessBytes, 1);
    }
    std::vector<std::vector<std::size_t>> passes =
        bench_detail::packPasses(bounds, budget, frameBytes, frameBudget);
    if (passes.empty()) passes.emplace_back(); // no rows: the reference alone

    BenchReport report;
    report.frames = int(poses.size());
    report.width = o.width, report.height = o.height;
    report.preset = o.preset;
    report.results.resize(o.configs.size());
    std::vector<std::vector<double>> passReferenceMs(passes.size()); // per pass, per frame
    std::vector<std::vector<SlabFrameStats>> stats(o.configs.size());
    using Clock = std::chrono::steady_clock;
    auto ms = [](Clock::time_point t0) {
        return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    };
    const std::size_t warmRows = std::size_t(
        std::count_if(o.configs.begin(), o.configs.end(), [](const BenchConfig& b) { return b.warm; }));
    const std::size_t total = poses.size() * (o.configs.size() + passes.size() + warmRows);
    std::size_t done = 0;
    // Temporal stability: each configuration's previous frame, slab set and eye layer.
    std::vector<Image> previous(o.configs.size());
    // Frames render into recycled images, as a viewer's would.
    std::vector<Image> spare(o.configs.size());
    std::vector<int> previousAxis(o.configs.size(), -1);
    std::vector<std::int64_t> previousLayer(o.configs.size(), 0);
    // Memory per configuration; the run's peak is the most of every window.
    std::uint64_t runPeak = peakRss();
    bool rssWindows = resetPeakRss();
    auto heldBy = [&](std::size_t c, const SlabFrameStats& st) -> std::uint64_t {
        if (o.configs[c].reference) return reference.skipStructure().bytes();
        return slab[c]->caster().skipStructure().bytes() + st.hostCacheBytes + st.meshCacheBytes +
               st.gpuCacheBytes;
    };
    auto cameraAt = [&](std::size_t f) {
        const CameraPathPoint& p = poses[f];
        return Camera::lookAt(p.position, p.position + p.direction, p.up, o.fovDeg, o.width, o.height);
    };
    std::vector<double> prefetched(o.configs.size(), 0.0);
    for (std::size_t pass = 0; pass < passes.size(); ++pass) {
        const std::vector<std::size_t>& rows = passes[pass];
        for (std::size_t c : rows)
            if (!o.configs[c].reference) buildRenderer(c);
        // Warm rows fly the path once untimed: the timed pass is a second flight with every slab
        // image and mesh it needs cached (the frame cost once the caches hold the path).
        for (std::size_t c : rows)
            if (o.configs[c].warm && slab[c])
                for (std::size_t f = 0; f < poses.size(); ++f) {
                    checkInterrupt(o.interrupter);
                    slab[c]->render(cameraAt(f));
                    if (o.progress) o.progress(++done, total);
                }
        // Each pass renders the reference frames again (the same bits) to compare and time against.
        Image previousRef, spareRef; // the reference frame before, and a frame buffer to reuse
        std::vector<double>& refMs = passReferenceMs[pass];
        for (std::size_t f = 0; f < poses.size(); ++f) {
            checkInterrupt(o.interrupter);
            const CameraPathPoint& p = poses[f];
            const Camera cam = cameraAt(f);
            auto t0 = Clock::now();
            Image ref = std::move(spareRef);
            reference.renderInto(cam, {}, ref);
            refMs.push_back(ms(t0));
            if (pass == 0)
                report.referenceChange.push_back(previousRef.width ? meanAbsDifference(ref, previousRef)
                                                                   : 0.0);
            const openvdb::Vec3d eyeIndex = asset.lumen->transform().worldToIndex(p.position);
            if (o.progress) o.progress(++done, total);
            for (std::size_t c : rows) {
                const BenchConfig& bc = o.configs[c];
                BenchResult& r = report.results[c];
                Image img = std::move(spare[c]);
                SlabFrameStats st;
                // The peak since the last reset (the reference's frame, a pass's set-up) first.
                runPeak = std::max(runPeak, peakRss());
                if (rssWindows) rssWindows = resetPeakRss();
                const std::uint64_t rssBefore = bench_detail::procBytes("/proc/self/status", "VmRSS:");
                t0 = Clock::now();
                if (bc.reference) {
                    ReferenceRenderOptions ro;
                    ro.exhaustive = bc.exhaustive;
                    ro.stepVoxels = bc.stepVoxels;
                    ro.pixelPitch = bc.pixelPitch;
                    ro.refineThreshold = bc.refineThreshold;
                    ReferenceRenderStats rs;
                    reference.renderInto(cam, ro, img, &rs);
                    r.raysPerPixel += double(rs.rays) / (double(o.width) * o.height);
                } else {
                    slab[c]->render(cam, img, &st);
                    if (bc.prefetchFrames > 0) {
                        const std::vector<Camera> next =
                            camerasAhead(f, std::size_t(bc.prefetchFrames), poses.size(), cameraAt);
                        prefetched[c] +=
                            double(slab[c]->prefetch(next, std::size_t(std::max(0, bc.prefetchBudget)), &st));
                    }
                }
                r.ms.push_back(ms(t0));
                const std::uint64_t rss = peakRss();
                runPeak = std::max(runPeak, rss);
                if (rssWindows && rss > rssBefore)
                    r.peakTransientBytes = std::max(r.peakTransientBytes, rss - rssBefore);
                r.heldBytesPeak = std::max(r.heldBytesPeak, heldBy(c, st));
                r.errors.push_back(compareImages(img, ref));
                r.change.push_back(previous[c].width ? meanAbsDifference(img, previous[c]) : 0.0);
                std::uint8_t event = 0;
                if (!bc.reference && st.axis >= 0) {
                    const std::int64_t layer = layerOfPosition(eyeIndex[st.axis], thickness[c]);
                    if (previousAxis[c] >= 0)
                        event = st.axis != previousAxis[c] ? 2 : (layer != previousLayer[c] ? 1 : 0);
                    previousAxis[c] = st.axis, previousLayer[c] = layer;
                }
                r.events.push_back(event);
                r.slabsCast.push_back(std::uint32_t(st.slabsRendered));
                spare[c] = std::move(previous[c]);
                previous[c] = std::move(img);
                stats[c].push_back(st);
                if (o.progress) o.progress(++done, total);
            }
            spareRef = std::move(previousRef);
            previousRef = std::move(ref);
            runPeak = std::max(runPeak, peakRss());
        }
        for (std::size_t c : rows) {
            report.results[c].pass = int(pass);
            slab[c].reset(); // its caches go before the next pass's rows fill theirs
            previous[c] = Image(), spare[c] = Image();
        }
    }
    if (!rssWindows)
        for (BenchResult& r : report.results) r.peakTransientBytes = 0; // some windows were not reset

    for (const std::vector<double>& refMs : passReferenceMs) // the first frame warms the caster
        report.passReferenceMedianMs.push_back(
            quantile(std::vector<double>(refMs.begin() + (refMs.size() > 1), refMs.end()), 0.5));
    report.referenceMedianMs = report.passReferenceMedianMs.at(0);
    report.memoryBudgetBytes = budget;
    report.frameBudgetBytes = o.frameBudgetBytes;
    if (o.peerFrames > 0) { // after the sweep, so that no peer shares the machine with it
        const int n = std::min<int>(o.peerFrames, int(poses.size()));
        std::vector<Camera> cams;
        std::vector<double> ours;
        Image frame;
        auto timeOurs = [&] {
            for (const Camera& cam : cams) {
                checkInterrupt(o.interrupter);
                const auto t = Clock::now();
                reference.renderInto(cam, {}, frame);
                ours.push_back(ms(t));
            }
        };
        for (int i = 0; i < n; ++i) {
            const int f =
                n == 1 ? int(poses.size()) / 2 : int(std::lround(double(i) * (poses.size() - 1) / (n - 1)));
            const CameraPathPoint& p = poses[std::size_t(f)];
            report.peerFrames.push_back(f);
            cams.push_back(
                Camera::lookAt(p.position, p.position + p.direction, p.up, o.fovDeg, o.width, o.height));
        }
        timeOurs(); // before and after the peers: the machine's load may change during the sweep
        PeerSettings ps = o.peer;
        ps.stepVoxels = 0.5;
        if (o.assetPath.empty()) {
            PeerTiming vr;
            vr.name = "vdb_render";
            vr.note = "skipped: no asset file (give one, or the bench writes the phantom's)";
            report.peers.push_back(vr);
        } else {
            report.peers.push_back(timeVdbRender(o.assetPath, cams, ps));
        }
        checkInterrupt(o.interrupter);
        report.peers.push_back(timeVtk(asset, tf, ShadingParameters{}, cams, ps));
        timeOurs();
        report.referenceMsAtPeerFrames = quantile(ours, 0.5);
    }
    for (std::size_t c = 0; c < o.configs.size(); ++c) {
        BenchResult& r = report.results[c];
        r.name = o.configs[c].name + nameSuffix[c];
        const std::vector<double> warm(r.ms.begin() + (r.ms.size() > 1), r.ms.end());
        r.firstMs = r.ms.front();
        r.medianMs = quantile(warm, 0.5), r.p95Ms = quantile(warm, 0.95), r.maxMs = quantile(warm, 1.0);
        r.fps = r.medianMs > 0 ? 1e3 / r.medianMs : 0.0;
        // Against the reference of its own pass: the ratio of runs side by side, under one load.
        r.speedup = r.medianMs > 0 ? report.passReferenceMedianMs.at(std::size_t(r.pass)) / r.medianMs : 0.0;
        std::vector<double> psnr, ssim, off;
        for (const ImageError& e : r.errors) {
            psnr.push_back(e.psnrDb), ssim.push_back(e.ssim), off.push_back(e.fractionOff4);
            r.maxAbsWorst = std::max(r.maxAbsWorst, e.maxAbs);
        }
        r.psnrMedian = quantile(psnr, 0.5), r.psnrWorst = quantile(psnr, 0.0);
        r.ssimMedian = quantile(ssim, 0.5), r.ssimWorst = quantile(ssim, 0.0);
        r.off4Median = quantile(off, 0.5), r.off4Worst = quantile(off, 1.0);
        double hostHits = 0, hostAll = 0, texHits = 0, texAll = 0, prefetchHits = 0;
        for (const SlabFrameStats& s : stats[c]) {
            r.diskHitsPerFrame += double(s.diskHits);
            prefetchHits += double(s.prefetchHits);
            r.slabsVisible += s.slabsVisible, r.slabsRendered += s.slabsRendered;
            r.triangles += double(s.triangles), r.fragments += double(s.fragments),
                r.compositeMs += s.msComposite;
            hostHits += double(s.hostHits), hostAll += double(s.hostHits + s.hostMisses);
            texHits += double(s.textureHits), texAll += double(s.textureHits + s.textureMisses);
        }
        const double n = double(stats[c].size());
        r.slabsVisible /= n, r.slabsRendered /= n, r.triangles /= n, r.fragments /= n, r.compositeMs /= n;
        r.raysPerPixel /= n;
        r.hostHitRate = hostAll > 0 ? hostHits / hostAll : 0.0;
        r.prefetchedPerFrame = prefetched[c] / n;
        r.diskHitsPerFrame /= n;
        r.prefetchHitShare = hostHits > 0 ? prefetchHits / hostHits : 0.0;
        r.textureHitRate = texAll > 0 ? texHits / texAll : 0.0;
        r.compositor = compositorName[c];
        summarizeTemporalStability(r, report.referenceChange);
    }
    report.peakRssBytes = std::max(runPeak, peakRss());
    return report;
}

namespace {
std::uint64_t pixels(int width, int height)
{
    return std::uint64_t(std::max(width, 0)) * std::uint64_t(std::max(height, 0));
}

std::uint64_t largestRowFrameBytes(const std::vector<BenchConfig>& rows, int width, int height)
{
    std::uint64_t most = 0;
    for (const BenchConfig& c : rows) most = std::max(most, benchRowFrameBytes(c, width, height));
    return most;
}
} // namespace

std::uint64_t benchReferenceFrameBytes(int width, int height)
{
    return pixels(width, height) * 128;
}

std::uint64_t benchRowFrameBytes(const BenchConfig& row, int width, int height)
{
    // The renderer's own buffers and frame, the frame before (temporal stability) and, for a slab
    // row, a spare beside them (FrameMemory.h).
    const std::uint64_t perPixel =
        row.reference ? referenceRenderBytesPerPixel() + 20 : slabRenderBytesPerPixel(row.slab) + 40;
    return pixels(width, height) * perPixel;
}

std::uint64_t benchFrameBytes(const std::vector<BenchConfig>& rows, int width, int height)
{
    std::uint64_t bytes = benchReferenceFrameBytes(width, height) + kProcessBytes;
    for (const BenchConfig& c : rows) bytes += benchRowFrameBytes(c, width, height);
    return bytes;
}

std::uint64_t benchLeastFrameBytes(const std::vector<BenchConfig>& rows, int width, int height)
{
    return benchReferenceFrameBytes(width, height) + largestRowFrameBytes(rows, width, height) +
           kProcessBytes;
}

void checkBenchFrameMemory(const std::vector<BenchConfig>& rows, int width, int height,
                           std::uint64_t budgetBytes, const std::string& hint)
{
    const std::uint64_t bytes = benchLeastFrameBytes(rows, width, height);
    if (bytes <= budgetBytes) return;
    const double gib = 1024.0 * 1024.0 * 1024.0;
    const std::uint64_t px = std::max<std::uint64_t>(pixels(width, height), 1);
    std::ostringstream s;
    s.precision(4);
    s << "a " << width << "x" << height << " bench needs " << double(bytes) / gib
      << " GiB for its frames, one row at a time (" << benchReferenceFrameBytes(width, height) / px
      << " bytes a pixel for the reference's and " << largestRowFrameBytes(rows, width, height) / px
      << " for its largest row), more than the memory budget of " << double(budgetBytes) / gib << " GiB ("
      << hint << ")";
    throw ResourceError(s.str());
}

void summarizeTemporalStability(BenchResult& r, const std::vector<double>& referenceChange)
{
    if (r.change.size() != referenceChange.size() || r.events.size() != r.change.size())
        throw Error("bench: per-frame changes, events and the reference's changes differ in length");
    std::vector<double> excess, atCrossing, atSwitch, ordinary;
    for (std::size_t f = 1; f < r.change.size(); ++f) {
        const double e = 255.0 * (r.change[f] - referenceChange[f]);
        excess.push_back(e);
        if (r.events[f] == 1) atCrossing.push_back(e);
        if (r.events[f] == 2) atSwitch.push_back(e);
        if (r.events[f] == 0) ordinary.push_back(e);
    }
    r.popMedian = quantile(excess, 0.5), r.popWorst = quantile(excess, 1.0);
    r.popOrdinaryP95 = quantile(ordinary, 0.95), r.popOrdinaryP99 = quantile(ordinary, 0.99);
    std::vector<double> localCrossing, localSwitch; // excess[k] is frame k + 1's
    for (std::size_t f = 2; f + 1 < r.change.size(); ++f) {
        const double local = excess[f - 1] - 0.5 * (excess[f - 2] + excess[f]);
        if (r.events[f] == 1) localCrossing.push_back(local);
        if (r.events[f] == 2) localSwitch.push_back(local);
    }
    r.popCrossingLocalMedian = quantile(localCrossing, 0.5);
    r.popCrossingLocalWorst = quantile(localCrossing, 1.0);
    r.popSwitchLocalMedian = quantile(localSwitch, 0.5), r.popSwitchLocalWorst = quantile(localSwitch, 1.0);
    r.popWorstAtCrossing = quantile(atCrossing, 1.0), r.popWorstAtSwitch = quantile(atSwitch, 1.0);
    r.planeCrossings = int(atCrossing.size()), r.setSwitches = int(atSwitch.size());
}

} // namespace vdbslab
