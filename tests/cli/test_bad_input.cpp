// Bad inputs through the CLI: each gives one line naming the file and the cause, a non-zero exit,
// no output file (nor temporary file) and no crash.
#include "CliTestUtil.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <limits>

namespace fs = std::filesystem;
using namespace vdbslab::test;

namespace {

struct Case
{
    std::string name;
    std::string input;   // what convert reads
    std::string mention; // must appear in the message
    int exitCode;
};

/// Runs `vdbslab -q convert INPUT OUT` and checks the contract for bad input.
void expectCleanFailure(const std::string& input, const std::string& mention, int exitCode,
                        const std::string& extraArgs = "", std::string output = "")
{
    if (output.empty()) output = outputPath("out.vdb");
    const CommandResult r = runCli("-q convert " + quote(input) + " " + quote(output) + " " + extraArgs);
    EXPECT_EQ(r.exitCode, exitCode) << r.output;
    EXPECT_EQ(countLines(r.output), 1) << r.output;
    EXPECT_NE(r.output.find(mention), std::string::npos)
        << "message should name " << mention << ": " << r.output;
    EXPECT_FALSE(fs::is_regular_file(output)) << "partial output left: " << output;
    const fs::path dir = fs::path(output).parent_path();
    if (fs::is_directory(dir)) {
        EXPECT_EQ(countFilesContaining(dir.string(), ".tmp"), 0) << "temporary file left";
    }
}

std::string mhaHeader(const std::string& dims, const std::string& spacing,
                      const std::string& type = "MET_SHORT")
{
    return "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\nDimSize = " +
           dims + "\nElementSpacing = " + spacing + "\nElementType = " + type + "\n";
}

std::string copyDicomSeries(const std::string& name)
{
    const std::string src = sharedData("ct-dicom-j2k");
    const std::string dst = outputPath(name);
    fs::create_directories(dst);
    for (const auto& e : fs::directory_iterator(src))
        fs::copy_file(e.path(), dst + "/" + e.path().filename().string());
    return dst;
}

std::vector<std::string> sortedFiles(const std::string& dir)
{
    std::vector<std::string> f;
    for (const auto& e : fs::directory_iterator(dir)) f.push_back(e.path().string());
    std::sort(f.begin(), f.end());
    return f;
}

} // namespace

TEST(BadInput, MissingPath)
{
    expectCleanFailure(outputPath("does-not-exist.nii.gz"), "does-not-exist.nii.gz", 3);
}

TEST(BadInput, EmptyFolder)
{
    const std::string d = outputPath("empty");
    fs::create_directories(d);
    expectCleanFailure(d, "empty", 3);
}

TEST(BadInput, FolderWithoutDicom)
{
    const std::string d = outputPath("nodicom");
    fs::create_directories(d);
    writeBytes(d + "/readme.txt", "not a DICOM file\n");
    writeBytes(d + "/image.png", std::string("\x89PNG\r\n\x1a\n", 8) + std::string(200, 'x'));
    expectCleanFailure(d, "no DICOM images", 3);
}

TEST(BadInput, UnsupportedExtension)
{
    const std::string f = outputPath("volume.xyz");
    writeBytes(f, "hello");
    expectCleanFailure(f, "unsupported file type", 3);
}

TEST(BadInput, WrongMagicNifti)
{
    const std::string f = outputPath("garbage.nii");
    writeBytes(f, std::string(600, '\x42'));
    expectCleanFailure(f, "garbage.nii", 3);
}

TEST(BadInput, TruncatedNiftiGz)
{
    const std::string src = sharedData("colon-gca60/colon-gca60.nii.gz");
    if (src.empty()) GTEST_SKIP();
    const std::string f = outputPath("truncated.nii.gz");
    const std::string bytes = readBytes(src);
    writeBytes(f, bytes.substr(0, bytes.size() / 3));
    expectCleanFailure(f, "truncated.nii.gz", 3);
}

