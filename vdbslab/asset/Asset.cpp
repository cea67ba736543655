// The sparse colon asset: building it from a segmented volume, and its .vdb file format
// (docs/asset-format.md). Only the lumen dilated by a wall band is modelled: rays from a camera
// inside the colon stop at the wall, so tissue beyond it never contributes to an image.
#include <vdbslab/Version.h>
#include <vdbslab/asset/Asset.h>

#include <vdbslab/util/AtomicFile.h>

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/tools/Morphology.h>
#include <openvdb/tree/LeafManager.h>

#include "asset/VdbStreamCheck.h"

#include <boost/iostreams/device/array.hpp>
#include <boost/iostreams/stream.hpp>
#include <nlohmann/json.hpp>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace vdbslab {

namespace {

const char* kFormatKey = "vdbslab_format_version";
const char* kVersionKey = "vdbslab_version";
const char* kSourceKey = "vdbslab_source";
const char* kParamsKey = "vdbslab_parameters";
const char* kSegmentsKey = "vdbslab_segments";
const char* kDimsKey = "vdbslab_dims";
const char* kUnitsKey = "units";
const char* kChecksumKey = "vdbslab_crc32";
constexpr int kFirstChecksummedVersion = 2;

std::string hex32(std::uint32_t v)
{
    char s[9];
    std::snprintf(s, sizeof s, "%08x", v);
    return s;
}

/// Fills in the checksum of the .vdb at `path`, written with an 8-character placeholder: OpenVDB
/// writes the metadata before the grids, so the value is patched in place afterwards.
void stampChecksum(const std::string& path)
{
    const std::vector<char> bytes = asset_detail::readFileBytes(path);
    const asset_detail::VdbLayout layout = asset_detail::checkVdbStream(bytes, path);
    const auto it = layout.fileMetadata.find(kChecksumKey);
    if (it == layout.fileMetadata.end() || it->second.second != 8)
        throw OutputError(path, "cannot place the checksum (unexpected OpenVDB file layout)");
    const std::string value = hex32(asset_detail::fileChecksum(bytes, it->second.first));
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(std::streamoff(it->second.first));
    f.write(value.data(), 8);
    f.close();
    if (!f) throw OutputError(path, "cannot write the checksum");
}

SegmentInfo::Role roleFromName(const std::string& name)
{
    for (auto r : {SegmentInfo::Role::Colon, SegmentInfo::Role::Outside, SegmentInfo::Role::Lung,
                   SegmentInfo::Role::Small, SegmentInfo::Role::NotSeeded, SegmentInfo::Role::NoAir})
        if (name == roleName(r)) return r;
    return SegmentInfo::Role::Colon;
}

} // namespace

std::string segmentsToJson(const std::vector<SegmentInfo>& segments)
{
    nlohmann::json j = nlohmann::json::array();
    for (const SegmentInfo& s : segments) {
        j.push_back({{"id", s.id},
                     {"role", roleName(s.role)},
                     {"voxels", s.voxels},
                     {"volume_ml", s.volumeMl},
                     {"bbox_min", {s.bbox.min().x(), s.bbox.min().y(), s.bbox.min().z()}},
                     {"bbox_max", {s.bbox.max().x(), s.bbox.max().y(), s.bbox.max().z()}},
                     {"max_radius_mm", s.maxRadiusMm},
                     {"elongation", s.elongation}});
    }
    return j.dump();
}

std::vector<SegmentInfo> segmentsFromJson(const std::string& text, const std::string& what)
{
    std::vector<SegmentInfo> out;
    try {
        const nlohmann::json j = nlohmann::json::parse(text);
        if (!j.is_array()) throw InputError(what, "expected an array of segments");
        for (const auto& e : j) {
            SegmentInfo s;
            s.id = e.at("id").get<int>();
            s.role = roleFromName(e.at("role").get<std::string>());
            s.voxels = e.at("voxels").get<std::uint64_t>();
            s.volumeMl = e.at("volume_ml").get<double>();
            const auto& lo = e.at("bbox_min");
            const auto& hi = e.at("bbox_max");
            s.bbox = openvdb::CoordBBox(
                openvdb::Coord(lo.at(0).get<int>(), lo.at(1).get<int>(), lo.at(2).get<int>()),
                openvdb::Coord(hi.at(0).get<int>(), hi.at(1).get<int>(), hi.at(2).get<int>()));
            s.maxRadiusMm = e.value("max_radius_mm", 0.0);
            s.elongation = e.value("elongation", 0.0);
            out.push_back(s);
        }
    } catch (const nlohmann::json::exception& e) {
        throw InputError(what, std::string("malformed segment table: ") + e.what());
    }
    return out;
}

