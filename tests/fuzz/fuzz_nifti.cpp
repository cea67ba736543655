// libFuzzer target: NIfTI-1/2 reading (readVolume on a .nii file, through ITK's NIfTI ImageIO and
// our header checks). The first byte picks plain .nii or gzip-compressed .nii.gz.
#include "FuzzSupport.h"

#include <vdbslab/io/VolumeIO.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    using namespace vdbslab;
    if (size < 1) return 0;
    const bool gz = (data[0] & 1) != 0;
    const auto path = fuzz::scratchDir() / (gz ? "input.nii.gz" : "input.nii");
    fuzz::writeBytes(path, data + 1, size - 1);
    ReadOptions options;
    options.memoryBudgetBytes = fuzz::kFuzzMemoryBudget;
    fuzz::expectValidOrError([&] { (void)readVolume(path.string(), options); });
    return 0;
}