TEST(BadInput, HeaderClaimsOver2e31Voxels)
{
    const std::string f = outputPath("huge.mha");
    writeMha(f, mhaHeader("2048 2048 1024", "1 1 1"), std::string(64, '\0'));
    expectCleanFailure(f, "huge.mha", 3);
}

TEST(BadInput, OverMemoryBudget)
{
    const std::string f = outputPath("budget.mha");
    writeMha(f, mhaHeader("256 256 256", "1 1 1"), std::string(64, '\0'));
    expectCleanFailure(f, "memory budget", 5, "--memory-budget 0.01");
}

TEST(BadInput, ZeroSpacing)
{
    const std::string f = outputPath("zero-spacing.mha");
    writeMha(f, mhaHeader("4 4 4", "1 0 1"), std::string(128, '\0'));
    expectCleanFailure(f, "zero-spacing.mha", 3);
}

TEST(BadInput, NegativeSpacing)
{
    const std::string f = outputPath("negative-spacing.mha");
    writeMha(f, mhaHeader("4 4 4", "1 -2 1"), std::string(128, '\0'));
    expectCleanFailure(f, "negative-spacing.mha", 3);
}

TEST(BadInput, NaNSpacing)
{
    const std::string f = outputPath("nan-spacing.mha");
    writeMha(f, mhaHeader("4 4 4", "1 nan 1"), std::string(128, '\0'));
    expectCleanFailure(f, "nan-spacing.mha", 3);
}

TEST(BadInput, NaNVoxels)
{
    const std::string f = outputPath("nan-voxels.mha");
    std::string data(4 * 64, '\0');
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::memcpy(&data[4 * 10], &nan, 4);
    writeMha(f, mhaHeader("4 4 4", "1 1 1", "MET_FLOAT"), data);
    expectCleanFailure(f, "NaN", 3);
}

TEST(BadInput, TruncatedVoxelData)
{
    const std::string f = outputPath("short-data.mha");
    writeMha(f, mhaHeader("32 32 32", "1 1 1"), std::string(1000, '\0'));
    expectCleanFailure(f, "short-data.mha", 3);
}

TEST(BadInput, EmptyLumenAfterSegmentation)
{
    const std::string f = outputPath("no-lumen.mha");
    std::string data;
    for (int i = 0; i < 32 * 32 * 32; ++i) {
        const std::int16_t v = 40;
        data.append(reinterpret_cast<const char*>(&v), 2);
    }
    writeMha(f, mhaHeader("32 32 32", "1 1 1"), data);
    expectCleanFailure(f, "no colon lumen", 6);
}

TEST(BadInput, NonUniformSliceGaps)
{
    if (sharedData("ct-dicom-j2k").empty()) GTEST_SKIP();
    const std::string d = copyDicomSeries("gap");
    // File names do not tell the slice order: take slices out one at a time (out of the folder)
    // until one leaves a double gap (any slice but the first or last by position does).
    const std::string aside = outputPath("aside.dcm");
    bool found = false;
    for (const std::string& f : sortedFiles(d)) {
        fs::rename(f, aside);
        const CommandResult r = runCli("-q convert " + quote(d) + " " + quote(outputPath("x.vdb")));
        if (r.output.find("non-uniform slice spacing") != std::string::npos) {
            found = true;
            break;
        }
        fs::rename(aside, f);
    }
    ASSERT_TRUE(found);
    expectCleanFailure(d, "non-uniform slice spacing", 3);
}

