// Readers on corrupt files: each shape that a fuzz target found to crash, abort or hang a
// third-party reader (docs/reliability.md), made by hand from a valid file, must give one
// InputError that names the file and the cause. The DICOM cases edit one slice of the shared real
// series (TotalSegmentator test data, Apache-2.0).
#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/util/Error.h>

#include "TestSupport.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>

using namespace vdbslab;
namespace fs = std::filesystem;

namespace {

std::string readBytes(const fs::path& p)
{
    std::ifstream in(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// Writes a folder holding one slice of the real series after `edit`, reads it and returns the
/// error message; "" when no InputError came (the test then fails on its expectation).
std::string readEditedSlice(const std::string& name, const std::function<void(std::string&)>& edit)
{
    const std::string real = test::sharedData("ct-dicom-j2k");
    if (real.empty()) return "skip";
    const fs::path dir = test::outputPath(name);
    fs::remove_all(dir);
    fs::create_directories(dir);
    std::string bytes = readBytes(fs::directory_iterator(real)->path());
    edit(bytes);
    const fs::path slice = dir / "slice.dcm";
    std::ofstream(slice, std::ios::binary) << bytes;
    try {
        (void)readVolume(dir.string());
    } catch (const InputError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find(slice.string()), std::string::npos) << "the message does not name the file: " << m;
        return m;
    }
    return "";
}

/// Offset of the first data-set element: after the preamble, "DICM" and the meta group, whose
/// length (0002,0000) UL is the first element.
std::size_t dataSetStart(const std::string& b)
{
    std::uint32_t groupLength;
    std::memcpy(&groupLength, b.data() + 140, 4);
    return 144 + groupLength;
}

#define SKIP_WITHOUT_SHARED_DATA(m)                                                                          \
    if ((m) == "skip") GTEST_SKIP() << "../shared/data/ct-dicom-j2k not found"

} // namespace

// fuzz_dicom: GDCM asserts (aborts) when the file meta group runs into the end of the file.
TEST(VolumeIOCorrupt, DicomEndingAfterItsFileMetaGroup)
{
    const std::string m =
        readEditedSlice("dicom-meta-only", [](std::string& b) { b.resize(dataSetStart(b)); });
    SKIP_WITHOUT_SHARED_DATA(m);
    EXPECT_NE(m.find("ends inside its file meta information"), std::string::npos) << m;
}

// fuzz_dicom: a sequence (or an undefined length) inside the meta group makes GDCM assert.
TEST(VolumeIOCorrupt, DicomSequenceInFileMetaGroup)
{
    const std::string m = readEditedSlice("dicom-meta-sq", [](std::string& b) {
        ASSERT_EQ(b.substr(148, 2), "OB"); // (0002,0001) FileMetaInformationVersion
        b.replace(148, 2, "SQ");
    });
    SKIP_WITHOUT_SHARED_DATA(m);
    EXPECT_NE(m.find("(0002,0001) of the file meta information is a sequence"), std::string::npos) << m;
}

TEST(VolumeIOCorrupt, DicomUndefinedLengthInFileMetaGroup)
{
    const std::string m = readEditedSlice("dicom-meta-undefined", [](std::string& b) {
        ASSERT_EQ(b.substr(148, 2), "OB");
        b.replace(152, 4, "\xff\xff\xff\xff");
    });
    SKIP_WITHOUT_SHARED_DATA(m);
    EXPECT_NE(m.find("undefined length"), std::string::npos) << m;
}

// fuzz_dicom: GDCM's explicit-VR element reader asserts on an element header cut short.
TEST(VolumeIOCorrupt, DicomElementHeaderCutByTheEndOfTheFile)
{
    const std::string m =
        readEditedSlice("dicom-cut-header", [](std::string& b) { b.append("\xe0\x7f\x11\x00\x4f", 5); });
    SKIP_WITHOUT_SHARED_DATA(m);
    EXPECT_NE(m.find("5 bytes of an incomplete element header"), std::string::npos) << m;
}

TEST(VolumeIOCorrupt, DicomElementWithoutAValidVr)
{
    const std::string m = readEditedSlice("dicom-bad-vr", [](std::string& b) {
        const std::size_t at = dataSetStart(b);
        b[at + 4] = 'Q';
        b[at + 5] = 'q';
    });
    SKIP_WITHOUT_SHARED_DATA(m);
    EXPECT_NE(m.find("has no valid VR ('Qq')"), std::string::npos) << m;
}

// fuzz_dicom: GDCM asserts (inputStream.good()) on a damaged deflate stream; CT is never deflated.
TEST(VolumeIOCorrupt, DicomDeflatedTransferSyntaxIsRefused)
{
    const std::string m = readEditedSlice("dicom-deflate", [](std::string& b) {
        const std::size_t at = b.find("1.2.840.10008.1.2.4.90"); // JPEG 2000 lossless, 22 characters
        ASSERT_NE(at, std::string::npos);
        b.replace(at, 22, "1.2.840.10008.1.2.1.99");
    });
    SKIP_WITHOUT_SHARED_DATA(m);
    EXPECT_NE(m.find("deflated transfer syntax"), std::string::npos) << m;
}

// The same walk must accept every slice of the real series unchanged.
TEST(VolumeIOCorrupt, DicomStructureCheckAcceptsTheRealSeries)
{
    const std::string real = test::sharedData("ct-dicom-j2k");
    if (real.empty()) GTEST_SKIP();
    EXPECT_EQ(readVolume(real).dims.z(), 20);
}

// ---- MetaImage: our own reader (io/MetaImageReader.h) replaced ITK's MetaIO, whose memory errors
// on malformed headers fuzz_meta_nrrd found. These pin what it accepts and how it refuses.

namespace {

std::string writeMha(const std::string& name, const std::string& header, const std::string& data = {},
                     const fs::path& dir = {})
{
    const std::string path = dir.empty() ? test::outputPath(name) : (dir / name).string();
    std::ofstream(path, std::ios::binary) << header << data;
    return path;
}

std::string readError(const std::string& path)
{
    try {
        (void)readVolume(path);
    } catch (const InputError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find(fs::path(path).filename().string()), std::string::npos) << m;
        return m;
    }
    return "(accepted)";
}

const char* kHead2x2x2 = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementSpacing = 0.5 0.5 2\n";

} // namespace

