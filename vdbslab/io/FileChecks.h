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

/// Checks a NIfTI-1/2 header (plain or gzip) before ITK reads it: sizeof_hdr 348 or 540 with the
/// matching magic; pixdim, the quaternion, its offsets and the sform rows finite and below 1e12 in
/// magnitude, spacings and sform columns not (near) zero. ITK feeds them to a LINPACK SVD in float
/// that never returns, or a vnl check that aborts, on NaN or overflow (fuzz_nifti found both).
void checkNiftiHeaderNumbers(const std::string& path);

/// Checks a NRRD file (.nrrd, or a .nhdr and its data file) before ITK reads it. teem's ascii
/// decoder reads each value with fscanf("%s") into a fixed stack buffer, so one long token in
/// ascii data overwrote the stack (a 1164-byte file aborted the process: "stack smashing"): ascii
/// data must be tokens of at most 64 characters. A detached data file must be a regular file (a
/// device or a pipe would be read without end); spacings must be finite (teem's "nan" for an
/// axis without one became 1 mm in ITK).
void checkNrrdData(const std::string& path);

} // namespace vdbslab
