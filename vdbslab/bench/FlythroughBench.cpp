// vdbslab: the fly-through benchmark (see include/vdbslab/bench/FlythroughBench.h). Per frame the
// reference is rendered first and every configuration renders the same camera right after it, so
// all are timed under the same machine load; each slab renderer keeps its caches across frames.
#include <vdbslab/bench/FlythroughBench.h>

#include <vdbslab/asset/Asset.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/slab/SlabSet.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <optional>
#include <sstream>

namespace vdbslab {

namespace {

double quantile(std::vector<double> v, double q)
{
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, std::size_t(q * double(v.size() - 1) + 0.5))];
}

std::uint64_t peakRss()
{
    std::ifstream f("/proc/self/status");
    for (std::string line; std::getline(f, line);)
        if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024; // kB
    return 0;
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

/// JSON numbers must be finite: identical images have infinite PSNR, written as null.
nlohmann::json num(double v)
{
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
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
    for (const auto& [name, warp] :
         {std::pair{"slab plane", WarpMode::Plane}, std::pair{"slab portal", WarpMode::Portal},
          std::pair{"slab mipmesh", WarpMode::MipMesh}})
        c.push_back(slabConfig(name, warp, CacheMode::HostAndTexture, 0));
    c.push_back(slabConfig("slab mesh, 1 exact layer", WarpMode::Mesh, CacheMode::HostAndTexture, 1));
    c.push_back(slabConfig("slab mesh, 2 exact layers", WarpMode::Mesh, CacheMode::HostAndTexture, 2));
    return c;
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
    return runFlythroughBench(asset, std::move(sets), cl->paths.at(0), options);
}

BenchReport runFlythroughBench(const Asset& asset, std::shared_ptr<const SlabSets> sets,
                               const std::vector<CameraPathPoint>& path, const BenchOptions& o)
{
    if (!asset.density || !asset.lumen) throw Error("bench: the asset has no density or lumen grid");
    if (path.size() < 2) throw Error("bench: the camera path has fewer than two points");
    if (o.frames < 1 || o.width < 1 || o.height < 1) throw Error("bench: frames and image size must be >= 1");
    const TransferFunction tf = TransferFunction::preset(o.preset);
    const std::vector<CameraPathPoint> poses = resamplePath(path, o.frames);

    // The configurations' renderers (slab renderers keep their caches over the whole path).
    ReferenceRenderer reference(asset.density, tf);
    reference.skipStructure();
    std::vector<std::unique_ptr<SlabRenderer>> slab(o.configs.size());
    for (std::size_t c = 0; c < o.configs.size(); ++c)
        if (!o.configs[c].reference) {
            SlabRenderOptions so = o.configs[c].slab;
            so.stepVoxels = o.configs[c].stepVoxels;
            slab[c] = std::make_unique<SlabRenderer>(asset.density, asset.lumen, sets, tf, so);
        }

    BenchReport report;
    report.frames = int(poses.size());
    report.width = o.width, report.height = o.height;
    report.results.resize(o.configs.size());
    std::vector<double> refMs;
    std::vector<std::vector<SlabFrameStats>> stats(o.configs.size());
    using Clock = std::chrono::steady_clock;
    auto ms = [](Clock::time_point t0) {
        return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    };
    const std::size_t total = poses.size() * (o.configs.size() + 1);
    std::size_t done = 0;
    for (const CameraPathPoint& p : poses) {
        checkInterrupt(o.interrupter);
        const Camera cam =
            Camera::lookAt(p.position, p.position + p.direction, p.up, o.fovDeg, o.width, o.height);
        auto t0 = Clock::now();
        const Image ref = reference.render(cam);
        refMs.push_back(ms(t0));
        if (o.progress) o.progress(++done, total);
        for (std::size_t c = 0; c < o.configs.size(); ++c) {
            const BenchConfig& bc = o.configs[c];
            BenchResult& r = report.results[c];
            Image img;
            SlabFrameStats st;
            t0 = Clock::now();
            if (bc.reference) {
                ReferenceRenderOptions ro;
                ro.exhaustive = bc.exhaustive;
                ro.stepVoxels = bc.stepVoxels;
                img = reference.render(cam, ro);
            } else {
                img = slab[c]->render(cam, &st);
            }
            r.ms.push_back(ms(t0));
            r.errors.push_back(compareImages(img, ref));
            stats[c].push_back(st);
            if (o.progress) o.progress(++done, total);
        }
    }

    report.referenceMedianMs =
        quantile(std::vector<double>(refMs.begin() + (refMs.size() > 1), refMs.end()), 0.5);
    for (std::size_t c = 0; c < o.configs.size(); ++c) {
        BenchResult& r = report.results[c];
        r.name = o.configs[c].name;
        const std::vector<double> warm(r.ms.begin() + (r.ms.size() > 1), r.ms.end());
        r.firstMs = r.ms.front();
        r.medianMs = quantile(warm, 0.5), r.p95Ms = quantile(warm, 0.95), r.maxMs = quantile(warm, 1.0);
        r.fps = r.medianMs > 0 ? 1e3 / r.medianMs : 0.0;
        r.speedup = r.medianMs > 0 ? report.referenceMedianMs / r.medianMs : 0.0;
        std::vector<double> psnr, ssim, off;
        for (const ImageError& e : r.errors) {
            psnr.push_back(e.psnrDb), ssim.push_back(e.ssim), off.push_back(e.fractionOff4);
            r.maxAbsWorst = std::max(r.maxAbsWorst, e.maxAbs);
        }
        r.psnrMedian = quantile(psnr, 0.5), r.psnrWorst = quantile(psnr, 0.0);
        r.ssimMedian = quantile(ssim, 0.5), r.ssimWorst = quantile(ssim, 0.0);
        r.off4Median = quantile(off, 0.5), r.off4Worst = quantile(off, 1.0);
        double hostHits = 0, hostAll = 0, texHits = 0, texAll = 0;
        for (const SlabFrameStats& s : stats[c]) {
            r.slabsVisible += s.slabsVisible, r.slabsRendered += s.slabsRendered;
            r.triangles += double(s.triangles), r.fragments += double(s.fragments),
                r.compositeMs += s.msComposite;
            hostHits += double(s.hostHits), hostAll += double(s.hostHits + s.hostMisses);
            texHits += double(s.textureHits), texAll += double(s.textureHits + s.textureMisses);
        }
        const double n = double(stats[c].size());
        r.slabsVisible /= n, r.slabsRendered /= n, r.triangles /= n, r.fragments /= n, r.compositeMs /= n;
        r.hostHitRate = hostAll > 0 ? hostHits / hostAll : 0.0;
        r.textureHitRate = texAll > 0 ? texHits / texAll : 0.0;
        r.compositor = slab[c] ? slab[c]->compositorName() : "-";
    }
    report.peakRssBytes = peakRss();
    return report;
}

std::string benchCsv(const BenchReport& rep)
{
    std::ostringstream s;
    s << "config,median_ms,p95_ms,max_ms,fps,speedup_vs_reference,first_ms,psnr_median_db,psnr_worst_db,"
         "ssim_median,ssim_worst,max_abs_worst,off4_median,off4_worst,slabs_visible,slabs_rendered,"
         "host_hit_rate,texture_hit_rate,triangles,fragments,composite_ms,compositor\n";
    for (const BenchResult& r : rep.results)
        s << '"' << r.name << "\"," << r.medianMs << ',' << r.p95Ms << ',' << r.maxMs << ',' << r.fps << ','
          << r.speedup << ',' << r.firstMs << ',' << r.psnrMedian << ',' << r.psnrWorst << ',' << r.ssimMedian
          << ',' << r.ssimWorst << ',' << r.maxAbsWorst << ',' << r.off4Median << ',' << r.off4Worst << ','
          << r.slabsVisible << ',' << r.slabsRendered << ',' << r.hostHitRate << ',' << r.textureHitRate
          << ',' << r.triangles << ',' << r.fragments << ',' << r.compositeMs << ",\"" << r.compositor
          << "\"\n";
    return s.str();
}

std::string benchJson(const BenchReport& rep)
{
    nlohmann::json j;
    j["source"] = rep.source;
    j["frames"] = rep.frames;
    j["width"] = rep.width;
    j["height"] = rep.height;
    j["reference_median_ms"] = rep.referenceMedianMs;
    j["peak_rss_bytes"] = rep.peakRssBytes;
    for (const BenchResult& r : rep.results) {
        nlohmann::json c = {{"config", r.name},
                            {"median_ms", r.medianMs},
                            {"p95_ms", r.p95Ms},
                            {"max_ms", r.maxMs},
                            {"fps", r.fps},
                            {"speedup_vs_reference", r.speedup},
                            {"first_ms", r.firstMs},
                            {"psnr_median_db", num(r.psnrMedian)},
                            {"psnr_worst_db", num(r.psnrWorst)},
                            {"ssim_median", r.ssimMedian},
                            {"ssim_worst", r.ssimWorst},
                            {"max_abs_worst", r.maxAbsWorst},
                            {"off4_median", r.off4Median},
                            {"off4_worst", r.off4Worst},
                            {"slabs_visible", r.slabsVisible},
                            {"slabs_rendered", r.slabsRendered},
                            {"host_hit_rate", r.hostHitRate},
                            {"texture_hit_rate", r.textureHitRate},
                            {"triangles", r.triangles},
                            {"fragments", r.fragments},
                            {"composite_ms", r.compositeMs},
                            {"compositor", r.compositor}};
        nlohmann::json frames = nlohmann::json::array();
        for (std::size_t f = 0; f < r.ms.size(); ++f)
            frames.push_back(
                {{"ms", r.ms[f]}, {"psnr_db", num(r.errors[f].psnrDb)}, {"ssim", r.errors[f].ssim}});
        c["per_frame"] = std::move(frames);
        j["configs"].push_back(std::move(c));
    }
    return j.dump(1);
}

std::string benchMarkdown(const BenchReport& rep)
{
    std::ostringstream s;
    s << std::fixed << std::setprecision(1);
    s << "Fly-through of " << rep.source << ": " << rep.frames << " frames " << rep.width << "x" << rep.height
      << ", exact reference (skipping) median " << rep.referenceMedianMs << " ms/frame; peak RSS "
      << double(rep.peakRssBytes) / double(1 << 20) << " MiB.\n\n";
    s << "| configuration | median ms | p95 ms | fps | × reference | PSNR dB median / worst | SSIM median / "
         "worst "
         "| % px > 4/255 (median) | slabs visible / cast | L2 / L1 hit rate | triangles |\n";
    s << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    auto db = [](double v) {
        std::ostringstream t;
        t << std::fixed << std::setprecision(1);
        if (std::isfinite(v))
            t << v;
        else
            t << "∞";
        return t.str();
    };
    for (const BenchResult& r : rep.results) {
        s << "| " << r.name << " | " << r.medianMs << " | " << r.p95Ms << " | " << r.fps << " | "
          << std::setprecision(2) << r.speedup << std::setprecision(1) << " | " << db(r.psnrMedian) << " / "
          << db(r.psnrWorst) << " | " << std::setprecision(3) << r.ssimMedian << " / " << r.ssimWorst
          << std::setprecision(1) << " | " << 100.0 * r.off4Median << " | " << r.slabsVisible << " / "
          << r.slabsRendered << " | " << std::setprecision(2) << r.hostHitRate << " / " << r.textureHitRate
          << std::setprecision(0) << " | " << r.triangles << std::setprecision(1) << " |\n";
    }
    return s.str();
}

} // namespace vdbslab
