// vdbslab (internal): our own MetaImage (.mha/.mhd) reader.
//
// ITK 5.2's MetaIO (Debian 12) has memory errors on malformed headers that fuzz_meta_nrrd found:
// a heap-buffer-overflow in MetaImage::ReadStream, a division by zero, allocations of any size a
// header declares, and header parses running past 20 s. MetaImage is a short text header of
// `Key = Value` lines ending with ElementDataFile, followed by raw or zlib-compressed voxels, so
// reading it ourselves, with every number checked before use, costs less than guarding MetaIO.
// ITK still writes .mha (writeVolume); the round-trip tests hold the two to one convention.
#pragma once

#include <vdbslab/io/VolumeIO.h>

#include <string>

namespace vdbslab {

/// Reads a MetaImage: NDims 2-4 (a 4th dimension of size 1), one channel, any MET_ scalar
/// element type, either byte order, raw or zlib-compressed (CompressedData), data LOCAL or in one
/// ElementDataFile beside the header (with HeaderSize, including -1), binary or ASCII. File lists
/// and slice patterns are refused. ITK's conventions: Offset and TransformMatrix are LPS, row i of
/// TransformMatrix is index axis i's direction; the result is RAS like every reader's.
CtVolume readMetaImage(const std::string& path, const ReadOptions& options);

} // namespace vdbslab
