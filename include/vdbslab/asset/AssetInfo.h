// vdbslab: a description of an asset as JSON (what `vdbslab info --json` and Python's Asset.info
// print: dims, spacing, transform, voxel counts, segments, bytes, grids, metadata keys).
#pragma once

#include <vdbslab/asset/Asset.h>

#include <string>

namespace vdbslab {

/// JSON text describing `asset`; `path` (may be empty) is the file it came from, for file_bytes.
std::string assetInfoJson(const Asset& asset, const std::string& path);

} // namespace vdbslab
