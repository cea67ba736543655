// Paths that would lose data or never end: an output naming an input or another output, a
// device or a pipe as input or output, a report half written. Each is refused with one line that
// names the path, before any work, and leaves nothing behind.
#include "CliTestUtil.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/segment/Centerline.h>

#include <filesystem>
#include <sys/stat.h>

namespace fs = std::filesystem;
using namespace vdbslab::test;

namespace {

/// A phantom volume and its asset, made once for the tests of this file.
struct Scene
{
    std::string nii = outputPath("paths-phantom.nii.gz"), vdb = outputPath("paths-phantom.vdb");
    Scene()
    {
        if (!fs::exists(vdb)) {
            EXPECT_EQ(runCli("-q phantom " + quote(nii) + " --size 48").exitCode, 0);
            EXPECT_EQ(runCli("-q convert " + quote(nii) + " " + quote(vdb)).exitCode, 0);
        }
    }
};

void expectRefused(const std::string& args, int exitCode, const std::string& mention)
{
    const CommandResult r = runCli("-q " + args);
    EXPECT_EQ(r.exitCode, exitCode) << args << ": " << r.output;
    EXPECT_EQ(countLines(r.output), 1) << r.output;
    EXPECT_NE(r.output.find(mention), std::string::npos) << "names " << mention << ": " << r.output;
}

} // namespace

TEST(BadPaths, OutputsThatWouldOverwriteAnInputOrEachOther)
{
    const Scene s;
    const std::string niiBytes = readBytes(s.nii), vdbBytes = readBytes(s.vdb);
    // convert: an asset is a .vdb file (`convert scan.nii.gz scan.nii.gz` replaced the scan).
    expectRefused("convert " + quote(s.nii) + " " + quote(s.nii), 4, ".vdb");
    expectRefused("convert " + quote(s.nii) + " " + quote(outputPath("asset.png")), 4, "asset.png");
    const std::string link = outputPath("link-to-the-scan.vdb");
    fs::remove(link);
    fs::create_symlink(s.nii, link);
    expectRefused("convert " + quote(s.nii) + " " + quote(link), 4, "is also an input");
    expectRefused("centerline " + quote(s.vdb) + " --json " + quote(s.vdb), 4, "is also an input");
    const std::string truth = outputPath("paths-phantom.truth.json");
    expectRefused("centerline " + quote(s.vdb) + " --truth " + quote(truth) + " --json " + quote(truth), 4,
                  "is also an input");
    const std::string png = outputPath("twice.png");
    expectRefused("render " + quote(s.vdb) + " -o " + quote(png) + " --depth " + quote(png) + " --res 16x16",
                  4, "two outputs");
    const std::string q = outputPath("twice.nii.gz");
    expectRefused("phantom " + quote(q) + " --truth " + quote(q) + " --size 32", 4, "two outputs");
    EXPECT_FALSE(fs::exists(png));
    EXPECT_FALSE(fs::exists(q));
    EXPECT_EQ(readBytes(s.nii), niiBytes);
    EXPECT_EQ(readBytes(s.vdb), vdbBytes);
}

TEST(BadPaths, EveryOutputIsCheckedBeforeTheFirstIsWritten)
{
    const Scene s;
    // access() lets root write in /proc, where no file can be made: the first output was written,
    // then the second failed.
    const std::string colour = outputPath("before-depth.png"), volume = outputPath("before-truth.nii.gz");
    expectRefused("render " + quote(s.vdb) + " -o " + quote(colour) +
                      " --depth /proc/vdbslab-d.exr --res 16x16",
                  4, "/proc/vdbslab-d.exr");
    expectRefused("phantom " + quote(volume) + " --truth /proc/vdbslab-t.json --size 32", 4,
                  "/proc/vdbslab-t.json");
    EXPECT_FALSE(fs::exists(colour));
    EXPECT_FALSE(fs::exists(volume));
}

TEST(BadPaths, DevicesAndPipes)
{
    const Scene s;
    // Read: /dev/zero grew without end (17 GB, then bad_alloc), a pipe blocked forever.
    expectRefused("info /dev/zero", 3, "not a regular file");
    const std::string fifo = outputPath("pipe.vdb"), fifoNii = outputPath("pipe.nii.gz");
    for (const std::string& f : {fifo, fifoNii}) {
        fs::remove(f);
        ASSERT_EQ(::mkfifo(f.c_str(), 0600), 0);
    }
    expectRefused("info " + quote(fifo), 3, "not a regular file");
    expectRefused("convert " + quote(fifoNii) + " " + quote(outputPath("never.vdb")), 3,
                  "not a regular file");
    expectRefused("centerline " + quote(s.vdb) + " --truth " + quote(fifoNii), 3, "not a regular file");
    // Written: the rename of the temporary file replaced a device by a plain file (/dev/full as root).
    expectRefused("convert " + quote(s.nii) + " " + quote(fifo), 4, "not a regular file");
    expectRefused("render " + quote(s.vdb) + " -o /dev/null --res 16x16", 4, "not a regular file");
    EXPECT_TRUE(fs::is_fifo(fifo));
    EXPECT_FALSE(fs::exists(outputPath("never.vdb")));
}

TEST(BadPaths, AFailedBenchLeavesNoHalfReport)
{
    const Scene s;
    // A report file that cannot be written fails before the run, not after the first files.
    const std::string blocked = outputPath("bench-blocked");
    fs::remove_all(blocked);
    fs::create_directories(blocked + "/bench.md");
    expectRefused("bench " + quote(s.vdb) + " -o " + quote(blocked) + " --frames 2 --res 16x16 --peers 0", 4,
                  "bench.md");
    EXPECT_FALSE(fs::exists(blocked + "/bench.csv"));
    EXPECT_FALSE(fs::exists(blocked + "/bench.json"));
    // A failure after the folder was made (here: a stored centerline without paths) removes it.
    openvdb::initialize();
    vdbslab::Asset a = vdbslab::readAsset(s.vdb);
    vdbslab::storeCenterline(a, vdbslab::Centerline{});
    const std::string noPath = outputPath("no-path.vdb"), fresh = outputPath("bench-fresh");
    vdbslab::writeAsset(a, noPath);
    fs::remove_all(fresh);
    expectRefused("bench " + quote(noPath) + " -o " + quote(fresh + "/nested") +
                      " --frames 2 --res 16x16 --peers 0",
                  6, "no path");
    EXPECT_FALSE(fs::exists(fresh)) << "the folders the bench made stay";
}
