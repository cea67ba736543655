// The slab renderer's on-disk slab image database (L3): round trip, every check on reading
// (projection, size, checksum), the input digest, and a folder that cannot be made.
#include "TestSupport.h"

#include "../../vdbslab/render/SlabImageStore.h" // internal

#include <vdbslab/asset/Asset.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>

using namespace vdbslab;
using namespace vdbslab::render_detail;
using vdbslab::test::countFilesContaining;
using vdbslab::test::outputPath;
namespace fs = std::filesystem;

namespace {

SlabImage sampleImage()
{
    SlabImage img;
    img.proj.axis = 2, img.proj.u = 0, img.proj.v = 1, img.proj.sigma = -1;
    img.proj.wFront = 12.5, img.proj.thickness = 16, img.proj.qu = 0.05, img.proj.qv = -0.1;
    img.proj.u0 = -3.25, img.proj.v0 = 4.0, img.proj.h = 0.5, img.proj.width = 5, img.proj.height = 3;
    img.proj.clip = openvdb::BBoxd(openvdb::Vec3d(-4, 3, 0), openvdb::Vec3d(0, 6, 12.5));
    std::vector<std::uint32_t> rgba;
    for (int i = 0; i < 15; ++i) {
        rgba.push_back(0x01020304u * std::uint32_t(i + 1));
        img.depth.push_back(i == 7 ? Image::kNoHit : 0.25f * float(i));
    }
    img.rgba = BorderedTexels(5, 3, rgba.data());
    img.samples = 1234;
    return img;
}

std::string freshFolder(const std::string& name)
{
    const std::string dir = outputPath(name);
    fs::remove_all(dir);
    return dir;
}

/// Writes sampleImage() under keys 1..count into the store of `digest` in `dir`; sets `folder` to
/// the store's folder and returns one file's size.
std::uint64_t writeImages(const std::string& dir, std::uint64_t digest, std::uint64_t count,
                          std::string& folder)
{
    SlabImageStore store(dir, digest);
    for (std::uint64_t k = 1; k <= count; ++k) store.write(k, sampleImage());
    folder = store.folder();
    return store.bytes() / count;
}

/// Sets the file's modification time `hours` before now (an earlier run's file).
void writtenHoursAgo(const fs::path& file, int hours)
{
    fs::last_write_time(file, fs::file_time_type::clock::now() - std::chrono::hours(hours));
}

} // namespace

TEST(SlabImageStore, RoundTripAndEveryCheckOnReading)
{
    SlabImageStore store(freshFolder("l3-roundtrip"), 0xabcdef);
    const SlabImage img = sampleImage();
    EXPECT_EQ(store.read(42, img.proj), nullptr);
    EXPECT_EQ(store.misses, 1u);
    store.write(42, img);
    EXPECT_EQ(store.writes, 1u);
    const auto back = store.read(42, img.proj);
    ASSERT_NE(back, nullptr);
    EXPECT_EQ(back->rgba, img.rgba);
    EXPECT_EQ(back->depth, img.depth); // kNoHit (infinity) included
    EXPECT_EQ(back->samples, img.samples);
    EXPECT_EQ(store.hits, 1u);

    // Another image's projection (even one ulp off), another key: not this file's image.
    SlabProjection other = img.proj;
    other.qu = std::nextafter(other.qu, 1.0);
    EXPECT_EQ(store.read(42, other), nullptr);
    EXPECT_EQ(store.rejected, 1u);
    EXPECT_EQ(store.read(43, img.proj), nullptr);

    const std::string file = store.folder() + "/000000000000002a.slab";
    ASSERT_TRUE(fs::exists(file));
    const auto size = fs::file_size(file);
    { // one flipped pixel byte: the checksum rejects it
        std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
        f.seekp(std::streamoff(size - 40));
        f.put('\x7f');
    }
    EXPECT_EQ(store.read(42, img.proj), nullptr);
    fs::resize_file(file, size - 3); // truncated
    EXPECT_EQ(store.read(42, img.proj), nullptr);
    EXPECT_EQ(store.rejected, 3u);
    store.write(42, img); // the next write replaces the unusable file
    EXPECT_NE(store.read(42, img.proj), nullptr);
    EXPECT_EQ(countFilesContaining(store.folder(), ".tmp"), 0) << "atomic writes leave no temporaries";
}

