// vdbslab: reading CT volumes (DICOM series, NIfTI-1/2, MetaImage, NRRD) and writing NIfTI,
// MetaImage and NRRD.
//
// DICOM goes through GDCM (it decodes JPEG 2000, JPEG-LS and RLE transfer syntaxes), NIfTI and
// NRRD through ITK's ImageIO classes, MetaImage through our own reader (ITK's MetaIO has memory
// errors on malformed headers; docs/reliability.md). ITK writes all three. Every reader returns HU in RAS
// world millimetres (see Volume.h) and throws InputError with the path and the cause for anything it cannot
// accept.
#pragma once

#include <vdbslab/Volume.h>
#include <vdbslab/util/Interrupt.h>

#include <cstdint>
#include <string>

namespace vdbslab {

struct ReadOptions
{
    /// Volumes whose dense float HU array would exceed this are refused before anything is
    /// allocated (ResourceError, with how much was asked and how to raise the limit).
    std::uint64_t memoryBudgetBytes = std::uint64_t(8) << 30;
    /// Relative tolerance on the spacing between consecutive DICOM slices.
    double sliceGapTolerance = 0.01;
    Interrupter* interrupter = nullptr;
};

/// Reads a volume: a directory is a DICOM series; files by extension: .nii, .nii.gz, .mhd, .mha,
/// .nrrd, .nhdr.
CtVolume readVolume(const std::string& path, const ReadOptions& options = {});

/// Reads one DICOM series from a directory (all files in it must belong to that series).
CtVolume readDicomSeries(const std::string& directory, const ReadOptions& options = {});

/// Reads a NIfTI-1/2, MetaImage or NRRD file (chosen by extension).
CtVolume readImageFile(const std::string& path, const ReadOptions& options = {});

/// Writes a volume as NIfTI (.nii, .nii.gz), MetaImage (.mha) or NRRD (.nrrd) as int16 HU
/// (values are rounded and clamped) or float32 when `asFloat`. Atomic: on failure no file is left.
/// The `interrupter` is polled before writing and once more before the file is committed: an
/// interrupt while the writer runs leaves no file either (InterruptedError).
void writeVolume(const CtVolume& volume, const std::string& path, bool asFloat = false,
                 Interrupter* interrupter = nullptr);

/// Throws ResourceError when a dense float volume of `voxels` voxels exceeds the budget.
void checkMemoryBudget(std::uint64_t voxels, const ReadOptions& options, const std::string& path);

} // namespace vdbslab