/// Gives the DICOM file `f` the SeriesInstanceUID (0020,000E) `uid` (even length, as DICOM requires).
/// The shared series leaves the element empty; explicit VR little endian: tag, "UI", length, value.
void setSeriesUid(const std::string& f, const std::string& uid)
{
    ASSERT_EQ(uid.size() % 2, 0u);
    std::string bytes = readBytes(f);
    const std::size_t at = bytes.find(std::string("\x20\x00\x0e\x00", 4));
    ASSERT_NE(at, std::string::npos);
    ASSERT_EQ(bytes.compare(at + 4, 2, "UI"), 0);
    const std::size_t lenAt = at + 6;
    const unsigned len = std::uint8_t(bytes[lenAt]) | (std::uint8_t(bytes[lenAt + 1]) << 8);
    bytes.replace(lenAt + 2, len, uid);
    bytes[lenAt] = char(uid.size());
    bytes[lenAt + 1] = 0;
    writeBytes(f, bytes);
}

/// Renumbers the file's ImagePositionPatient, ImageOrientationPatient and PixelSpacing to unused
/// neighbours (the order of tags kept): a DICOM file with no place in space, like a dose report.
void dropGeometry(const std::string& f)
{
    std::string bytes = readBytes(f);
    auto tag = [](unsigned group, unsigned element) { // little endian, NULs and all
        return std::string{char(group & 0xff), char(group >> 8), char(element & 0xff), char(element >> 8)};
    };
    for (const auto& [group, element] :
         {std::pair<unsigned, unsigned>{0x20, 0x32}, {0x20, 0x37}, {0x28, 0x30}}) {
        const std::size_t at = bytes.find(tag(group, element) + "DS"); // the element, not a value's bytes
        ASSERT_NE(at, std::string::npos);
        bytes.replace(at, 4, tag(group, element + 1));
    }
    writeBytes(f, bytes);
}

TEST(BadInput, StudyFolderOfTwoSeries)
{
    // A study folder: the series twice under two SeriesInstanceUIDs (a colonography's supine and
    // prone scans), and a file of the first with no place in space (a dose report, say).
    if (sharedData("ct-dicom-j2k").empty()) GTEST_SKIP();
    const std::string supine = "1.2.826.0.1.3680043.8.498.91", prone = "1.2.826.0.1.3680043.8.498.92";
    const std::string d = copyDicomSeries("study");
    for (const std::string& f : sortedFiles(d)) {
        const std::string copy = f + ".prone";
        fs::copy_file(f, copy);
        setSeriesUid(f, supine);
        setSeriesUid(copy, prone);
    }
    const std::string report = d + "/report.dcm";
    fs::copy_file(sortedFiles(d)[0], report);
    dropGeometry(report);

    // Without --series: one line that lists both (UID, slices, size, description), and how to choose.
    const std::string listed = "folder holds 2 series: " + supine +
                               " (20 slices, 512x512, \"CT Body 3.0\"); " + prone +
                               " (20 slices, 512x512, \"CT Body 3.0\"); choose one with --series UID";
    expectCleanFailure(d, listed, 3);
    expectCleanFailure(d, "is the start of 2 SeriesInstanceUIDs", 3, "--series 1.2.826.0.1.3680043.8.498.9");
    expectCleanFailure(d, "no series whose SeriesInstanceUID starts with 1.3", 3, "--series 1.3");

    // Each series by its UID or a unique start of it; the report is no slice of either.
    for (const std::string& series : {supine, std::string("1.2.826.0.1.3680043.8.498.92")}) {
        const std::string out = outputPath("study.vdb");
        const CommandResult r = runCli("-q convert " + quote(d) + " " + quote(out) + " --series " + series);
        ASSERT_EQ(r.exitCode, 0) << r.output;
        const CommandResult info = runCli("info " + quote(out) + " --json");
        EXPECT_NE(info.output.find("512,\n    512,\n    20\n"), std::string::npos) << info.output;
        EXPECT_NE(info.output.find("\"dicom_series\": \"" + series), std::string::npos)
            << "the parameters record the series: " << info.output;
    }
}

