// Readers: the shared real DICOM series (TotalSegmentator test data, Apache-2.0) and the
// colon-gca60 NIfTI (Edinburgh Gut Cell Atlas, CC-BY 4.0), plus write/read round trips.
#include <vdbslab/io/VolumeIO.h>

#include "TestSupport.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

using namespace vdbslab;

TEST(VolumeIO, RealDicomSeriesJpeg2000)
{
    const std::string dir = test::sharedData("ct-dicom-j2k");
    if (dir.empty()) GTEST_SKIP() << "shared data missing";
    const CtVolume v = readVolume(dir);
    EXPECT_EQ(v.dims, openvdb::Coord(512, 512, 20));
    const openvdb::Vec3d sp = v.spacing();
    EXPECT_NEAR(sp[0], 0.977, 0.001);
    EXPECT_NEAR(sp[1], 0.977, 0.001);
    EXPECT_NEAR(sp[2], 2.0, 0.01);
    const auto [lo, hi] = std::minmax_element(v.hu.begin(), v.hu.end());
    EXPECT_GE(*lo, -3100.0f);
    EXPECT_LE(*lo, -900.0f); // outside air
    EXPECT_GE(*hi, 300.0f);  // bone
    EXPECT_LE(*hi, 4000.0f);
    // Slice order: world z (superior) is monotonic along k, with the measured 2 mm step.
    const double z0 = v.indexToWorldPoint({0, 0, 0})[2], z1 = v.indexToWorldPoint({0, 0, 1})[2];
    EXPECT_NEAR(std::abs(z1 - z0), 2.0, 0.01);
    // Mostly soft tissue in the middle of the body, air at the corners.
    EXPECT_LT(v.at(0, 0, 10), -900.0f);
    int tissue = 0;
    for (int j = 200; j < 312; ++j)
        for (int i = 200; i < 312; ++i) tissue += v.at(i, j, 10) > -200.0f && v.at(i, j, 10) < 300.0f;
    EXPECT_GT(tissue, 112 * 112 / 2);
}

TEST(VolumeIO, DicomSliceOrderIndependentOfFileNames)
{
    const std::string dir = test::sharedData("ct-dicom-j2k");
    if (dir.empty()) GTEST_SKIP() << "shared data missing";
    // Copy the series under names that sort in reverse position order.
    const std::string out = test::outputPath("renamed");
    std::filesystem::create_directories(out);
    std::vector<std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(dir)) files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    for (std::size_t i = 0; i < files.size(); ++i)
        std::filesystem::copy_file(files[i], out + "/" + std::to_string(1000 - i) + ".dcm");
    const CtVolume a = readVolume(dir), b = readVolume(out);
    ASSERT_EQ(a.dims, b.dims);
    EXPECT_TRUE(a.hu == b.hu);
    EXPECT_EQ(a.indexToWorld, b.indexToWorld);
}

TEST(VolumeIO, RealNiftiColon)
{
    const std::string path = test::sharedData("colon-gca60/colon-gca60.nii.gz");
    if (path.empty()) GTEST_SKIP() << "shared data missing";
    const CtVolume v = readVolume(path);
    EXPECT_EQ(v.dims, openvdb::Coord(186, 224, 229));
    EXPECT_NEAR(v.spacing()[0], 1.5, 1e-6);
    EXPECT_NEAR(v.spacing()[2], 1.5, 1e-6);
    const auto [lo, hi] = std::minmax_element(v.hu.begin(), v.hu.end());
    EXPECT_NEAR(*lo, -1000.0f, 1.0f);
    EXPECT_GE(*hi, 39.0f);
}

class RoundTrip : public ::testing::TestWithParam<const char*>
{
};

TEST_P(RoundTrip, KeepsVoxelsAndRasTransform)
{
    CtVolume v;
    v.dims = openvdb::Coord(7, 5, 3);
    v.hu.resize(v.voxelCount());
    for (std::size_t o = 0; o < v.hu.size(); ++o) v.hu[o] = float(int(o * 37 % 2000) - 1000);
    // Anisotropic, rotated about z by 90 degrees, origin far away.
    v.indexToWorld = makeIndexToWorld({0.6, 0.7, 2.5}, {1e5, -20, 5}, {0, 1, 0}, {-1, 0, 0}, {0, 0, 1});
    const std::string path = test::outputPath(std::string("rt") + GetParam());
    writeVolume(v, path);
    const CtVolume r = readVolume(path);
    ASSERT_EQ(r.dims, v.dims);
    EXPECT_TRUE(r.hu == v.hu);
    for (int a = 0; a < 4; ++a)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(r.indexToWorld(a, c), v.indexToWorld(a, c), 1e-3) << a << "," << c;
}

INSTANTIATE_TEST_SUITE_P(Formats, RoundTrip, ::testing::Values(".nii", ".nii.gz", ".mha", ".nrrd"));

