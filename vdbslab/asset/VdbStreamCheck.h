// vdbslab (internal): a length check of a .vdb file's outer structure before OpenVDB reads it.
#pragma once

#include <string>

namespace vdbslab::asset_detail {

/// Walks the header, the file metadata, the grid descriptors and each grid's metadata of the
/// .vdb at `path` (OpenVDB's io::Archive layout, file versions 211 and later) and throws
/// InputError when a count, string, value or offset reaches past the end of the file. OpenVDB 10
/// allocates whatever a stream declares (fuzz_asset: a 72 KB file asking for 1.6 GB strings), so
/// these lengths are checked first. Topology and voxel data are left to OpenVDB.
void checkVdbStreamLengths(const std::string& path);

} // namespace vdbslab::asset_detail