Asset buildAsset(const CtVolume& volume, const LumenSegmentation& seg, const AssetOptions& opt)
{
    if (!seg.lumen) throw Error("buildAsset: segmentation has no lumen grid");
    if (!std::isfinite(opt.wallBandMm) || opt.wallBandMm < 0.0 || opt.wallBandMm > 1000.0)
        throw Error("buildAsset: wall band must be between 0 and 1000 mm");
    Asset asset;
    asset.dims = volume.dims;
    asset.segments = seg.kept;
    asset.source = volume.source;
    asset.parametersJson = opt.parametersJson;
    asset.vdbslabVersion = vdbslab::version();
    asset.lumen = seg.lumen->deepCopy();
    asset.lumen->setName("lumen");

    // Density topology: the lumen dilated by the wall band. Dilation is in index space; with
    // anisotropic voxels we dilate by the band over the finest spacing, so every axis gets at
    // least the band (the coarser axes a little more).
    const openvdb::Vec3d sp = volume.spacing();
    const double finest = std::min({sp[0], sp[1], sp[2]});
    const int iterations = int(std::ceil(opt.wallBandMm / finest - 1e-9));
    auto density = openvdb::FloatGrid::create(0.0f);
    density->setTransform(volume.transform());
    density->setName("density");
    density->tree().topologyUnion(seg.lumen->tree());
    if (iterations > 0)
        openvdb::tools::dilateActiveValues(density->tree(), iterations, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                           openvdb::tools::IGNORE_TILES);
    checkInterrupt(opt.interrupter, 50);
    density->tree().clip(openvdb::CoordBBox(openvdb::Coord(0), volume.dims - openvdb::Coord(1)));
    density->tree().voxelizeActiveTiles();

    const bool cleanse = std::isfinite(seg.cleansedAboveHU);
    const float cleanseAbove = seg.cleansedAboveHU;
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(density->tree());
    leaves.foreach ([&](openvdb::FloatTree::LeafNodeType& leaf, size_t) {
        auto lumenAcc = seg.lumen->getConstUnsafeAccessor();
        for (auto it = leaf.beginValueOn(); it; ++it) {
            const openvdb::Coord c = it.getCoord();
            float v = volume.at(c.x(), c.y(), c.z());
            if (cleanse && v >= cleanseAbove && lumenAcc.isValueOn(c)) v = -1000.0f; // electronic cleansing
            it.setValue(v);
        }
    });
    checkInterrupt(opt.interrupter, 90);
    density->setSaveFloatAsHalf(opt.saveFloatAsHalf);
    density->insertMeta(kUnitsKey, openvdb::StringMetadata("HU"));
    asset.density = density;
    return asset;
}