TEST(VolumeIOCorrupt, MetaImageVariantsMetaIoWrites)
{
    // Big-endian int16 in a detached file behind a 3-byte header, HeaderSize given.
    const fs::path dir = test::outputPath("mhd-variants");
    fs::create_directories(dir);
    const std::string raw = (dir / "msb.raw").string();
    {
        std::ofstream f(raw, std::ios::binary);
        f << "abc";
        for (int i = 0; i < 8; ++i) {
            const std::int16_t v = std::int16_t(-1000 + 300 * i);
            f.put(char((v >> 8) & 0xff)).put(char(v & 0xff));
        }
    }
    const CtVolume a =
        readVolume(writeMha("msb.mhd",
                            std::string(kHead2x2x2) + "ElementType = MET_SHORT\nBinaryData = True\n"
                                                      "BinaryDataByteOrderMSB = True\nHeaderSize = 3\n"
                                                      "ElementDataFile = msb.raw\n",
                            "", dir));
    for (int i = 0; i < 8; ++i) EXPECT_EQ(a.hu[i], float(-1000 + 300 * i)) << i;
    EXPECT_NEAR(a.spacing()[2], 2.0, 1e-12);
    // HeaderSize -1: the data are the file's last bytes.
    const CtVolume b =
        readVolume(writeMha("tail.mhd",
                            std::string(kHead2x2x2) + "ElementType = MET_SHORT\nBinaryData = True\n"
                                                      "ElementByteOrderMSB = True\nHeaderSize = -1\n"
                                                      "ElementDataFile = msb.raw\n",
                            "", dir));
    EXPECT_TRUE(a.hu == b.hu);
    // ASCII voxels (MetaIO's default when BinaryData is not given), LPS origin -> RAS.
    const CtVolume c =
        readVolume(writeMha("ascii.mha",
                            std::string(kHead2x2x2) + "Offset = 10 20 30\nElementType = MET_FLOAT\n"
                                                      "ElementDataFile = LOCAL\n",
                            "1 2 3 4\n5 6 7 -8.5\n"));
    EXPECT_EQ(c.hu[7], -8.5f);
    EXPECT_NEAR(c.indexToWorld(3, 0), -10.0, 1e-12);
    EXPECT_NEAR(c.indexToWorld(3, 2), 30.0, 1e-12);
    // NDims 2 is one slice.
    const CtVolume d = readVolume(writeMha("slice.mha",
                                           "NDims = 2\nDimSize = 2 1\nElementType = MET_UCHAR\n"
                                           "BinaryData = True\nElementDataFile = LOCAL\n",
                                           std::string("\x07\xff", 2)));
    EXPECT_EQ(d.dims, openvdb::Coord(2, 1, 1));
    EXPECT_EQ(d.hu[1], 255.0f);
}

