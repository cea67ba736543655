// The conversion's memory budget bounds its peak: `vdbslab convert` states what a volume needs per
// voxel (ReadOptions, segmentationBytesPerVoxel), refuses a budget below it, and its measured peak
// resident memory stays within that need.
#include "CliTestUtil.h"

#include <algorithm>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <set>
#include <string>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using namespace vdbslab::test;

namespace {

// AddressSanitizer's shadow memory, redzones and quarantine make a peak measure nothing of ours
// (the CI's sanitizer build measured 18 bytes a voxel); the budget's refusals are still checked.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kMeasuresPeaks = false;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(memory_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kMeasuresPeaks = false;
#else
constexpr bool kMeasuresPeaks = true;
#endif
#else
constexpr bool kMeasuresPeaks = true;
#endif

/// Peak resident memory (bytes) of one `vdbslab -q ARGS...` run, its exit code in `exitCode`.
/// fork + exec + wait4 measure that process alone (popen's shell and earlier children would not).
std::uint64_t peakBytesOf(const std::vector<std::string>& args, int& exitCode)
{
    std::vector<std::string> argv = {cliPath(), "-q"};
    argv.insert(argv.end(), args.begin(), args.end());
    std::vector<char*> cargs;
    for (std::string& a : argv) cargs.push_back(a.data());
    cargs.push_back(nullptr);
    const pid_t pid = fork();
    if (pid == 0) {
        const int devnull = ::open("/dev/null", O_WRONLY);
        ::dup2(devnull, 1);
        ::dup2(devnull, 2);
        ::execv(cargs[0], cargs.data());
        ::_exit(127);
    }
    int status = 0;
    struct rusage usage
    {
    };
    if (pid < 0 || ::wait4(pid, &status, 0, &usage) != pid) {
        exitCode = -1;
        return 0;
    }
    exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return std::uint64_t(usage.ru_maxrss) * 1024; // kB on Linux
}

/// The bytes a voxel the conversion says it needs, from its refusal under a tiny budget.
int statedBytesPerVoxel(const std::string& input, const std::string& extra)
{
    const CommandResult r = runCli("-q convert " + quote(input) + " " + quote(outputPath("never.vdb")) +
                                   " --memory-budget 0.001 " + extra);
    EXPECT_EQ(r.exitCode, 5) << r.output;
    std::smatch m;
    const std::regex perVoxel("\\(([0-9]+) bytes a voxel");
    if (!std::regex_search(r.output, m, perVoxel)) {
        ADD_FAILURE() << "no bytes-a-voxel figure in: " << r.output;
        return 0;
    }
    return std::stoi(m[1]);
}

/// A 64^3 phantom converted to an asset with its centerline stored: what the frame runs render.
std::string phantomAssetWithPath(const std::string& stem)
{
    const std::string nii = outputPath(stem + ".nii.gz"), vdb = outputPath(stem + ".vdb");
    EXPECT_EQ(runCli("-q phantom " + quote(nii) + " --size 64").exitCode, 0);
    EXPECT_EQ(runCli("-q convert " + quote(nii) + " " + quote(vdb)).exitCode, 0);
    EXPECT_EQ(runCli("-q centerline " + quote(vdb) + " --store").exitCode, 0);
    return vdb;
}

/// The bytes a run says it needs, from its refusal under a budget too small for it (0 on none).
double statedNeedBytes(const std::vector<std::string>& args)
{
    std::string cmd;
    for (const std::string& a : args) cmd += " " + quote(a);
    const CommandResult refused = runCli("-q" + cmd + " --memory-budget 0.001");
    EXPECT_EQ(refused.exitCode, 5) << refused.output;
    std::smatch m;
    if (!std::regex_search(refused.output, m, std::regex("needs ([0-9.e+]+) GiB"))) {
        ADD_FAILURE() << "no need stated in: " << refused.output;
        return 0.0;
    }
    return std::stod(m[1]) * 1024.0 * 1024.0 * 1024.0;
}

} // namespace

