// libFuzzer target: DICOM series loading. The fuzzed bytes are the middle slice of a folder whose
// two other slices are valid (synthetic 16 x 16 CT written with GDCM), so the mutations reach the
// series checks (UIDs, geometry, spacing) and the decoders (raw, JPEG 2000, RLE), not only the
// file parser.
//
// VDBSLAB_FUZZ_WRITE_SEEDS=DIR: write the seed corpus (the middle slice in each encoding) to DIR
// and exit; tests/fuzz/make-seeds.sh uses it.
#include "DicomSynth.h"
#include "FuzzSupport.h"

#include <vdbslab/io/VolumeIO.h>

#include <cstdio>

extern "C" int LLVMFuzzerInitialize(int*, char***)
{
    using namespace vdbslab::fuzz;
    if (const char* seeds = std::getenv("VDBSLAB_FUZZ_WRITE_SEEDS")) {
        std::filesystem::create_directories(seeds);
        const std::filesystem::path dir(seeds);
        writeSyntheticSlice((dir / "slice1-raw.dcm").string(), 1, DicomEncoding::Raw);
        writeSyntheticSlice((dir / "slice1-j2k.dcm").string(), 1, DicomEncoding::Jpeg2000);
        writeSyntheticSlice((dir / "slice1-rle.dcm").string(), 1, DicomEncoding::Rle);
        std::exit(0);
    }
    const auto series = scratchDir() / "series";
    std::filesystem::create_directories(series);
    writeSyntheticSlice((series / "slice0.dcm").string(), 0, DicomEncoding::Raw);
    writeSyntheticSlice((series / "slice2.dcm").string(), 2, DicomEncoding::Jpeg2000);
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    using namespace vdbslab;
    const auto series = fuzz::scratchDir() / "series";
    fuzz::writeBytes(series / "slice1.dcm", data, size);
    ReadOptions options;
    options.memoryBudgetBytes = fuzz::kFuzzMemoryBudget;
    fuzz::expectValidOrError([&] { (void)readVolume(series.string(), options); });
    return 0;
}
