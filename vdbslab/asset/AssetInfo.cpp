#include <vdbslab/asset/AssetInfo.h>

#include <nlohmann/json.hpp>

#include <filesystem>

namespace vdbslab {

std::string assetInfoJson(const Asset& asset, const std::string& path)
{
    const AssetStats st = computeStats(asset);
    std::error_code ec;
    const auto fileBytes = path.empty() ? 0 : std::filesystem::file_size(path, ec);
    const openvdb::math::Mat4d m = asset.density->transform().baseMap()->getAffineMap()->getMat4();
    nlohmann::json j;
    j["file"] = path;
    j["format_version"] = asset.formatVersion;
    j["vdbslab_version"] = asset.vdbslabVersion;
    j["source"] = asset.source;
    j["dims"] = {st.dims.x(), st.dims.y(), st.dims.z()};
    j["spacing_mm"] = {st.spacing[0], st.spacing[1], st.spacing[2]};
    j["index_to_world"] = nlohmann::json::array();
    for (int r = 0; r < 4; ++r) j["index_to_world"].push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
    j["total_voxels"] = st.totalVoxels;
    j["lumen_voxels"] = st.lumenVoxels;
    j["density_active_voxels"] = st.densityActiveVoxels;
    j["file_bytes"] = ec ? 0 : fileBytes;
    j["memory_bytes"] = st.memoryBytes;
    j["dense_int16_bytes"] = st.totalVoxels * 2;
    j["segments"] = nlohmann::json::parse(segmentsToJson(asset.segments));
    j["parameters"] = nlohmann::json::parse(asset.parametersJson, nullptr, false);
    j["grids"] = nlohmann::json::array({"density", "lumen"});
    for (const auto& g : asset.extraGrids) j["grids"].push_back(g->getName());
    j["metadata_keys"] = nlohmann::json::array();
    for (auto it = asset.extraMetadata.beginMeta(); it != asset.extraMetadata.endMeta(); ++it)
        j["metadata_keys"].push_back(it->first);
    return j.dump();
}

} // namespace vdbslab