TEST(MemoryBudget, FramePeaksStayWithinWhatTheBudgetsCount)
{
    // render, flythrough and bench count bytes a pixel of their frames (docs/cli.md); what they say
    // a run needs, under a budget too small for it, holds the run's measured peak, the process's
    // own memory included, and is not far above it.
    if (!kMeasuresPeaks) GTEST_SKIP() << "a sanitizer build measures no peaks of ours";
    const std::string vdb = phantomAssetWithPath("frames");
    const std::vector<std::vector<std::string>> runs = {
        {"render", vdb, "-o", outputPath("frames.png"), "--res", "2048x2048"},
        {"render", vdb, "-o", outputPath("frames.exr"), "--res", "2048x2048", "--renderer", "slab"},
        {"flythrough", vdb, "-o", outputPath("frames-fly"), "--frames", "2", "--res", "2048x2048",
         "--renderer", "slab"},
        {"bench", vdb, "-o", outputPath("frames-bench"), "--frames", "2", "--peers", "0", "--res",
         "1024x1024", "--sweep", "tolerance"}};
    for (const std::vector<std::string>& args : runs) {
        std::string line;
        for (const std::string& a : args) line += " " + quote(a);
        SCOPED_TRACE(line);
        const double stated = statedNeedBytes(args);
        ASSERT_GT(stated, 0.0);
        // The bench states the least its frames need, one row at a time: under a budget of that
        // (and the rounding of the figure) its three rows run in three passes and keep within it.
        std::vector<std::string> run = args;
        const bool bench = args[0] == "bench";
        if (bench)
            run.insert(run.end(),
                       {"--memory-budget", std::to_string(stated * 1.001 / (1024.0 * 1024.0 * 1024.0))});
        int rc = 0;
        double peak = double(peakBytesOf(run, rc));
        ASSERT_EQ(rc, 0);
        if (bench) {
            std::ifstream json(args.at(3) + "/bench.json"); // the -o folder
            const std::string text((std::istreambuf_iterator<char>(json)), std::istreambuf_iterator<char>());
            std::set<std::string> passes;
            const std::regex pass("\"pass\": *([0-9]+)");
            for (auto it = std::sregex_iterator(text.begin(), text.end(), pass); it != std::sregex_iterator();
                 ++it)
                passes.insert((*it)[1]);
            EXPECT_EQ(passes.size(), 3u) << text.substr(0, 2000);
            // The bench resets the kernel's high-water mark before each frame (to measure each
            // row's transient memory), so the exit's maximum resident set is only the last
            // window's; the run's own peak is the most of every window.
            std::smatch p;
            ASSERT_TRUE(std::regex_search(text, p, std::regex("\"peak_rss_bytes\": *([0-9]+)")));
            peak = std::max(peak, std::stod(p[1]));
        }
        std::printf("[memory]%s: peak %.0f MB, stated %.0f MB\n", line.c_str(), peak / 1e6, stated / 1e6);
        EXPECT_LE(peak, stated);
        EXPECT_GE(peak, 0.5 * stated);
    }
}

TEST(MemoryBudget, FramePeaksGrowNoFasterThanTheCountsPerPixel)
{
    // The process's own memory hides a per-pixel count that is too small at these sizes (256 MiB
    // is counted for it, about 140 MB is used), so the counts' slopes are checked too: between
    // 1024^2 and 2048^2, what each run's peak grows by against what its stated need grows by.
    // Exact layers add a frame of their own (a count of 58 bytes a pixel, without it, fell short).
    if (!kMeasuresPeaks) GTEST_SKIP() << "a sanitizer build measures no peaks of ours";
    const std::string vdb = phantomAssetWithPath("slopes");
    for (const std::vector<std::string>& options :
         {std::vector<std::string>{"--renderer", "slab", "--compositor", "cpu"},
          std::vector<std::string>{"--renderer", "slab", "--compositor", "cpu", "--exact-layers", "2"},
          std::vector<std::string>{"--renderer", "slab", "--compositor", "cpu", "--switch-fade", "4"}}) {
        double stated[2] = {0, 0}, peak[2] = {0, 0};
        std::string line;
        for (const std::string& o : options) line += " " + o;
        SCOPED_TRACE(line);
        for (int k = 0; k < 2; ++k) {
            const std::string res = k == 0 ? "1024x1024" : "2048x2048";
            std::vector<std::string> args = {"flythrough", vdb, "-o",    outputPath("slopes-fly"),
                                             "--frames",   "8", "--res", res};
            args.insert(args.end(), options.begin(), options.end());
            stated[k] = statedNeedBytes(args);
            ASSERT_GT(stated[k], 0.0);
            int rc = 0;
            peak[k] = double(peakBytesOf(args, rc));
            ASSERT_EQ(rc, 0);
        }
        const double pixels = 2048.0 * 2048 - 1024.0 * 1024;
        std::printf("[memory] flythrough%s: %.1f bytes a pixel, %.1f counted\n", line.c_str(),
                    (peak[1] - peak[0]) / pixels, (stated[1] - stated[0]) / pixels);
        EXPECT_LE(peak[1] - peak[0], stated[1] - stated[0]);
    }
}

