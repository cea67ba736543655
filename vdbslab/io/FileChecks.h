// vdbslab (internal): completeness checks that the third-party readers do not make.
//
// ITK reads a truncated .nii.gz or a MetaImage with short voxel data without raising an error
// (it warns on stderr and returns zeros), which would silently turn a damaged scan into a wrong
// asset. These checks run before ITK reads the voxels.
#pragma once

#include <cstdint>
#include <string>

namespace vdbslab {

/// Decompresses the whole gzip stream of `path` (without keeping it) and throws InputError when
/// it is truncated or corrupt, or yields fewer than `minBytes` bytes.
void checkGzipComplete(const std::string& path, std::uint64_t minBytes);

/// For a MetaImage (.mha/.mhd) with uncompressed voxel data: throws InputError when the data
/// (after the header in the same file, or in its ElementDataFile) is shorter than `bytes`.
void checkMetaImageData(const std::string& path, std::uint64_t bytes);

} // namespace vdbslab
