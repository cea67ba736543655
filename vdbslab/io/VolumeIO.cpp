// Format dispatch and shared checks for the volume readers.
#include <vdbslab/io/VolumeIO.h>

#include "io/PathText.h"

#include <algorithm>
#include <filesystem>
#include <sstream>

namespace fs = std::filesystem;

namespace vdbslab {

void checkMemoryBudget(std::uint64_t voxels, const ReadOptions& options, const std::string& path,
                       std::uint32_t readBytesPerVoxel)
{
    // Refuse before allocating: the peak is what the caller holds, and the larger of the read's
    // own peak and the floats of CtVolume with the caller's later work on them.
    const std::uint64_t perVoxel =
        std::uint64_t(options.heldBytesPerVoxel) +
        std::max<std::uint64_t>(readBytesPerVoxel, sizeof(float) + std::uint64_t(options.workBytesPerVoxel));
    const long double bytes = (long double)voxels * perVoxel;
    if (bytes > (long double)options.memoryBudgetBytes) {
        std::ostringstream s;
        s << path << ": volume of " << voxels << " voxels needs " << double(bytes / (1024.0L * 1024 * 1024))
          << " GiB (" << perVoxel << " bytes a voxel: its float HU values and the work on them), more than "
          << "the memory budget of " << double(options.memoryBudgetBytes) / (1024.0 * 1024 * 1024)
          << " GiB (raise it with --memory-budget GiB)";
        throw ResourceError(s.str());
    }
}

CtVolume readVolume(const std::string& path, const ReadOptions& options)
{
    std::error_code ec;
    if (path.empty()) throw InputError("(empty path)", "no input given");
    if (!fs::exists(path, ec)) throw InputError(path, "no such file or directory");
    if (fs::is_directory(path, ec)) return readDicomSeries(path, options);
    if (!fs::is_regular_file(path, ec)) // a device or a pipe would be read without end
        throw InputError(path, "is not a regular file (a device, pipe or socket)");
    for (const char* ext : {".nii", ".nii.gz", ".mhd", ".mha", ".nrrd", ".nhdr"})
        if (io_detail::hasExtension(path, ext)) return readImageFile(path, options);
    throw InputError(
        path, "unsupported file type (expected a DICOM folder, .nii, .nii.gz, .mhd, .mha, .nrrd or .nhdr)");
}

} // namespace vdbslab
