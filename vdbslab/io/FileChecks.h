// vdbslab (internal): completeness checks that the third-party readers do not make.
//
// ITK reads a truncated .nii.gz without raising an error (it warns on stderr and returns zeros),
// which would silently turn a damaged scan into a wrong asset; its NIfTI reader hangs on some
// header numbers. These checks run before ITK reads the header or the voxels.
#pragma once

#include <cstdint>
#include <string>

namespace vdbslab {

/// Decompresses the whole gzip stream of `path` (without keeping it) and throws InputError when
/// it is truncated or corrupt, or yields fewer than `minBytes` bytes.
void checkGzipComplete(const std::string& path, std::uint64_t minBytes);

/// Checks the geometry numbers of a NIfTI-1/2 header (plain or gzip) before ITK reads it: pixdim,
/// the quaternion, its offsets and the sform rows must be finite and below 1e12 in magnitude.
/// ITK feeds them to a LINPACK SVD that never returns on NaN or overflow (fuzz_nifti found a header
/// that hung the reader). Headers it cannot recognise are left to ITK's own checks.
void checkNiftiHeaderNumbers(const std::string& path);

} // namespace vdbslab
