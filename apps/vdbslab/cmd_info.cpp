// vdbslab info: what an asset holds (dims, spacing, transform, grids, segments, bytes).
#include "CliCommon.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/asset/AssetInfo.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <iostream>
#include <memory>

namespace vdbslab::cli {

namespace {
struct InfoArgs
{
    std::string asset;
    bool json = false;
};

int runInfo(const InfoArgs& a)
{
    const Asset asset = readAsset(a.asset);
    const AssetStats st = computeStats(asset);
    const auto fileBytes = std::filesystem::file_size(a.asset);
    const openvdb::math::Mat4d m = asset.density->transform().baseMap()->getAffineMap()->getMat4();
    const nlohmann::json j = nlohmann::json::parse(assetInfoJson(asset, a.asset));
    if (a.json) {
        std::cout << j.dump(2) << '\n';
        return kOk;
    }
    std::cout << a.asset << " (vdbslab asset v" << asset.formatVersion << ", written by "
              << asset.vdbslabVersion << ")\n"
              << "  source        " << asset.source << "\n"
              << "  dims          " << st.dims.x() << " x " << st.dims.y() << " x " << st.dims.z() << " ("
              << st.totalVoxels << " voxels)\n"
              << "  spacing       " << st.spacing[0] << " x " << st.spacing[1] << " x " << st.spacing[2]
              << " mm\n"
              << "  origin        " << m(3, 0) << ", " << m(3, 1) << ", " << m(3, 2) << " mm (RAS)\n"
              << "  lumen_voxels  " << st.lumenVoxels << " ("
              << 100.0 * double(st.lumenVoxels) / double(st.totalVoxels) << " %)\n"
              << "  density       " << st.densityActiveVoxels << " active voxels ("
              << 100.0 * double(st.densityActiveVoxels) / double(st.totalVoxels) << " %)\n"
              << "  bytes         " << fileBytes << " on disk ("
              << 100.0 * double(fileBytes) / double(st.totalVoxels * 2) << " % of dense int16), "
              << st.memoryBytes << " in memory\n"
              << "  segments      " << asset.segments.size() << "\n";
    for (const auto& s : asset.segments)
        std::cout << "    #" << s.id << "  " << s.volumeMl << " ml, " << s.voxels << " voxels, max radius "
                  << s.maxRadiusMm << " mm, bbox [" << s.bbox.min() << " .. " << s.bbox.max() << "]\n";
    if (!asset.extraGrids.empty() || asset.extraMetadata.metaCount()) {
        std::cout << "  extra         ";
        for (const auto& g : asset.extraGrids) std::cout << g->getName() << " ";
        for (auto it = asset.extraMetadata.beginMeta(); it != asset.extraMetadata.endMeta(); ++it)
            std::cout << it->first << " ";
        std::cout << "\n";
    }
    return kOk;
}
} // namespace

void addInfoCommand(CLI::App& app, Context& ctx)
{
    auto a = std::make_shared<InfoArgs>();
    CLI::App* sub = app.add_subcommand("info", "Describe an asset");
    sub->add_option("asset", a->asset, "Asset (.vdb)")->required();
    sub->add_flag("--json", a->json, "Print JSON");
    sub->callback([a, &ctx] { ctx.exitCode = runInfo(*a); });
}

} // namespace vdbslab::cli