TEST(SlabImageStore, BudgetDeletesTheLeastRecentlyUsedImages)
{
    const std::string dir = freshFolder("l3-budget");
    const SlabImage img = sampleImage();
    std::uint64_t fileBytes = 0;
    {
        SlabImageStore probe(dir, 9);
        probe.write(1, img);
        fileBytes = probe.bytes();
        ASSERT_GT(fileBytes, 0u);
    }
    fs::remove_all(dir);
    SlabImageStore store(dir, 9, fileBytes * 5 / 2); // room for two images
    store.write(1, img);
    store.write(2, img);
    EXPECT_NE(store.read(1, img.proj), nullptr); // 1 is now more recent than 2
    store.write(3, img);
    EXPECT_EQ(store.evictions, 1u);
    EXPECT_EQ(store.bytes(), 2 * fileBytes);
    EXPECT_EQ(store.read(2, img.proj), nullptr) << "the least recently used one went";
    EXPECT_NE(store.read(1, img.proj), nullptr);
    EXPECT_NE(store.read(3, img.proj), nullptr);
    EXPECT_EQ(countFilesContaining(store.folder(), ".slab"), 2);

    // A later run takes stock of what is there; an image larger than the budget is not stored.
    SlabImageStore later(dir, 9, fileBytes * 5 / 2);
    EXPECT_EQ(later.bytes(), 2 * fileBytes);
    SlabImageStore tiny(dir, 9, fileBytes + 1); // a smaller budget: the oldest goes at once
    EXPECT_EQ(tiny.evictions, 1u);
    EXPECT_EQ(tiny.bytes(), fileBytes);
    SlabImage big = img;
    const std::vector<std::uint32_t> bigTexels(18, 0x01020304u);
    big.proj.width = 6, big.rgba = BorderedTexels(6, 3, bigTexels.data()), big.depth.resize(18);
    tiny.write(4, big);
    EXPECT_EQ(tiny.writes, 0u);
    EXPECT_EQ(tiny.read(4, img.proj), nullptr);
}

TEST(SlabImageStore, AnImageReadInALaterRunOutlivesANewerUnreadOne)
{
    const std::string dir = freshFolder("l3-read-age");
    const SlabImage img = sampleImage();
    std::string folder;
    const std::uint64_t fileBytes = writeImages(dir, 9, 2, folder);
    auto file = [&](char key) { return fs::path(folder) / (std::string(15, '0') + key + ".slab"); };
    writtenHoursAgo(file('1'), 2);
    writtenHoursAgo(file('2'), 1);
    {
        SlabImageStore second(dir, 9); // a run that reads 1 only
        ASSERT_NE(second.read(1, img.proj), nullptr);
    }
    SlabImageStore third(dir, 9, fileBytes + 1); // room for one: the least recently used goes
    EXPECT_EQ(third.evictions, 1u);
    EXPECT_NE(third.read(1, img.proj), nullptr) << "read by the run before: the most recently used";
    EXPECT_EQ(third.read(2, img.proj), nullptr);
}

TEST(SlabImageStore, BudgetCoversTheFoldersOfOtherInputs)
{
    // A changed input reads another digest folder; the old one's images must not pile up beyond
    // the budget: they count towards it and the oldest go first, whichever input they belong to.
    const std::string dir = freshFolder("l3-other-inputs");
    const SlabImage img = sampleImage();
    std::string oldFolder;
    const std::uint64_t fileBytes = writeImages(dir, 1, 3, oldFolder);
    // Written an hour ago: older than anything the next input writes.
    for (const fs::directory_entry& e : fs::directory_iterator(oldFolder)) writtenHoursAgo(e.path(), 1);
    // Things in the root that are not the database's stay whatever happens.
    std::ofstream(fs::path(dir) / "notes.txt") << "mine";
    fs::create_directories(fs::path(dir) / "keep");
    std::ofstream(fs::path(dir) / "keep" / "0123456789abcdef.slab") << "not in a digest folder";

    SlabImageStore next(dir, 2, 4 * fileBytes + fileBytes / 2); // room for four images in all
    EXPECT_EQ(next.otherBytes(), 3 * fileBytes);
    EXPECT_EQ(next.evictions, 0u);
    next.write(10, img); // four in all
    EXPECT_EQ(next.evictions, 0u);
    next.write(11, img); // five: the oldest of the other input's goes, not one of this input's
    EXPECT_EQ(next.evictions, 1u);
    EXPECT_EQ(next.otherBytes(), 2 * fileBytes);
    EXPECT_EQ(next.bytes(), 2 * fileBytes);
    EXPECT_EQ(countFilesContaining(oldFolder, ".slab"), 2);
    EXPECT_NE(next.read(10, img.proj), nullptr);

    // A third input with room for one image: at once every other image but the newest goes, and
    // the first input's folder, left empty, is removed.
    SlabImageStore third(dir, 3, fileBytes + fileBytes / 2);
    EXPECT_EQ(third.evictions, 3u);
    EXPECT_EQ(third.otherBytes(), fileBytes);
    EXPECT_FALSE(fs::exists(oldFolder));
    EXPECT_EQ(countFilesContaining(next.folder(), ".slab"), 1);
    EXPECT_TRUE(fs::exists(fs::path(dir) / "notes.txt"));
    EXPECT_TRUE(fs::exists(fs::path(dir) / "keep" / "0123456789abcdef.slab"));
}

