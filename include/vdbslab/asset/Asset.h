// vdbslab: the sparse colon asset, one .vdb file that stock OpenVDB tools can read.
//
// Grids (see docs/asset-format.md):
//   density  FloatGrid, HU; active only in the lumen dilated by a wall band, background 0 HU
//   lumen    BoolGrid, active (true) in the lumen
// File metadata: vdbslab_format_version, vdbslab_version, source, units, parameters (JSON),
// segments (JSON), dims. Later pipeline stages add their own grids and metadata keys.
#pragma once

#include <vdbslab/Volume.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/util/Interrupt.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <string>
#include <vector>

namespace vdbslab {

/// Format version written into every asset; readers refuse a newer one, and version 1 (written
/// before assets carried a grid checksum).
constexpr int kAssetFormatVersion = 2;

struct AssetOptions
{
    double wallBandMm = 3.0;           ///< density is kept this far (at least) outside the lumen
    bool saveFloatAsHalf = true;       ///< store density as 16-bit floats on disk (1 HU steps to 2048)
    std::string parametersJson = "{}"; ///< the options used, recorded in the file
    Interrupter* interrupter = nullptr;
};

struct Asset
{
    openvdb::FloatGrid::Ptr density;
    openvdb::BoolGrid::Ptr lumen;
    openvdb::Coord dims{0, 0, 0};      ///< the source volume's dimensions
    std::vector<SegmentInfo> segments; ///< kept colon segments
    std::string source;
    std::string parametersJson = "{}";
    std::string vdbslabVersion;
    int formatVersion = kAssetFormatVersion;
    /// Further grids written after density and lumen (and read back by name), for later stages.
    openvdb::GridPtrVec extraGrids;
    /// Further file metadata (later stages' keys).
    openvdb::MetaMap extraMetadata;
};

/// Builds the asset from a volume and its lumen segmentation.
Asset buildAsset(const CtVolume& volume, const LumenSegmentation& segmentation,
                 const AssetOptions& options = {});

/// Writes atomically (temp file + rename): a failed write leaves no file at `path`.
void writeAsset(const Asset& asset, const std::string& path);

/// Reads and validates an asset (InputError naming the file on anything unexpected).
Asset readAsset(const std::string& path);

struct AssetStats
{
    openvdb::Coord dims;
    openvdb::Vec3d spacing;
    std::uint64_t totalVoxels = 0;
    std::uint64_t densityActiveVoxels = 0;
    std::uint64_t lumenVoxels = 0;
    std::uint64_t memoryBytes = 0; ///< in-memory size of the grids
};

AssetStats computeStats(const Asset& asset);

/// JSON (nlohmann-compatible text) for segment lists, used by the asset metadata and `info`.
std::string segmentsToJson(const std::vector<SegmentInfo>& segments);
/// InputError naming `what` on malformed text (found by fuzz_text: nlohmann's own exceptions escaped).
std::vector<SegmentInfo> segmentsFromJson(const std::string& json, const std::string& what = "segments JSON");

} // namespace vdbslab
