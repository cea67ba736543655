// vdbslab (internal): checks of a .vdb file's bytes before OpenVDB reads them.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace vdbslab::asset_detail {

/// Where things are in a .vdb file, as far as the walk below went.
struct VdbLayout
{
    std::uint64_t gridsBegin = 0; ///< offset of the grid count: the grid descriptors and grids follow
    /// File metadata entries: name -> (offset, byte count) of the serialized value.
    std::map<std::string, std::pair<std::uint64_t, std::uint32_t>> fileMetadata;
};

/// Walks the header, the file metadata, the grid descriptors and each grid's metadata of the
/// .vdb bytes `b` (read from `path`; OpenVDB's io::Archive layout, file versions 222 and later,
/// with grid offsets) and throws InputError for any other layout and when a count, string, value
/// or offset reaches past the end of the file.
/// OpenVDB 10 allocates whatever a stream declares (fuzz_asset: a 72 KB file asking for 1.6 GB
/// strings), so these lengths are checked first. Topology and voxel data are not walked: the
/// asset's checksum (fileChecksum) covers them.
VdbLayout checkVdbStream(const std::vector<char>& b, const std::string& path);

/// The whole file at `path` (InputError when it cannot be read).
std::vector<char> readFileBytes(const std::string& path);

/// CRC-32 (zlib's, ISO 3309) of every byte of `b` except the 8 at `skipAt` (where the checksum
/// itself is stored): the header, whose version decides how OpenVDB parses the rest, the
/// metadata, and every grid descriptor, topology and voxel buffer, which OpenVDB reads trusting
/// each declared length.
std::uint32_t fileChecksum(const std::vector<char>& b, std::uint64_t skipAt);

} // namespace vdbslab::asset_detail
