// Small synthetic CT slices written with GDCM: the DICOM fuzz target's valid neighbours and seeds.
#pragma once

#include <string>

namespace vdbslab::fuzz {

enum class DicomEncoding { Raw, Jpeg2000, Rle };

/// Writes slice `index` (ImagePositionPatient z = index mm) of a 16 x 16 CT series to `path`.
/// Throws std::runtime_error when GDCM cannot write it.
void writeSyntheticSlice(const std::string& path, int index, DicomEncoding encoding);

} // namespace vdbslab::fuzz