TEST(SlabImageStore, DeferredShadingImagesKeepTheirNormalTexels)
{
    SlabImage img = sampleImage();
    std::vector<std::uint32_t> normal(15);
    for (std::size_t i = 0; i < normal.size(); ++i) normal[i] = 0x80807f00u + std::uint32_t(i);
    img.normal = BorderedTexels(5, 3, normal.data());
    SlabImageStore store(freshFolder("l3-normals"), 0x5eed, ~std::uint64_t(0), true);
    store.write(7, img);
    const auto back = store.read(7, img.proj);
    ASSERT_NE(back, nullptr);
    EXPECT_EQ(back->normal, img.normal);
    EXPECT_EQ(back->rgba, img.rgba);
    EXPECT_EQ(back->depth, img.depth);
    // One store holds one kind: an image without normals is not written to it, and a plain
    // store neither writes nor reads (a file of the wrong size) images with them.
    store.write(8, sampleImage());
    EXPECT_EQ(store.read(8, img.proj), nullptr);
    SlabImageStore plain(store.folder() + "/..", 0x5eed);
    plain.write(9, img);
    EXPECT_EQ(plain.writes, 0u);
    EXPECT_EQ(plain.read(7, img.proj), nullptr);
    EXPECT_EQ(plain.rejected, 1u);
}

TEST(SlabImageStore, DigestFollowsEveryInput)
{
    openvdb::initialize();
    PhantomOptions po;
    po.dims = openvdb::Coord(32);
    const Phantom ph = makePhantom(po);
    const Asset asset = buildAsset(ph.volume, segmentLumen(ph.volume));
    const SlabSets sets = buildSlabSets(*asset.lumen);
    const TransferFunction tf = TransferFunction::preset("ctc");
    const SlabRenderOptions o;
    const std::uint64_t d = slabImageDigest(*asset.density, sets, tf, {}, o);
    EXPECT_EQ(slabImageDigest(*asset.density, sets, tf, {}, o), d) << "deterministic";
    SlabSets timed = sets; // a rebuild differs only in its build time: the same images
    timed.sets[0].buildSeconds += 1.0;
    timed.buildSeconds += 1.0;
    EXPECT_EQ(slabImageDigest(*asset.density, timed, tf, {}, o), d);

    openvdb::FloatGrid::Ptr changed = asset.density->deepCopy();
    const openvdb::Coord c = changed->tree().cbeginLeaf()->origin();
    changed->tree().setValueOnly(c, changed->tree().getValue(c) + 1.0f);
    EXPECT_NE(slabImageDigest(*changed, sets, tf, {}, o), d) << "one voxel";
    EXPECT_NE(slabImageDigest(*asset.density, sets, TransferFunction::preset("soft-tissue"), {}, o), d);
    ShadingParameters shiny;
    shiny.shininess = 25.0f;
    EXPECT_NE(slabImageDigest(*asset.density, sets, tf, shiny, o), d);
    SlabRenderOptions tolerance = o;
    tolerance.toleranceDeg = 4.0;
    EXPECT_NE(slabImageDigest(*asset.density, sets, tf, {}, tolerance), d);
    SlabOptions thin;
    thin.thickness = 8;
    EXPECT_NE(slabImageDigest(*asset.density, buildSlabSets(*asset.lumen, thin), tf, {}, o), d);
    SlabRenderOptions deferred = o; // unlit images with normals (the default) are another kind of image
    deferred.deferredShading = !o.deferredShading;
    EXPECT_NE(slabImageDigest(*asset.density, sets, tf, {}, deferred), d);
    SlabRenderOptions compositing = o; // options that do not shape slab images share images
    compositing.warp = WarpMode::Plane;
    compositing.exactLayers = 2;
    compositing.holeFillAlpha = 0.0f;
    compositing.switchBlendDegrees = 0.0;
    EXPECT_EQ(slabImageDigest(*asset.density, sets, tf, {}, compositing), d);
}

TEST(SlabImageStore, FolderThatCannotBeMadeIsAnOutputError)
{
    const std::string file = outputPath("l3-a-file");
    std::ofstream(file) << "x";
    try {
        SlabImageStore store(file + "/db", 1);
        FAIL() << "a folder inside a file";
    } catch (const OutputError& e) {
        EXPECT_NE(std::string(e.what()).find("l3-a-file"), std::string::npos) << e.what();
    }
    EXPECT_THROW(SlabImageStore("", 1), OutputError);
}
