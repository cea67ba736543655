// vdbslab (internal): a structural walk over a DICOM file's bytes before GDCM reads it.
//
// Debian's GDCM 3.0 is built with assertions and trusts what a file declares: fuzz_dicom found
// files that make it allocate gigabytes (an element length beyond the file) or abort the process
// (`assert(0 && "Should not happen")` in its file-meta and explicit-VR element readers, reached by
// a sequence or an undefined length inside the file meta group, a file that ends inside or right
// after that group, an element header cut off by the end of the file, or a VR that is not two
// letters of PS3.5 Table 6.2-1). This walk refuses exactly those shapes, with one InputError naming
// the file and the element. It is not a parser: it reads tags, VRs and lengths only (PS3.5 §7.1),
// steps into sequences and items, skips encapsulated pixel-data fragments, reads big-endian data
// sets as such, and refuses the deflated transfer syntax (GDCM asserts on a damaged deflate
// stream; CT scanners do not write it).
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace vdbslab {

/// The bytes of `file` when it starts like a DICOM file: the "DICM" prefix after the 128-byte
/// preamble (Part 10), or, for preamble-less files, a first data element of group 0x0002 or
/// 0x0008 (little endian); nullopt otherwise (only the head is read then).
std::optional<std::vector<unsigned char>> readIfDicom(const std::string& file);

/// Throws InputError when the structure of the DICOM bytes `b` (read from `file`) is one that
/// GDCM does not survive (see above).
void checkDicomStructure(const std::string& file, const std::vector<unsigned char>& b);

} // namespace vdbslab