TEST(MemoryBudget, ConversionPeakStaysWithinWhatTheBudgetCounts)
{
    // 256 x 256 x 192 voxels (12.6 M): the arrays dominate the process's own 140-odd MB. A
    // sanitizer build, which compares no peaks, checks the refusals on a quarter of that.
    const int nx = kMeasuresPeaks ? 256 : 128, nz = kMeasuresPeaks ? 192 : 96;
    const std::string scan = outputPath("scan.nii");
    const std::string tiny = outputPath("tiny.nii");
    const std::string dims = std::to_string(nx) + "," + std::to_string(nx) + "," + std::to_string(nz);
    ASSERT_EQ(runCli("-q phantom " + quote(scan) + " --dims " + dims).exitCode, 0);
    ASSERT_EQ(runCli("-q phantom " + quote(tiny) + " --dims 64,64,64").exitCode, 0);
    const double voxels = double(nx) * nx * nz;
    int rc = 0;
    const std::uint64_t base = peakBytesOf({"convert", tiny, outputPath("tiny.vdb")}, rc);
    ASSERT_EQ(rc, 0);

    // (The sanitizer build, which compares no peaks, converts without cleansing only.)
    const std::vector<std::string> variants =
        kMeasuresPeaks ? std::vector<std::string>{"", "--cleanse"} : std::vector<std::string>{""};
    for (const std::string& extra : variants) {
        SCOPED_TRACE("convert " + extra);
        const int perVoxel = statedBytesPerVoxel(scan, extra);
        ASSERT_GT(perVoxel, 4); // the floats and the segmentation's arrays
        std::vector<std::string> args = {"convert", scan, outputPath("scan.vdb")};
        if (!extra.empty()) args.push_back(extra);
        const std::uint64_t peak = peakBytesOf(args, rc);
        ASSERT_EQ(rc, 0);
        const double used = double(peak) - double(base), stated = perVoxel * voxels;
        std::printf("[memory] convert %s: peak %.0f MB over the process's own, stated %.0f MB (%d bytes a "
                    "voxel; measured %.2f)\n",
                    extra.c_str(), used / 1e6, stated / 1e6, perVoxel, used / voxels);
        if (!kMeasuresPeaks) std::printf("[memory] not compared: a sanitizer build\n");
        // Within the statement, with 8 MB for the allocator's and the thread stacks' noise; and not
        // far under it, or the budget would refuse volumes that fit.
        if (kMeasuresPeaks) {
            EXPECT_LE(used, stated + 8e6);
            EXPECT_GE(used, 0.75 * stated);
        }

        // A budget just under the statement is refused before anything is read, one just over it
        // converts.
        const double gib = 1024.0 * 1024.0 * 1024.0;
        const std::string under = std::to_string(0.98 * stated / gib),
                          over = std::to_string(1.02 * stated / gib);
        const std::string out = outputPath("budget.vdb");
        const CommandResult refused = runCli("-q convert " + quote(scan) + " " + quote(out) +
                                             " --memory-budget " + under + " " + extra);
        EXPECT_EQ(refused.exitCode, 5) << refused.output;
        EXPECT_NE(refused.output.find("memory budget"), std::string::npos) << refused.output;
        EXPECT_FALSE(fs::exists(out));
        const CommandResult fits =
            runCli("-q convert " + quote(scan) + " " + quote(out) + " --memory-budget " + over + " " + extra);
        EXPECT_EQ(fits.exitCode, 0) << fits.output;
    }
}

namespace {

/// A float32 NIfTI-1 of dims^3 voxels, all 1 (a mask as some tools write it): 348-byte header,
/// 4 bytes of extension flags, the voxels.
void writeFloatNifti(const std::string& path, int n)
{
    std::string h(352, '\0');
    auto put = [&](std::size_t at, const void* v, std::size_t bytes) { std::memcpy(&h[at], v, bytes); };
    const std::int32_t size = 348;
    const std::int16_t dim[8] = {3, std::int16_t(n), std::int16_t(n), std::int16_t(n), 1, 1, 1, 1};
    const std::int16_t datatype = 16, bitpix = 32, qform = 1;
    const float pixdim[8] = {1, 1, 1, 1, 1, 1, 1, 1}, offset = 352;
    put(0, &size, 4), put(40, dim, 16), put(70, &datatype, 2), put(72, &bitpix, 2), put(76, pixdim, 32);
    put(108, &offset, 4), put(252, &qform, 2), put(344, "n+1", 4);
    const std::vector<float> ones(std::size_t(n) * n * n, 1.0f);
    writeBytes(path,
               h + std::string(reinterpret_cast<const char*>(ones.data()), ones.size() * sizeof(float)));
}

} // namespace

TEST(MemoryBudget, AMaskIsReadWithinTheSameBudget)
{
    // A mask is a second volume on the grid, read beside the scan's floats and air mask. The scan's
    // count holds a usual (int16) mask's read; a float32 mask needs more, refused at the mask.
    const std::string scan = outputPath("scan.nii"), mask = outputPath("mask.nii"),
                      floatMask = outputPath("fmask.nii");
    ASSERT_EQ(runCli("-q phantom " + quote(scan) + " --dims 64,64,64").exitCode, 0);
    ASSERT_EQ(runCli("-q phantom " + quote(mask) + " --dims 64,64,64").exitCode, 0);
    writeFloatNifti(floatMask, 64);
    const double voxels = 64.0 * 64.0 * 64.0, gib = 1024.0 * 1024.0 * 1024.0;
    const int plain = statedBytesPerVoxel(scan, ""),
              masked = statedBytesPerVoxel(scan, "--mask " + quote(mask));
    EXPECT_EQ(masked, plain + 1) << "the int16 mask's read (6 bytes a voxel) beside the air mask";
    const std::string out = outputPath("masked.vdb");
    const CommandResult r =
        runCli("-q convert " + quote(scan) + " " + quote(out) + " --mask " + quote(floatMask) +
               " --memory-budget " + std::to_string(1.01 * masked * voxels / gib));
    EXPECT_EQ(r.exitCode, 5) << r.output;
    EXPECT_NE(r.output.find("fmask.nii"), std::string::npos) << "the message names the mask: " << r.output;
    EXPECT_NE(r.output.find("13 bytes a voxel"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(out));
}
