#include <vdbslab/asset/Asset.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include "SyntheticVolumes.h"
#include "TestSupport.h"

#include <openvdb/io/File.h>

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <unistd.h>

using namespace vdbslab;

namespace {
struct Built
{
    CtVolume volume;
    LumenSegmentation seg;
    Asset asset;
};

Built build(double bandMm = 3.0, const openvdb::Vec3d& spacing = {2.0, 2.0, 2.0})
{
    Built b;
    openvdb::initialize();
    b.volume = test::bodyWithTube(64, 4.0, 0.0, spacing);
    b.seg = segmentLumen(b.volume);
    AssetOptions o;
    o.wallBandMm = bandMm;
    o.parametersJson = R"({"wall_band_mm":3})";
    b.asset = buildAsset(b.volume, b.seg, o);
    return b;
}

std::string fileBytes(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}
} // namespace

TEST(Asset, DensityIsLumenPlusWallBandOnly)
{
    const Built b = build(4.0);
    const auto& density = *b.asset.density;
    const auto& lumen = *b.asset.lumen;
    // Every lumen voxel is an active density voxel holding the volume's HU.
    auto dAcc = density.getConstAccessor();
    for (auto it = lumen.cbeginValueOn(); it; ++it) {
        ASSERT_TRUE(dAcc.isValueOn(it.getCoord()));
        const openvdb::Coord c = it.getCoord();
        ASSERT_EQ(dAcc.getValue(c), b.volume.at(c.x(), c.y(), c.z()));
    }
    // Active density voxels lie within the band (4 mm = 2 voxels, Chebyshev) of the lumen, and
    // every voxel within 2 voxels of the lumen is active.
    auto lAcc = lumen.getConstAccessor();
    for (auto it = density.cbeginValueOn(); it; ++it) {
        const openvdb::Coord c = it.getCoord();
        bool near = false;
        for (int dz = -2; dz <= 2 && !near; ++dz)
            for (int dy = -2; dy <= 2 && !near; ++dy)
                for (int dx = -2; dx <= 2 && !near; ++dx) near = lAcc.isValueOn(c.offsetBy(dx, dy, dz));
        ASSERT_TRUE(near) << c;
    }
    const double ratio = double(density.activeVoxelCount()) / double(lumen.activeVoxelCount());
    EXPECT_GT(ratio, 1.5);
    EXPECT_LT(ratio, 4.0);
    EXPECT_LT(density.activeVoxelCount(), b.volume.voxelCount() / 10);
}

TEST(Asset, WriteReadRoundTripKeepsGridsTransformAndMetadata)
{
    Built b = build(3.0, {0.6, 0.6, 2.5});
    b.asset.extraMetadata.insertMeta("later_stage_key", openvdb::StringMetadata("hello"));
    const std::string path = test::outputPath("asset.vdb");
    writeAsset(b.asset, path);
    const Asset r = readAsset(path);
    EXPECT_EQ(r.dims, b.volume.dims);
    EXPECT_EQ(r.formatVersion, kAssetFormatVersion);
    EXPECT_EQ(r.source, "synthetic");
    EXPECT_EQ(r.parametersJson, R"({"wall_band_mm":3})");
    ASSERT_EQ(r.segments.size(), b.seg.kept.size());
    EXPECT_EQ(r.segments[0].voxels, b.seg.kept[0].voxels);
    EXPECT_EQ(r.segments[0].bbox, b.seg.kept[0].bbox);
    EXPECT_EQ(r.density->activeVoxelCount(), b.asset.density->activeVoxelCount());
    EXPECT_EQ(r.lumen->activeVoxelCount(), b.asset.lumen->activeVoxelCount());
    EXPECT_EQ(r.density->transform(), b.asset.density->transform());
    EXPECT_EQ(r.extraMetadata.metaValue<std::string>("later_stage_key"), "hello");
    // Half-float storage: HU integers up to 2048 are exact.
    auto a0 = b.asset.density->getConstAccessor();
    auto a1 = r.density->getConstAccessor();
    for (auto it = b.asset.density->cbeginValueOn(); it; ++it) ASSERT_EQ(a1.getValue(it.getCoord()), *it);
    (void)a0;
}

TEST(Asset, FailedWriteLeavesNoFile)
{
    const Built b = build();
    const std::string dir = test::outputPath("ro");
    std::filesystem::create_directories(dir);
    EXPECT_THROW(writeAsset(b.asset, dir), OutputError);                    // path is a directory
    EXPECT_THROW(writeAsset(b.asset, dir + "/missing/a.vdb"), OutputError); // folder missing
    std::filesystem::permissions(dir,
                                 std::filesystem::perms::owner_read | std::filesystem::perms::owner_exec);
    if (::access(dir.c_str(), W_OK) != 0) { // root ignores permissions
        EXPECT_THROW(writeAsset(b.asset, dir + "/a.vdb"), OutputError);
        EXPECT_FALSE(std::filesystem::exists(dir + "/a.vdb"));
    }
    std::filesystem::permissions(dir, std::filesystem::perms::owner_all);
    EXPECT_EQ(test::countFilesContaining(dir, ".tmp"), 0);
}

