// vdbslab: the fly-through benchmark's report files (include/vdbslab/bench/FlythroughBench.h):
// bench.csv, bench.json (with per-frame figures) and bench.md (the paper's Tables 1 and 2 with
// error, memory and temporal-stability columns).
#include <vdbslab/bench/FlythroughBench.h>

#include "bench/Quantile.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <iomanip>
#include <sstream>

namespace vdbslab {

using bench_detail::quantile;

namespace {

/// JSON numbers must be finite: identical images have infinite PSNR, written as null.
nlohmann::json num(double v)
{
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

} // namespace

std::string benchCsv(const BenchReport& rep)
{
    std::ostringstream s;
    s << "config,median_ms,p95_ms,max_ms,fps,speedup_vs_reference,first_ms,psnr_median_db,psnr_worst_db,"
         "ssim_median,ssim_worst,max_abs_worst,off4_median,off4_worst,slabs_visible,slabs_rendered,"
         "host_hit_rate,texture_hit_rate,triangles,fragments,composite_ms,compositor,pop_median,pop_worst,"
         "pop_worst_at_crossing,pop_worst_at_switch,plane_crossings,set_switches,held_bytes_peak,"
         "peak_transient_bytes,rays_per_pixel,prefetched_per_frame,prefetch_hit_share,disk_hits_per_frame,"
         "pop_ordinary_p95,pop_ordinary_p99,pop_crossing_local_median,pop_crossing_local_worst,"
         "pop_switch_local_median,pop_switch_local_worst\n";
    for (const BenchResult& r : rep.results)
        s << '"' << r.name << "\"," << r.medianMs << ',' << r.p95Ms << ',' << r.maxMs << ',' << r.fps << ','
          << r.speedup << ',' << r.firstMs << ',' << r.psnrMedian << ',' << r.psnrWorst << ',' << r.ssimMedian
          << ',' << r.ssimWorst << ',' << r.maxAbsWorst << ',' << r.off4Median << ',' << r.off4Worst << ','
          << r.slabsVisible << ',' << r.slabsRendered << ',' << r.hostHitRate << ',' << r.textureHitRate
          << ',' << r.triangles << ',' << r.fragments << ',' << r.compositeMs << ",\"" << r.compositor
          << "\"," << r.popMedian << ',' << r.popWorst << ',' << r.popWorstAtCrossing << ','
          << r.popWorstAtSwitch << ',' << r.planeCrossings << ',' << r.setSwitches << ',' << r.heldBytesPeak
          << ',' << r.peakTransientBytes << ',' << r.raysPerPixel << ',' << r.prefetchedPerFrame << ','
          << r.prefetchHitShare << ',' << r.diskHitsPerFrame << ',' << r.popOrdinaryP95 << ','
          << r.popOrdinaryP99 << ',' << r.popCrossingLocalMedian << ',' << r.popCrossingLocalWorst << ','
          << r.popSwitchLocalMedian << ',' << r.popSwitchLocalWorst << "\n";
    return s.str();
}

std::string benchJson(const BenchReport& rep)
{
    nlohmann::json j;
    j["source"] = rep.source;
    j["frames"] = rep.frames;
    j["width"] = rep.width;
    j["height"] = rep.height;
    j["preset"] = rep.preset;
    j["reference_median_ms"] = rep.referenceMedianMs;
    j["peak_rss_bytes"] = rep.peakRssBytes;
    j["memory_budget_bytes"] = rep.memoryBudgetBytes;
    j["frame_budget_bytes"] = rep.frameBudgetBytes;
    j["pass_reference_median_ms"] = rep.passReferenceMedianMs;
    j["reference_change"] = rep.referenceChange;
    j["peer_frames"] = rep.peerFrames;
    j["reference_ms_at_peer_frames"] = rep.referenceMsAtPeerFrames;
    j["peers"] = nlohmann::json::array();
    for (const PeerTiming& p : rep.peers)
        j["peers"].push_back({{"name", p.name},
                              {"ran", p.ran},
                              {"note", p.note},
                              {"median_ms", p.medianMs},
                              {"cpu_ms_per_frame", p.cpuMsPerFrame},
                              {"per_frame_ms", p.ms}});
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
                            {"compositor", r.compositor},
                            {"pass", r.pass},
                            {"pop_median", r.popMedian},
                            {"pop_worst", r.popWorst},
                            {"pop_worst_at_crossing", r.popWorstAtCrossing},
                            {"pop_worst_at_switch", r.popWorstAtSwitch},
                            {"pop_ordinary_p95", r.popOrdinaryP95},
                            {"pop_ordinary_p99", r.popOrdinaryP99},
                            {"pop_crossing_local_median", r.popCrossingLocalMedian},
                            {"pop_crossing_local_worst", r.popCrossingLocalWorst},
                            {"pop_switch_local_median", r.popSwitchLocalMedian},
                            {"pop_switch_local_worst", r.popSwitchLocalWorst},
                            {"plane_crossings", r.planeCrossings},
                            {"set_switches", r.setSwitches},
                            {"held_bytes_peak", r.heldBytesPeak},
                            {"peak_transient_bytes", r.peakTransientBytes},
                            {"rays_per_pixel", r.raysPerPixel},
                            {"prefetched_per_frame", r.prefetchedPerFrame},
                            {"prefetch_hit_share", r.prefetchHitShare},
                            {"disk_hits_per_frame", r.diskHitsPerFrame}};
        nlohmann::json frames = nlohmann::json::array();
        for (std::size_t f = 0; f < r.ms.size(); ++f)
            frames.push_back({{"ms", r.ms[f]},
                              {"psnr_db", num(r.errors[f].psnrDb)},
                              {"ssim", r.errors[f].ssim},
                              {"change", r.change[f]},
                              {"event", int(r.events[f])},
                              {"slabs_cast", r.slabsCast[f]}});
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
      << ", preset " << rep.preset << ", exact reference (skipping) median " << rep.referenceMedianMs
      << " ms/frame; peak RSS " << double(rep.peakRssBytes) / double(1 << 20) << " MiB.\n\n";
    if (rep.passReferenceMedianMs.size() > 1) {
        s << "The rows ran in " << rep.passReferenceMedianMs.size()
          << " passes along the path, as many side by "
          << "side as " << double(rep.memoryBudgetBytes) / double(1 << 20) << " MiB of cache budgets";
        if (rep.frameBudgetBytes > 0)
            s << " and " << double(rep.frameBudgetBytes) / double(1 << 20)
              << " MiB for the frames (the reference's and the process's included)";
        s << " hold; each pass rendered the reference again (the same frames: reference "
             "median ";
        for (std::size_t i = 0; i < rep.passReferenceMedianMs.size(); ++i)
            s << (i ? ", " : "") << rep.passReferenceMedianMs[i];
        s << " ms), and a row's × reference is against its own pass's.\n\n";
    }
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
          << r.slabsRendered;
        if (r.prefetchedPerFrame > 0) s << " + " << r.prefetchedPerFrame << " ahead";
        if (r.diskHitsPerFrame > 0) s << ", " << r.diskHitsPerFrame << " read from disk";
        s << " | " << std::setprecision(2) << r.hostHitRate << " / " << r.textureHitRate
          << std::setprecision(0) << " | " << r.triangles << std::setprecision(1) << " |\n";
    }
    std::vector<double> refChange(rep.referenceChange.begin() + (rep.referenceChange.size() > 1),
                                  rep.referenceChange.end());
    s << "\nTemporal stability: each frame's change from the previous one (mean |d| of R, G, B, in 1/255) "
         "beyond the reference's own change (median "
      << std::setprecision(2) << 255.0 * quantile(refChange, 0.5) << ", worst "
      << 255.0 * quantile(refChange, 1.0)
      << "); positive = the configuration pops. The frames "
         "with no event (neither a plane crossing nor a set switch) give the method's own "
         "frame-to-frame noise: an event whose excess stays within their 99th percentile does not "
         "stand out from it. \"Beyond neighbours\": an event frame's excess less the mean of the "
         "frames before and after it, the jump the event itself adds (median / worst).\n\n";
    s << "| configuration | excess median | excess worst | frames with no event: p95 / p99 | worst at "
         "slab-plane crossings (n) | worst at set switches (n) | crossings beyond neighbours | switches "
         "beyond neighbours |\n";
    s << "| --- | --- | --- | --- | --- | --- | --- | --- |\n";
    for (const BenchResult& r : rep.results)
        s << "| " << r.name << " | " << r.popMedian << " | " << r.popWorst << " | " << r.popOrdinaryP95
          << " / " << r.popOrdinaryP99 << " | " << r.popWorstAtCrossing << " (" << r.planeCrossings << ") | "
          << r.popWorstAtSwitch << " (" << r.setSwitches << ") | " << r.popCrossingLocalMedian << " / "
          << r.popCrossingLocalWorst << " | " << r.popSwitchLocalMedian << " / " << r.popSwitchLocalWorst
          << " |\n";
    s << "\nMemory: what each configuration's renderer holds (slab image, mesh and GL caches and its "
         "caster's skip structure; reference rows: the shared reference's structure), the most over "
         "the path, and the most its frames raised the process's resident set above where it stood "
         "before them (the kernel's high-water mark, reset before each frame: transient buffers).\n\n"
         "| configuration | held MiB (peak) | transient MiB (peak) |\n| --- | --- | --- |\n";
    for (const BenchResult& r : rep.results)
        s << "| " << r.name << " | " << double(r.heldBytesPeak) / double(1 << 20) << " | "
          << double(r.peakTransientBytes) / double(1 << 20) << " |\n";
    if (!rep.peers.empty()) {
        const BenchResult* fastest = nullptr;
        for (const BenchResult& r : rep.results)
            if (r.compositor != "-" && (!fastest || r.medianMs < fastest->medianMs)) fastest = &r;
        s << std::setprecision(1) << "\nPeers on " << rep.peerFrames.size()
          << " of the frames, after the sweep (their own per-frame times); our exact reference, timed on the "
             "same frames just before and just after them, took a median "
          << rep.referenceMsAtPeerFrames << " ms.\n\n| peer | median ms | reference × faster | "
          << (fastest ? fastest->name : std::string("slab renderer")) << " × faster | note |\n";
        s << "| --- | --- | --- | --- | --- |\n";
        for (const PeerTiming& p : rep.peers) {
            s << "| " << p.name << " | ";
            if (p.ran && rep.referenceMsAtPeerFrames > 0)
                s << p.medianMs << " | " << std::setprecision(2) << p.medianMs / rep.referenceMsAtPeerFrames
                  << " | " << (fastest && fastest->medianMs > 0 ? p.medianMs / fastest->medianMs : 0.0)
                  << std::setprecision(1) << " | ";
            else
                s << "- | - | - | ";
            s << p.note << " |\n";
        }
    }
    return s.str();
}

} // namespace vdbslab
