// vdbslab slabs: build (or load) the asset's three slab sets, print their figures, optionally
// store them in the asset and draw a Fig. 5 style picture (docs/slabs.md).
#include "CliCommon.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/slab/SlabFigure.h>
#include <vdbslab/slab/SlabSet.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <climits>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

namespace vdbslab::cli {

namespace {
struct SlabsArgs
{
    std::string asset;
    int thickness = 0; // 0: stored tables if any, else the default
    std::string png;
    std::string pngAxis = "z";
    int slice = INT_MIN;
    bool json = false;
    bool store = false;
    bool rebuild = false;
};

int runSlabs(const SlabsArgs& a, const Context& ctx)
{
    Asset asset = readAsset(a.asset);
    if (!a.png.empty()) checkImageWritable(a.png); // before building (and --store rewriting the asset)
    checkOutputsDistinct({a.asset}, {a.png});
    std::optional<SlabSets> sets;
    std::string origin = "built";
    if (!a.rebuild) {
        sets = loadSlabSets(asset);
        if (sets && a.thickness > 0 && sets->thickness != a.thickness) sets.reset();
        if (sets) origin = "stored";
    }
    if (!sets) {
        Progress progress(ctx);
        SlabOptions o;
        o.thickness = a.thickness; // 0: the lumen's default (about 12 mm)
        o.interrupter = &progress;
        progress.start("building slab sets");
        sets = buildSlabSets(*asset.lumen, o);
        progress.end();
    }
    const std::uint64_t volume =
        asset.dims.x() > 0
            ? std::uint64_t(asset.dims.x()) * std::uint64_t(asset.dims.y()) * std::uint64_t(asset.dims.z())
            : std::uint64_t(sets->lumenBBox.volume());
    static const char* names[3] = {"x", "y", "z"};
    nlohmann::json j;
    j["file"] = a.asset;
    j["source"] = origin;
    j["thickness"] = sets->thickness;
    j["volume_voxels"] = volume;
    j["lumen_voxels"] = sets->lumenVoxels;
    j["build_seconds"] = sets->buildSeconds;
    j["memory_bytes"] = sets->memoryBytes();
    std::size_t storedBytes = 0;
    for (int k = 0; k < 3; ++k) {
        const SlabSet& s = (*sets)[k];
        const std::size_t bytes = encodeSlabSet(s).size();
        storedBytes += bytes;
        const std::uint64_t covered = s.boxVoxels();
        j[names[k]] = {
            {"slabs", s.slabs.size()},
            {"portals", s.portals.size()},
            {"layers", s.layerCount()},
            {"covered_voxels", covered},
            {"covered_fraction", volume ? double(covered) / double(volume) : 0.0},
            {"lumen_fraction_of_covered", covered ? double(sets->lumenVoxels) / double(covered) : 0.0},
            {"build_seconds", s.buildSeconds},
            {"memory_bytes", s.memoryBytes()},
            {"stored_bytes", bytes}};
    }
    j["stored_bytes"] = storedBytes;

    if (a.store) {
        storeSlabSets(asset, *sets);
        writeAsset(asset, a.asset);
        note(ctx, "stored slab sets in " + a.asset);
    }
    if (!a.png.empty()) {
        const int axis = a.pngAxis == "x" ? 0 : (a.pngAxis == "y" ? 1 : 2);
        SlabFigureOptions fo;
        if (a.slice != INT_MIN) fo.slice = a.slice;
        writeImage(drawSlabFigure((*sets)[axis], *asset.lumen, asset.density.get(), fo), a.png);
        note(ctx, "wrote " + a.png);
    }
    if (a.json) {
        std::cout << j.dump(2) << '\n';
        return kOk;
    }
    std::printf("%s: slab sets, thickness %d voxels (%s), lumen %llu voxels = %.2f %% of %llu\n",
                a.asset.c_str(), sets->thickness, origin.c_str(), (unsigned long long)sets->lumenVoxels,
                volume ? 100.0 * double(sets->lumenVoxels) / double(volume) : 0.0,
                (unsigned long long)volume);
    std::printf("  axis  layers  slabs  portals  covered voxels  covered %%  build s  memory B  stored B\n");
    for (int k = 0; k < 3; ++k) {
        const auto& e = j[names[k]];
        std::printf("  %-4s  %6d  %5zu  %7zu  %14llu  %9.3f  %7.3f  %8zu  %8zu\n", names[k],
                    e["layers"].get<int>(), e["slabs"].get<std::size_t>(), e["portals"].get<std::size_t>(),
                    (unsigned long long)e["covered_voxels"].get<std::uint64_t>(),
                    100.0 * e["covered_fraction"].get<double>(), e["build_seconds"].get<double>(),
                    e["memory_bytes"].get<std::size_t>(), e["stored_bytes"].get<std::size_t>());
    }
    std::printf("  all three sets: %.3f s\n", sets->buildSeconds);
    return kOk;
}
} // namespace

void addSlabsCommand(CLI::App& app, Context& ctx)
{
    auto a = std::make_shared<SlabsArgs>();
    CLI::App* sub =
        app.add_subcommand("slabs", "Build or show the asset's slab sets and portals (Li et al. 2001)");
    sub->add_option("asset", a->asset, "Asset (.vdb)")->required();
    sub->add_option("--thickness", a->thickness,
                    "Slab thickness d in voxels (default: stored, else about 12 mm: 16 voxels at 0.74 mm, 8 "
                    "at 1.5 mm)")
        ->check(CLI::Range(1, 1 << 20));
    sub->add_option("--png", a->png, "Draw slab boxes and portals over a slice (Fig. 5) to this image");
    sub->add_option("--png-axis", a->pngAxis, "Set to draw: x, y or z (default z)")
        ->check(CLI::IsMember({"x", "y", "z"}));
    sub->add_option("--slice", a->slice, "Slice index along the drawn set's v axis (default: lumen middle)");
    sub->add_flag("--json", a->json, "Print JSON (keys x, y, z per axis)");
    sub->add_flag("--store", a->store, "Write the slab sets into the asset (atomically)");
    sub->add_flag("--rebuild", a->rebuild, "Ignore slab sets stored in the asset");
    sub->callback([a, &ctx] { ctx.exitCode = runSlabs(*a, ctx); });
}

} // namespace vdbslab::cli