TEST(VolumeIO, MemoryBudgetRefusesBeforeAllocating)
{
    CtVolume v;
    v.dims = openvdb::Coord(64, 64, 64);
    v.hu.assign(v.voxelCount(), -1000.0f);
    const std::string path = test::outputPath("budget.nii.gz");
    writeVolume(v, path);
    ReadOptions ro;
    ro.memoryBudgetBytes = 1 << 16;
    try {
        readVolume(path, ro);
        FAIL();
    } catch (const ResourceError& e) {
        EXPECT_NE(std::string(e.what()).find("--memory-budget"), std::string::npos);
    }
}

// Regression (fuzz_dicom, docs/reliability.md): a 5-byte file made Debian's GDCM abort the process
// on an internal assertion. It is now skipped as "not DICOM" before GDCM reads it.
TEST(VolumeIO, TinyNonDicomFileInSeriesFolderIsAnErrorNotACrash)
{
    namespace fs = std::filesystem;
    const fs::path dir = test::outputPath("tiny-dicom");
    fs::create_directories(dir);
    {
        std::ofstream f(dir / "slice.dcm", std::ios::binary);
        const unsigned char bytes[] = {0x00, 0x00, 0x10, 0x00, 0x0a};
        f.write(reinterpret_cast<const char*>(bytes), sizeof bytes);
    }
    try {
        (void)readVolume(dir.string());
        FAIL() << "a folder without DICOM images was accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("no DICOM images"), std::string::npos) << e.what();
    }
    // Next to a valid series the stray file is skipped and the series still loads.
    const std::string real = test::sharedData("ct-dicom-j2k");
    if (real.empty()) return;
    const fs::path mixed = test::outputPath("tiny-dicom-mixed");
    fs::create_directories(mixed);
    for (const auto& e : fs::directory_iterator(real)) fs::copy_file(e.path(), mixed / e.path().filename());
    fs::copy_file(dir / "slice.dcm", mixed / "zz-stray.dcm");
    EXPECT_EQ(readVolume(mixed.string()).dims.z(), 20);
}

// Regression (fuzz_nifti, docs/reliability.md): a NaN in the sform made ITK's orientation SVD loop
// forever. The header's geometry numbers are now checked before ITK reads them.
TEST(VolumeIO, NiftiWithNaNOrientationIsAnErrorNotAHang)
{
    CtVolume v;
    v.dims = openvdb::Coord(4, 4, 4);
    v.hu.assign(64, -1000.0f);
    v.indexToWorld = makeIndexToWorld(openvdb::Vec3d(1.0), openvdb::Vec3d(0.0), openvdb::Vec3d(1, 0, 0),
                                      openvdb::Vec3d(0, 1, 0), openvdb::Vec3d(0, 0, 1));
    const std::string path = test::outputPath("nan-sform.nii");
    writeVolume(v, path);
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    const float nan = std::nanf("");
    f.seekp(280); // srow_x[0]
    f.write(reinterpret_cast<const char*>(&nan), 4);
    f.close();
    try {
        (void)readVolume(path);
        FAIL() << "a NaN sform was accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("srow"), std::string::npos) << e.what();
    }
}

// Regression (fuzz_dicom): GDCM trusts declared element lengths (a 1.8 KB file made it allocate
// 3 GB). A length beyond the end of the file is now refused before GDCM reads the file.
TEST(VolumeIO, DicomElementLongerThanTheFileIsAnError)
{
    namespace fs = std::filesystem;
    const std::string real = test::sharedData("ct-dicom-j2k");
    if (real.empty()) GTEST_SKIP();
    const fs::path dir = test::outputPath("huge-item-dicom");
    fs::create_directories(dir);
    const fs::path src = fs::directory_iterator(real)->path();
    std::ifstream in(src, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t pixelData = bytes.rfind(std::string("\xe0\x7f\x10\x00", 4));
    ASSERT_NE(pixelData, std::string::npos);
    const std::string item("\xfe\xff\x00\xe0", 4);
    const std::size_t offsetTable = bytes.find(item, pixelData);
    const std::size_t fragment = bytes.find(item, offsetTable + 4);
    ASSERT_NE(fragment, std::string::npos);
    const std::uint32_t huge = 0x7fffffff;
    std::memcpy(&bytes[fragment + 4], &huge, 4);
    std::ofstream(dir / "slice.dcm", std::ios::binary) << bytes;
    try {
        (void)readVolume(dir.string());
        FAIL() << "an item longer than its file was accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("declares 2147483647 bytes"), std::string::npos) << e.what();
    }
}

// Regression (fuzz_meta_nrrd): a MetaImage header without an element type made ITK throw through a
// noexcept path (std::terminate) when asked for the data size.
TEST(VolumeIO, MetaImageWithoutElementTypeIsAnErrorNotATerminate)
{
    const std::string path = test::outputPath("no-element-type.mha");
    std::ofstream(path, std::ios::binary) << "ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\n"
                                             "ElementSpacing = 1 1 1\nElementDataFile = LOCAL\n"
                                          << std::string(128, '\0');
    try {
        (void)readVolume(path);
        FAIL() << "a header without ElementType was accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("no-element-type.mha"), std::string::npos) << e.what();
    }
}