TEST(BadInput, CorruptJpeg2000Frame)
{
    if (sharedData("ct-dicom-j2k").empty()) GTEST_SKIP();
    const std::string d = copyDicomSeries("corrupt");
    const std::string f = sortedFiles(d)[5];
    std::string bytes = readBytes(f);
    const std::size_t soc = bytes.find(std::string("\xff\x4f\xff\x51", 4)); // J2K SOC + SIZ markers
    ASSERT_NE(soc, std::string::npos);
    for (std::size_t i = soc; i < std::min(bytes.size(), soc + 64); ++i) bytes[i] = '\x13';
    writeBytes(f, bytes);
    expectCleanFailure(d, fs::path(f).filename().string(), 3);
}

TEST(BadInput, TruncatedDicomFile)
{
    if (sharedData("ct-dicom-j2k").empty()) GTEST_SKIP();
    const std::string d = copyDicomSeries("truncdcm");
    const std::string f = sortedFiles(d)[7];
    fs::resize_file(f, fs::file_size(f) * 6 / 10);
    expectCleanFailure(d, fs::path(f).filename().string(), 3);
}

TEST(BadInput, OutputPathIsADirectory)
{
    const std::string src = sharedData("colon-gca60/colon-gca60.nii.gz");
    if (src.empty()) GTEST_SKIP();
    const std::string dir = outputPath("outdir");
    fs::create_directories(dir);
    const CommandResult r = runCli("-q convert " + quote(src) + " " + quote(dir));
    EXPECT_EQ(r.exitCode, 4) << r.output;
    EXPECT_EQ(countLines(r.output), 1) << r.output;
    EXPECT_NE(r.output.find("is a directory"), std::string::npos) << r.output;
}

TEST(BadInput, UnwritableOutput)
{
    const std::string src = sharedData("colon-gca60/colon-gca60.nii.gz");
    if (src.empty()) GTEST_SKIP();
    for (const std::string& out :
         {std::string("/proc/vdbslab-test.vdb"), outputPath("no/such/folder/a.vdb")}) {
        const CommandResult r = runCli("-q convert " + quote(src) + " " + quote(out));
        EXPECT_EQ(r.exitCode, 4) << r.output;
        EXPECT_EQ(countLines(r.output), 1) << r.output;
        EXPECT_NE(r.output.find(out), std::string::npos) << r.output;
        EXPECT_FALSE(fs::exists(out));
    }
}

TEST(BadInput, InfoOnNonAssetAndTruncatedAsset)
{
    const std::string f = outputPath("notvdb.vdb");
    writeBytes(f, std::string(1000, 'z'));
    CommandResult r = runCli("-q info " + quote(f));
    EXPECT_EQ(r.exitCode, 3) << r.output;
    EXPECT_EQ(countLines(r.output), 1) << r.output;
    EXPECT_NE(r.output.find("notvdb.vdb"), std::string::npos);
}

TEST(BadInput, PhantomInvalidDims)
{
    const std::string out = outputPath("p.nii.gz");
    // Not whole numbers of voxels, or beyond int (read as -2147483648 before): usage errors.
    for (const std::string dims : {"0,5,5", "99999999999999999999,16,16", "16.5,16,16", "16,16"}) {
        const CommandResult r = runCli("-q phantom " + quote(out) + " --dims " + dims);
        EXPECT_EQ(r.exitCode, 2) << dims << ": " << r.output;
        EXPECT_EQ(r.output.rfind("--dims", 0), 0u) << r.output;
        EXPECT_FALSE(fs::exists(out));
    }
    // Whole but too small for the phantom: the library's bad-input error, one line.
    const CommandResult r = runCli("-q phantom " + quote(out) + " --dims 8,16,16");
    EXPECT_EQ(r.exitCode, 3) << r.output;
    EXPECT_EQ(countLines(r.output), 1) << r.output;
    EXPECT_FALSE(fs::exists(out));
    const CommandResult seed =
        runCli("-q convert " + quote(out) + " " + quote(outputPath("s.vdb")) + " --seed 1,2");
    EXPECT_EQ(seed.exitCode, 2) << seed.output;
    EXPECT_EQ(seed.output.rfind("--seed", 0), 0u) << seed.output;
}

