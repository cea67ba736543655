// libFuzzer target: the text parsers - centerline JSON (also `vdbslab centerline --json` files),
// segment JSON (asset metadata) and the base64 + zlib slab tables. The first byte picks the parser.
#include "FuzzSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/slab/SlabSet.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    using namespace vdbslab;
    if (size < 1) return 0;
    const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
    fuzz::expectValidOrError([&] {
        switch (data[0] % 3) {
        case 0:
            (void)centerlineFromJson(text);
            break;
        case 1:
            (void)segmentsFromJson(text);
            break;
        default:
            (void)decodeSlabSet(text);
            break;
        }
    });
    return 0;
}