void writeAsset(const Asset& asset, const std::string& path)
{
    if (!asset.density || !asset.lumen) throw Error(path + ": asset has no density or lumen grid");
    writeAtomically(path, [&](const std::string& temp) {
        openvdb::GridPtrVec grids{asset.density, asset.lumen};
        for (const auto& g : asset.extraGrids) grids.push_back(g);
        openvdb::MetaMap meta = asset.extraMetadata;
        meta.insertMeta(kFormatKey, openvdb::Int32Metadata(asset.formatVersion));
        meta.insertMeta(kVersionKey,
                        openvdb::StringMetadata(asset.vdbslabVersion.empty() ? vdbslab::version()
                                                                             : asset.vdbslabVersion));
        meta.insertMeta(kSourceKey, openvdb::StringMetadata(asset.source));
        meta.insertMeta(kParamsKey, openvdb::StringMetadata(asset.parametersJson));
        meta.insertMeta(kSegmentsKey, openvdb::StringMetadata(segmentsToJson(asset.segments)));
        meta.insertMeta(
            kDimsKey, openvdb::Vec3IMetadata(openvdb::Vec3i(asset.dims.x(), asset.dims.y(), asset.dims.z())));
        meta.insertMeta(kUnitsKey, openvdb::StringMetadata("HU, RAS millimetres"));
        meta.insertMeta(kChecksumKey, openvdb::StringMetadata("00000000"));
        try {
            openvdb::io::File file(temp);
            file.setCompression(openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
            file.write(grids, meta);
            file.close();
        } catch (const openvdb::Exception& e) {
            throw OutputError(path, e.what());
        }
        checkWrittenFile(temp, path); // before the checksum reads it back: a full disk is no corrupt file
        stampChecksum(temp);
    });
}

Asset readAsset(const std::string& path)
{
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) throw InputError(path, "no such file");
    if (std::filesystem::is_directory(path, ec))
        throw InputError(path, "is a directory, expected a .vdb asset");
    if (!std::filesystem::is_regular_file(path, ec)) // /dev/zero was read into memory without end
        throw InputError(path, "is not a regular file (a device, pipe or socket), expected a .vdb asset");
    Asset asset;
    try {
        // OpenVDB trusts every length inside the grids (fuzz_asset: a corrupt file can ask for up
        // to 2^59 bytes), and the header decides how it parses them, so OpenVDB sees the file
        // only once its bytes are the ones written: the format version and the checksum are read
        // from the bytes at the places the walk found.
        const std::vector<char> bytes = asset_detail::readFileBytes(path);
        const asset_detail::VdbLayout layout = asset_detail::checkVdbStream(bytes, path);
        const auto versionAt = layout.fileMetadata.find(kFormatKey);
        if (versionAt == layout.fileMetadata.end() || versionAt->second.second != 4)
            throw InputError(path, "not a vdbslab asset (no " + std::string(kFormatKey) + " metadata)");
        std::int32_t formatVersion;
        std::memcpy(&formatVersion, bytes.data() + versionAt->second.first, 4); // little endian, as written
        asset.formatVersion = formatVersion;
        if (asset.formatVersion > kAssetFormatVersion || asset.formatVersion < 1)
            throw InputError(path, "asset format version " + std::to_string(asset.formatVersion) +
                                       " is not supported by this vdbslab (reads up to " +
                                       std::to_string(kAssetFormatVersion) + ")");
        if (asset.formatVersion < kFirstChecksummedVersion)
            throw InputError(path, "asset format version " + std::to_string(asset.formatVersion) +
                                       " has no checksum and is no longer read: convert the CT again");
        const auto stored = layout.fileMetadata.find(kChecksumKey);
        if (stored == layout.fileMetadata.end() || stored->second.second != 8)
            throw InputError(path, "asset has no checksum (" + std::string(kChecksumKey) + ")");
        const std::string expected(bytes.data() + stored->second.first, 8);
        const std::string actual = hex32(asset_detail::fileChecksum(bytes, stored->second.first));
        if (expected != actual)
            throw InputError(path, "file is damaged: checksum " + actual + " where the file records " +
                                       expected +
                                       " (truncated, corrupted, or rewritten by another tool "
                                       "without vdbslab)");
        // The grids come from the bytes just checked, not from a second read of the file, so a
        // file replaced or damaged after the check cannot reach OpenVDB (no delayed loading either).
        boost::iostreams::stream<boost::iostreams::array_source> in(bytes.data(), bytes.size());
        openvdb::io::Stream stream(in, /*delayLoad=*/false);
        openvdb::MetaMap::Ptr meta = stream.getMetadata();
        openvdb::GridPtrVecPtr grids = stream.getGrids();
        if (!meta || !grids) throw InputError(path, "OpenVDB read no grids from the file");
        for (const auto& g : *grids) {
            if (g->getName() == "density")
                asset.density = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
            else if (g->getName() == "lumen")
                asset.lumen = openvdb::gridPtrCast<openvdb::BoolGrid>(g);
            else
                asset.extraGrids.push_back(g);
        }
        if (!asset.density) throw InputError(path, "asset has no FloatGrid named 'density'");
        if (!asset.lumen) throw InputError(path, "asset has no BoolGrid named 'lumen'");
        if (!(asset.density->transform() == asset.lumen->transform()))
            throw InputError(path, "density and lumen grids have different transforms");
        for (auto it = meta->beginMeta(); it != meta->endMeta(); ++it) {
            const std::string& key = it->first;
            if (key == kFormatKey) continue;
            if (key == kVersionKey)
                asset.vdbslabVersion = it->second->str();
            else if (key == kSourceKey)
                asset.source = it->second->str();
            else if (key == kParamsKey)
                asset.parametersJson = it->second->str();
            else if (key == kSegmentsKey)
                asset.segments = segmentsFromJson(it->second->str(), path + " (segments metadata)");
            else if (key == kDimsKey) {
                auto v = meta->metaValue<openvdb::Vec3i>(kDimsKey);
                asset.dims = openvdb::Coord(v.x(), v.y(), v.z());
            } else if (key != kUnitsKey && key != kChecksumKey)
                asset.extraMetadata.insertMeta(key, *it->second);
        }
        if (asset.dims.x() <= 0 || asset.dims.y() <= 0 || asset.dims.z() <= 0)
            throw InputError(path, "asset has invalid dimensions metadata");
    } catch (const InputError&) {
        throw;
    } catch (const nlohmann::json::exception& e) {
        throw InputError(path, std::string("corrupt segment table: ") + e.what());
    } catch (const openvdb::Exception& e) {
        throw InputError(path, std::string("not a readable OpenVDB file: ") + e.what());
    } catch (const std::exception& e) {
        throw InputError(path, std::string("cannot read asset: ") + e.what());
    }
    return asset;
}

AssetStats computeStats(const Asset& asset)
{
    AssetStats s;
    s.dims = asset.dims;
    s.spacing = asset.density->voxelSize();
    s.totalVoxels = std::uint64_t(asset.dims.x()) * asset.dims.y() * asset.dims.z();
    s.densityActiveVoxels = asset.density->activeVoxelCount();
    s.lumenVoxels = asset.lumen->activeVoxelCount();
    s.memoryBytes = asset.density->memUsage() + asset.lumen->memUsage();
    for (const auto& g : asset.extraGrids) s.memoryBytes += g->memUsage();
    return s;
}

} // namespace vdbslab