TEST(VolumeIOCorrupt, MetaImageBadHeadersAreInputErrors)
{
    const std::string body = "ElementType = MET_SHORT\nBinaryData = True\nElementDataFile = LOCAL\n";
    const std::string data(16, '\0');
    struct Case
    {
        const char* name;
        std::string header, data, expect;
    };
    const Case cases[] = {
        {"no-datafile.mha", kHead2x2x2, "", "no ElementDataFile line"},
        {"no-equals.mha", std::string(kHead2x2x2) + "garbage line\n" + body, data,
         "line 5 is not 'Key = Value'"},
        {"twice.mha", std::string(kHead2x2x2) + "NDims = 3\n" + body, data, "NDims is given twice"},
        {"nan-spacing.mha", "NDims = 3\nDimSize = 2 2 2\nElementSpacing = 1 nan 1\n" + body, data,
         "ElementSpacing holds"},
        {"few-dims.mha", "NDims = 3\nDimSize = 2 2\n" + body, data,
         "DimSize holds 2 numbers where it needs 3"},
        {"no-ndims.mha", "DimSize = 2 2 2\n" + body, data, "no NDims line"},
        {"ndims-9.mha", "NDims = 9\nDimSize = 2 2 2\n" + body, data, "NDims is 9"},
        {"huge.mha", "NDims = 3\nDimSize = 1048576 1048576 1048576\n" + body, data, "over 2^31"},
        {"zero-dim.mha", "NDims = 3\nDimSize = 2 0 2\n" + body, data, "invalid image size"},
        {"zero-row.mha", std::string(kHead2x2x2) + "TransformMatrix = 1 0 0 0 0 0 0 0 1\n" + body, data,
         "TransformMatrix row 1 is zero"},
        {"bad-type.mha", std::string(kHead2x2x2) + "ElementType = MET_FOO\nElementDataFile = LOCAL\n", data,
         "unsupported voxel type"},
        {"rgb.mha", std::string(kHead2x2x2) + "ElementNumberOfChannels = 3\n" + body, data, "3 components"},
        {"short.mha", std::string(kHead2x2x2) + body, data.substr(0, 15), "truncated voxel data: 15 bytes"},
        {"list.mha", std::string(kHead2x2x2) + "ElementType = MET_SHORT\nElementDataFile = LIST\n", "a.raw\n",
         "per-slice data files"},
        {"missing.mhd", std::string(kHead2x2x2) + "ElementType = MET_SHORT\nElementDataFile = gone.raw\n", "",
         "gone.raw is missing"},
        {"bad-flag.mha", std::string(kHead2x2x2) + "CompressedData = maybe\n" + body, data,
         "CompressedData is 'maybe'"},
        {"not-zlib.mha", std::string(kHead2x2x2) + "CompressedData = True\n" + body, "not a zlib stream",
         "corrupt compressed voxel data"},
        {"ascii-short.mha", std::string(kHead2x2x2) + "ElementType = MET_SHORT\nElementDataFile = LOCAL\n",
         "1 2 3", "ends after 3 of 8 values"},
    };
    for (const Case& c : cases) {
        const std::string m = readError(writeMha(c.name, c.header, c.data));
        EXPECT_NE(m.find(c.expect), std::string::npos) << c.name << ": " << m;
    }
}

TEST(VolumeIOCorrupt, MetaImageTruncatedCompressedData)
{
    CtVolume v;
    v.dims = openvdb::Coord(16, 16, 16);
    v.hu.resize(v.voxelCount());
    for (std::size_t o = 0; o < v.hu.size(); ++o) v.hu[o] = float(int(o * 7919 % 3000) - 1000);
    const std::string path = test::outputPath("zlib-cut.mha");
    writeVolume(v, path); // ITK writes CompressedData = True
    std::string bytes = readBytes(path);
    ASSERT_NE(bytes.find("CompressedData = True"), std::string::npos);
    std::ofstream(path, std::ios::binary) << bytes.substr(0, bytes.size() - 100);
    EXPECT_NE(readError(path).find("compressed voxel data ends after"), std::string::npos);
}

