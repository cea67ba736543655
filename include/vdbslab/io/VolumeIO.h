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
    /// Volumes whose reading, with the work the caller declares below, would need more memory
    /// than this are refused before their voxels are allocated (ResourceError, with how much was
    /// asked and how to raise the limit). Counted per voxel: what the caller already holds, and
    /// the larger of the read's own peak (the float HU array, 4 bytes, and where a library reads
    /// the file whole first, its buffer of the stored type) and the floats with the caller's work
    /// after the read. So it bounds the peak of a whole conversion, not only of the float array.
    std::uint64_t memoryBudgetBytes = std::uint64_t(8) << 30;
    /// Bytes per voxel the caller's work on the volume needs after it is read, beside the floats
    /// (convertVolume: segmentationBytesPerVoxel).
    std::uint32_t workBytesPerVoxel = 0;
    /// Bytes per voxel the caller already holds while this volume is read (a mask read beside the
    /// CT volume of the same grid: that volume's floats and the air mask).
    std::uint32_t heldBytesPerVoxel = 0;
    /// DICOM: the series to read from a folder that holds several (a study's supine and prone
    /// scans, a scout): its SeriesInstanceUID or a unique start of it. Empty: the folder must hold
    /// one series, or the error lists them (UID, slices, size, description).
    std::string dicomSeries;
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

/// Throws ResourceError when reading `voxels` voxels, with the read's own peak of
/// `readBytesPerVoxel` (its float array included) and the caller's held and later work
/// (ReadOptions), exceeds the budget.
void checkMemoryBudget(std::uint64_t voxels, const ReadOptions& options, const std::string& path,
                       std::uint32_t readBytesPerVoxel = sizeof(float));

} // namespace vdbslab
