// libFuzzer target: the asset (.vdb with our metadata, slab tables and centerline): readAsset, then
// every stored table the renderers decode (slab sets, centerline).
#include "FuzzSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/slab/SlabSet.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    using namespace vdbslab;
    static const bool initialised = (openvdb::initialize(), true);
    (void)initialised;
    const auto path = fuzz::scratchDir() / "input.vdb";
    fuzz::writeBytes(path, data, size);
    fuzz::expectValidOrError([&] {
        const Asset asset = readAsset(path.string());
        (void)loadSlabSets(asset);
        (void)loadCenterline(asset);
    });
    return 0;
}