// ---- NIfTI: fuzz_nifti found headers that niftilib reads through other paths than NIfTI-1/2
// (magic "n+5", wrong sizeof_hdr) carrying NaN orientations into ITK's SVD (a vnl abort or a
// hang), and denormal spacings that overflow once ITK divides by them in float.
TEST(VolumeIOCorrupt, NiftiWithoutItsMagicOrWithDenormalSpacing)
{
    CtVolume v;
    v.dims = openvdb::Coord(4, 4, 4);
    v.hu.assign(64, -1000.0f);
    const std::string good = test::outputPath("good.nii");
    writeVolume(v, good);
    const std::string bytes = readBytes(good);
    auto edited = [&](const char* name, const std::function<void(std::string&)>& edit) {
        std::string b = bytes;
        edit(b);
        const std::string path = test::outputPath(name);
        std::ofstream(path, std::ios::binary) << b;
        return readError(path);
    };
    EXPECT_NE(edited("magic5.nii", [](std::string& b) { b[346] = '5'; }).find("no NIfTI-1 magic"),
              std::string::npos);
    EXPECT_NE(edited("size2396.nii",
                     [](std::string& b) {
                         const std::int32_t size = 2396;
                         std::memcpy(&b[0], &size, 4);
                     })
                  .find("header size field"),
              std::string::npos);
    EXPECT_NE(edited("denormal.nii",
                     [](std::string& b) {
                         const float tiny = 1.4e-39f;
                         std::memcpy(&b[80], &tiny, 4); // pixdim[1]
                     })
                  .find("near-zero voxel spacing"),
              std::string::npos);
    EXPECT_NO_THROW((void)readVolume(good));
}

TEST(VolumeIOCorrupt, NrrdAsciiValuesDevicesAndNanSpacings)
{
    // teem's ascii decoder reads each value with fscanf("%s") into a fixed stack buffer: an
    // 1100-character value overwrote the stack (the process aborted, "stack smashing").
    const std::string header = "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nencoding: ascii\n";
    const fs::path good = test::outputPath("ascii-good.nrrd");
    std::ofstream(good, std::ios::binary) << header << "\n-1000 -900 0 10\n20 30 40 3071\n";
    const CtVolume v = readVolume(good.string());
    ASSERT_EQ(v.dims, openvdb::Coord(2, 2, 2));
    EXPECT_EQ(v.hu[0], -1000.0f);
    EXPECT_EQ(v.hu[7], 3071.0f);
    const fs::path longValue = test::outputPath("ascii-long.nrrd");
    std::ofstream(longValue, std::ios::binary) << header << "\n" << std::string(1100, '7') << "\n";
    const fs::path nuls = test::outputPath("ascii-nul.nrrd");
    std::ofstream(nuls, std::ios::binary) << header << "\n" << std::string(65536, '\0');
    // A detached header whose ascii data file holds binary bytes, and one naming a device.
    const fs::path raw = test::outputPath("binary.raw");
    std::ofstream(raw, std::ios::binary) << std::string(200, '\x01');
    const fs::path detached = test::outputPath("ascii-binary.nhdr");
    std::ofstream(detached, std::ios::binary) << header << "data file: binary.raw\n";
    const fs::path device = test::outputPath("device.nhdr");
    std::ofstream(device, std::ios::binary) << "NRRD0004\ntype: short\ndimension: 3\nsizes: 2048 2048 500\n"
                                               "encoding: raw\nendian: little\ndata file: /dev/zero\n";
    const fs::path nanSpacing = test::outputPath("nan-spacing.nrrd");
    std::ofstream(nanSpacing, std::ios::binary) << "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\n"
                                                   "spacings: nan 1 1\nencoding: ascii\n\n1 2 3 4 5 6 7 8\n";
    for (const fs::path& p : {longValue, nuls, detached, device, nanSpacing}) {
        try {
            readVolume(p.string());
            ADD_FAILURE() << p << " was read";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(p.filename().string()), std::string::npos) << e.what();
        }
    }
}