TEST(Asset, RejectsForeignAndNewerFiles)
{
    // A plain OpenVDB file without our metadata.
    const std::string plain = test::outputPath("plain.vdb");
    {
        auto g = openvdb::FloatGrid::create();
        g->setName("density");
        openvdb::io::File f(plain);
        f.write({g});
        f.close();
    }
    EXPECT_THROW(readAsset(plain), InputError);
    // A newer format version.
    Built b = build();
    b.asset.formatVersion = kAssetFormatVersion + 1;
    const std::string newer = test::outputPath("newer.vdb");
    writeAsset(b.asset, newer);
    try {
        readAsset(newer);
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("not supported"), std::string::npos);
    }
    // Truncated file.
    b.asset.formatVersion = kAssetFormatVersion;
    const std::string good = test::outputPath("good.vdb"), cut = test::outputPath("cut.vdb");
    writeAsset(b.asset, good);
    std::filesystem::copy_file(good, cut);
    std::filesystem::resize_file(cut, std::filesystem::file_size(good) / 2);
    EXPECT_THROW(readAsset(cut), InputError);
    EXPECT_THROW(readAsset(test::outputPath("nothing.vdb")), InputError);
}

// Regression (fuzz_text, docs/reliability.md): malformed segment JSON threw nlohmann's exception
// types instead of vdbslab::InputError.
TEST(Asset, MalformedSegmentJsonIsAnInputError)
{
    for (const char* text : {"\n", "{}", "[{\"id\": 1}]", "[{\"id\": \"x\", \"role\": 3}]", "[1, 2]"})
        EXPECT_THROW((void)segmentsFromJson(text), InputError) << text;
    EXPECT_TRUE(segmentsFromJson("[]").empty());
}

// Regression (fuzz_asset): OpenVDB allocates whatever length a stream declares (a 72 KB file asked
// for 1.6 GB strings). Lengths of the outer structure are now checked before OpenVDB reads.
TEST(Asset, MetadataLengthBeyondTheFileIsAnInputError)
{
    const Built b = build();
    const std::string path = test::outputPath("huge-string.vdb");
    writeAsset(b.asset, path);
    std::string bytes = fileBytes(path);
    EXPECT_NO_THROW(readAsset(path)); // our own files pass the check
    // The first string-typed metadata value: type name "string" (length 6), then its byte count.
    const std::string typeName("\x06\x00\x00\x00string", 10);
    const std::size_t at = bytes.find(typeName);
    ASSERT_NE(at, std::string::npos);
    const std::uint32_t huge = 0x60000000;
    std::memcpy(&bytes[at + typeName.size()], &huge, 4);
    std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
    try {
        (void)readAsset(path);
        FAIL() << "a 1.5 GB metadata string in a small file was accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("corrupt .vdb"), std::string::npos) << e.what();
    }
}

// Regression (fuzz_asset, docs/reliability.md): OpenVDB also trusts the lengths inside the grids
// (topology, Blosc buffers): corrupt grid bytes, or a header version that makes it parse them
// differently, made it ask for up to 2^59 bytes. Assets now carry a CRC-32 of the whole file,
// checked before OpenVDB reads a grid.
TEST(Asset, DamagedBytesAreAnInputErrorBeforeOpenVdbReadsTheGrids)
{
    const Built b = build();
    const std::string path = test::outputPath("crc.vdb");
    writeAsset(b.asset, path);
    const std::string bytes = fileBytes(path);
    // The stamped value: 8 hex digits, not the placeholder.
    const std::string key("vdbslab_crc32\x06\x00\x00\x00string\x08\x00\x00\x00", 27);
    const std::size_t at = bytes.find(key);
    ASSERT_NE(at, std::string::npos);
    const std::string stamped = bytes.substr(at + key.size(), 8);
    EXPECT_NE(stamped, "00000000");
    EXPECT_EQ(stamped.find_first_not_of("0123456789abcdef"), std::string::npos) << stamped;
    EXPECT_NO_THROW(readAsset(path));
    // One flipped byte in the grids, as the fuzzer did, ...
    const std::size_t gridsFrom = bytes.find("density", at); // the first grid descriptor
    ASSERT_NE(gridsFrom, std::string::npos);
    // ... and in the header's file version (which decides how OpenVDB parses everything after it)
    // and inside a metadata value (a damaged slab table would render a wrong image).
    const std::size_t segments = bytes.find("vdbslab_segments"); // name, "string", size, then JSON
    ASSERT_NE(segments, std::string::npos);
    for (std::size_t offset : {std::size_t(8), segments + 16 + 10 + 4 + 5, gridsFrom,
                               (gridsFrom + bytes.size()) / 2, bytes.size() - 1}) {
        std::string damaged = bytes;
        damaged[offset] = char(damaged[offset] ^ 0x5a);
        const std::string out = test::outputPath("crc-damaged.vdb");
        std::ofstream(out, std::ios::binary) << damaged;
        try {
            (void)readAsset(out);
            FAIL() << "a damaged byte at " << offset << " of " << bytes.size() << " was accepted";
        } catch (const InputError& e) {
            if (offset != 8) { // a header version the walk does not know: "no checksum" first
                EXPECT_NE(std::string(e.what()).find("file is damaged"), std::string::npos) << e.what();
            }
        }
    }
    // Grid offsets cleared (header byte 20): OpenVDB would parse every grid while opening.
    {
        std::string noOffsets = bytes;
        ASSERT_EQ(noOffsets[20], 1);
        noOffsets[20] = 0;
        const std::string out = test::outputPath("no-offsets.vdb");
        std::ofstream(out, std::ios::binary) << noOffsets;
        try {
            (void)readAsset(out);
            FAIL() << "a file without grid offsets was opened";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("without grid offsets"), std::string::npos) << e.what();
        }
    }
    // An asset of format 1 (no checksum) is refused with what to do.
    Built old = build();
    old.asset.formatVersion = 1;
    const std::string v1 = test::outputPath("v1.vdb");
    writeAsset(old.asset, v1);
    try {
        (void)readAsset(v1);
        FAIL() << "a format-1 asset was accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("convert the CT again"), std::string::npos) << e.what();
    }
}
