// libFuzzer target: MetaImage (.mha, header and data in one file) and NRRD (.nrrd) reading through
// ITK's ImageIO classes and our header checks. The first byte picks the format.
#include "FuzzSupport.h"

#include <vdbslab/io/VolumeIO.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    using namespace vdbslab;
    if (size < 1) return 0;
    const auto path = fuzz::scratchDir() / ((data[0] & 1) ? "input.nrrd" : "input.mha");
    fuzz::writeBytes(path, data + 1, size - 1);
    ReadOptions options;
    options.memoryBudgetBytes = fuzz::kFuzzMemoryBudget;
    fuzz::expectValidOrError([&] { (void)readVolume(path.string(), options); });
    return 0;
}