TEST(BadInput, PhantomAndBenchPhantomOverTheMemoryBudget)
{
    // Refused before anything is allocated: one line, exit 5, no file and no folder.
    const std::string out = outputPath("huge.nii.gz");
    const CommandResult r = runCli("-q phantom " + quote(out) + " --size 1200 --memory-budget 1");
    EXPECT_EQ(r.exitCode, 5) << r.output;
    EXPECT_EQ(countLines(r.output), 1) << r.output;
    EXPECT_NE(r.output.find("memory budget"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(out));
    EXPECT_FALSE(fs::exists(outputPath("huge.truth.json")));
    const std::string dir = outputPath("huge-bench");
    const CommandResult b = runCli("-q bench --phantom 1024 -o " + quote(dir) + " --frames 2");
    EXPECT_EQ(b.exitCode, 5) << b.output; // 1024^3 at 10 bytes a voxel: over the default 8 GiB
    EXPECT_EQ(countLines(b.output), 1) << b.output;
    EXPECT_FALSE(fs::exists(dir));
    // The budget bounds the frames too, with or without --phantom: rows that do not fit side by
    // side run in passes, but even one row at a time the reference's frames and the default
    // sweep's largest row (exact layers) hold 232 bytes a pixel, 58 GiB at 16384^2. Checked
    // before the input is read.
    for (const std::string& args :
         {std::string("x.vdb --res 16384x16384"), std::string("x.vdb --res 512x512 --memory-budget 0.2"),
          std::string("--phantom 64 --res 16384x16384")}) {
        const CommandResult f = runCli("-q bench " + args + " -o " + quote(dir) + " --frames 2");
        EXPECT_EQ(f.exitCode, 5) << args << ": " << f.output;
        EXPECT_EQ(countLines(f.output), 1) << f.output;
        EXPECT_NE(f.output.find("for its frames, one row at a time"), std::string::npos) << f.output;
        EXPECT_FALSE(fs::exists(dir));
    }
}

TEST(BadInput, FramesOverTheMemoryBudget)
{
    // The largest --res (16384^2) needs about 10.5 GiB on the reference renderer, 17 on the slab
    // renderer: over the default 8 GiB, refused before a frame is allocated: one line, exit 5,
    // no image, no frames folder. Exact layers add a frame (10500^2: 7.2 GiB without, 9.1 with).
    // --memory-budget moves the bound both ways.
    const std::string nii = outputPath("budget-phantom.nii.gz"), vdb = outputPath("budget-phantom.vdb");
    ASSERT_EQ(runCli("-q phantom " + quote(nii) + " --size 48").exitCode, 0);
    ASSERT_EQ(runCli("-q convert " + quote(nii) + " " + quote(vdb)).exitCode, 0);
    ASSERT_EQ(runCli("-q centerline " + quote(vdb) + " --store").exitCode, 0);
    const std::string png = outputPath("budget.png"), dir = outputPath("budget-frames");
    for (const std::string& args :
         {"render " + quote(vdb) + " -o " + quote(png) + " --res 16384x16384",
          "render " + quote(vdb) + " -o " + quote(png) + " --res 12000x12000 --renderer slab",
          "render " + quote(vdb) + " -o " + quote(png) +
              " --res 10500x10500 --renderer slab --exact-layers 1",
          "render " + quote(vdb) + " -o " + quote(png) + " --res 64x64 --memory-budget 0.01",
          "flythrough " + quote(vdb) + " -o " + quote(dir) + " --res 16384x16384 --frames 2"}) {
        const CommandResult r = runCli("-q " + args);
        EXPECT_EQ(r.exitCode, 5) << args << ": " << r.output;
        EXPECT_EQ(countLines(r.output), 1) << r.output;
        EXPECT_NE(r.output.find("memory budget"), std::string::npos) << r.output;
        EXPECT_FALSE(fs::exists(png));
        EXPECT_FALSE(fs::exists(dir));
    }
    const CommandResult ok =
        runCli("-q render " + quote(vdb) + " -o " + quote(png) + " --res 64x64 --memory-budget 1");
    EXPECT_EQ(ok.exitCode, 0) << ok.output;
    EXPECT_TRUE(fs::exists(png));
}

TEST(BadInput, OptionsThatMeanNothingAlone)
{
    // --fluid without --cleanse, --seed-mm without --seed: usage errors, not options ignored.
    const std::string out = outputPath("alone.vdb");
    for (const std::string& args : {std::string("--fluid 300"), std::string("--seed-mm")}) {
        const CommandResult r =
            runCli("-q convert " + quote(outputPath("alone.nii.gz")) + " " + quote(out) + " " + args);
        EXPECT_EQ(r.exitCode, 2) << args << ": " << r.output;
        EXPECT_EQ(r.output.rfind(args.substr(0, args.find(' ')), 0), 0u) << r.output;
        EXPECT_FALSE(fs::exists(out));
    }
}

TEST(BadInput, CameraFlagsThatGiveNoDirection)
{
    // Coinciding points or a zero up vector name no view: a usage error, not a silent default
    // (nor an internal error from the camera).
    const std::string nii = outputPath("dir-phantom.nii.gz"), vdb = outputPath("dir-phantom.vdb");
    ASSERT_EQ(runCli("-q phantom " + quote(nii) + " --size 48").exitCode, 0);
    ASSERT_EQ(runCli("-q convert " + quote(nii) + " " + quote(vdb)).exitCode, 0);
    const std::string png = outputPath("dir.png"), dir = outputPath("dir-frames");
    struct Bad
    {
        std::string args, mention;
    };
    for (const Bad& b :
         {Bad{"render " + quote(vdb) + " -o " + quote(png) + " --eye 1,2,3 --lookat 1,2,3",
              "--eye and --lookat"},
          Bad{"render " + quote(vdb) + " -o " + quote(png) + " --eye 1,2,3 --lookat 9,2,3 --up 0,0,0",
              "--up"},
          Bad{"flythrough " + quote(vdb) + " -o " + quote(dir) + " --from 1,2,3 --to 1,2,3",
              "--from and --to"},
          Bad{"flythrough " + quote(vdb) + " -o " + quote(dir) + " --from 1,2,3 --to 9,2,3 --up 0,0,0",
              "--up"},
          // An explicit up along the view: replacing it would roll the image unasked.
          Bad{"render " + quote(vdb) + " -o " + quote(png) + " --eye 1,2,3 --lookat 9,2,3 --up -1,0,0.01",
              "--up"}}) {
        const CommandResult r = runCli("-q " + b.args + " --res 16x16");
        EXPECT_EQ(r.exitCode, 2) << b.args << ": " << r.output;
        // A usage error: the message, then CLI11's "Run with --help" line, as for every flag.
        EXPECT_EQ(countLines(r.output), 2) << r.output;
        EXPECT_EQ(r.output.rfind(b.mention, 0), 0u) << "the first line names the flags: " << r.output;
        EXPECT_FALSE(fs::exists(png));
        EXPECT_FALSE(fs::exists(dir)) << "no output folder for a refused command";
    }
    // Points far out are not "the same point" (their difference overflowed to inf, inf > inf was
    // false); the default up along the view is an axial view, replaced without a word.
    const CommandResult far = runCli("-q render " + quote(vdb) + " -o " + quote(png) +
                                     " --eye 1e300,0,0 --lookat 0,0,0 --res 16x16");
    EXPECT_EQ(far.exitCode, 0) << far.output;
    fs::remove(png);
    const CommandResult axial =
        runCli("-q render " + quote(vdb) + " -o " + quote(png) + " --eye 0,0,300 --lookat 0,0,0 --res 16x16");
    EXPECT_EQ(axial.exitCode, 0) << axial.output;
    fs::remove(png);
    // A fixed --up along a straight path's view: the frames are made, and a note says where the
    // axis stood in for it.
    const CommandResult along = runCli("flythrough " + quote(vdb) + " -o " + quote(dir) +
                                       " --from 0,0,-20 --to 0,0,20 --up 0,0,1 --frames 2 --res 16x16");
    EXPECT_EQ(along.exitCode, 0) << along.output;
    EXPECT_NE(
        along.output.find("--up is parallel to the view direction (within 2.6 degrees) at 2 of 2 frames"),
        std::string::npos)
        << along.output;
    fs::remove_all(dir);
    // A valid --up along the stored path replaces the path's own frame.
    ASSERT_EQ(runCli("-q centerline " + quote(vdb) + " --store").exitCode, 0);
    const CommandResult ok =
        runCli("-q flythrough " + quote(vdb) + " -o " + quote(dir) + " --frames 2 --res 16x16 --up 0,0,1");
    EXPECT_EQ(ok.exitCode, 0) << ok.output;
    EXPECT_TRUE(fs::exists(dir + "/frame_0001.png"));
}

TEST(BadInput, FailedBenchAndFlythroughLeaveNoFolder)
{
    const std::string notVdb = outputPath("folderless.vdb");
    writeBytes(notVdb, std::string(1000, 'z'));
    for (const std::string cmd : {"bench", "flythrough"}) {
        const std::string dir = outputPath(cmd + "-out/nested");
        const CommandResult r =
            runCli("-q " + cmd + " " + quote(notVdb) + " -o " + quote(dir) + " --frames 2");
        EXPECT_EQ(r.exitCode, 3) << r.output;
        EXPECT_EQ(countLines(r.output), 1) << r.output;
        EXPECT_NE(r.output.find("folderless.vdb"), std::string::npos) << r.output;
        EXPECT_FALSE(fs::exists(outputPath(cmd + "-out")))
            << cmd << " made its folder before reading the input";
    }
    // An output folder that cannot be made fails before any work (no phantom is built first).
    const CommandResult r = runCli("-q bench --phantom 512 --frames 2 -o /proc/vdbslab-bench-out");
    EXPECT_EQ(r.exitCode, 4) << r.output;
    EXPECT_EQ(countLines(r.output), 1) << r.output;
    EXPECT_NE(r.output.find("/proc/vdbslab-bench-out"), std::string::npos) << r.output;
    const std::string file = outputPath("a-file");
    writeBytes(file, "x");
    const CommandResult f = runCli("-q bench " + quote(notVdb) + " -o " + quote(file));
    EXPECT_EQ(f.exitCode, 4) << f.output;
    EXPECT_NE(f.output.find("not a folder"), std::string::npos) << f.output;
}

TEST(BadInput, NonFiniteNumbersAndUnknownImageTypes)
{
    const std::string nii = outputPath("num-phantom.nii.gz"), vdb = outputPath("num-phantom.vdb");
    ASSERT_EQ(runCli("-q phantom " + quote(nii) + " --size 48").exitCode, 0);
    ASSERT_EQ(runCli("-q convert " + quote(nii) + " " + quote(vdb)).exitCode, 0);
    const std::string png = outputPath("num.png");
    // NaN passes a plain range check (every comparison with it is false): each is a usage error
    // naming the option, not an internal error from the library.
    for (const std::string& args :
         {"render " + quote(vdb) + " -o " + quote(png) + " --fov nan",
          "render " + quote(vdb) + " -o " + quote(png) + " --near inf",
          "render " + quote(vdb) + " -o " + quote(png) + " --renderer slab --hole-fill nan",
          "convert " + quote(nii) + " " + quote(outputPath("num2.vdb")) + " --air nan",
          "centerline " + quote(vdb) + " --step 0"}) {
        const CommandResult r = runCli("-q " + args);
        EXPECT_EQ(r.exitCode, 2) << args << ": " << r.output;
        EXPECT_EQ(countLines(r.output), 2) << r.output;
        EXPECT_EQ(r.output.rfind("--", 0), 0u) << "names the option: " << r.output;
        EXPECT_LT(r.output.size(), 200u) << "bounds printed compactly: " << r.output;
    }
    EXPECT_FALSE(fs::exists(png));
    EXPECT_FALSE(fs::exists(outputPath("num2.vdb")));
    // An image name without a format: refused before any work, naming the file, nothing written.
    for (const std::string& out : {outputPath("frame.unknownext"), outputPath("frame-without-extension")}) {
        for (const std::string& args : {"render " + quote(vdb) + " -o " + quote(out) + " --res 16x16",
                                        "slabs " + quote(vdb) + " --png " + quote(out)}) {
            const CommandResult r = runCli("-q " + args);
            EXPECT_EQ(r.exitCode, 4) << args << ": " << r.output;
            EXPECT_EQ(countLines(r.output), 1) << r.output;
            EXPECT_NE(r.output.find(out), std::string::npos) << r.output;
            EXPECT_EQ(r.output.find(".tmp"), std::string::npos)
                << "names the file, not a temporary: " << r.output;
            EXPECT_FALSE(fs::exists(out));
        }
    }
    EXPECT_EQ(countFilesContaining(fs::path(png).parent_path().string(), ".tmp"), 0);
}

TEST(BadInput, TransferFunctionFiles)
{
    // --preset takes a preset or a .json file of control points: ctc's own points as a file give
    // ctc's image, and a bad file is one line naming it (exit 3), an unknown name a usage error.
    const std::string nii = outputPath("tf-phantom.nii.gz"), vdb = outputPath("tf-phantom.vdb");
    ASSERT_EQ(runCli("-q phantom " + quote(nii) + " --size 48").exitCode, 0);
    ASSERT_EQ(runCli("-q convert " + quote(nii) + " " + quote(vdb)).exitCode, 0);
    const std::string ctcJson = outputPath("ctc.json");
    writeBytes(ctcJson, R"({"name": "ctc", "points": [[-1024, 0, 0, 0, 0], [-700, 0.9, 0.55, 0.45, 0],
        [-550, 0.9, 0.6, 0.5, 0.6], [-400, 0.88, 0.62, 0.52, 0.95], [100, 0.85, 0.6, 0.5, 1],
        [400, 0.95, 0.92, 0.85, 1]]})");
    const std::string a = outputPath("preset.png"), b = outputPath("file.png");
    ASSERT_EQ(runCli("-q render " + quote(vdb) + " -o " + quote(a) + " --res 24x24 --preset ctc").exitCode,
              0);
    const CommandResult fromFile =
        runCli("-q render " + quote(vdb) + " -o " + quote(b) + " --res 24x24 --preset " + quote(ctcJson));
    ASSERT_EQ(fromFile.exitCode, 0) << fromFile.output;
    EXPECT_EQ(readBytes(a), readBytes(b)) << "ctc's points from a file render ctc's image";

    const std::string bad = outputPath("bad.json"), out = outputPath("never.png");
    writeBytes(bad, R"({"points": [[0, 1, 1, 1, 7]]})");
    const CommandResult r =
        runCli("-q render " + quote(vdb) + " -o " + quote(out) + " --preset " + quote(bad));
    EXPECT_EQ(r.exitCode, 3) << r.output;
    EXPECT_EQ(countLines(r.output), 1) << r.output;
    EXPECT_NE(r.output.find(bad), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(out));
    const CommandResult unknown = runCli("-q render " + quote(vdb) + " -o " + quote(out) + " --preset bone");
    EXPECT_EQ(unknown.exitCode, 2) << unknown.output;
    EXPECT_NE(unknown.output.find("neither a preset"), std::string::npos) << unknown.output;
}
