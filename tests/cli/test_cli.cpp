// The vdbslab command on good inputs: phantom -> convert -> info, the shared real data, and
// stock OpenVDB tools reading our assets.
#include "CliTestUtil.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>

namespace fs = std::filesystem;
using namespace vdbslab::test;

TEST(Cli, HelpAndVersion)
{
    EXPECT_EQ(runCli("--help").exitCode, 0);
    for (const char* sub : {"phantom", "convert", "info"}) {
        const CommandResult r = runCli(std::string(sub) + " --help");
        EXPECT_EQ(r.exitCode, 0) << sub;
        EXPECT_NE(r.output.find("Usage"), std::string::npos) << r.output;
    }
    EXPECT_EQ(runCli("--version").exitCode, 0);
    EXPECT_EQ(runCli("").exitCode, 2);
    EXPECT_EQ(runCli("convert --no-such-flag a b").exitCode, 2);
}

TEST(Cli, PhantomConvertInfo)
{
    const std::string nii = outputPath("phantom.nii.gz"), vdb = outputPath("phantom.vdb");
    CommandResult r = runCli("-q phantom " + quote(nii) + " --size 96 --seed 3");
    ASSERT_EQ(r.exitCode, 0) << r.output;
    ASSERT_TRUE(fs::exists(nii));
    const std::string truth = nii.substr(0, nii.size() - 7) + ".truth.json";
    ASSERT_TRUE(fs::exists(truth)) << truth;
    r = runCli("-q convert " + quote(nii) + " " + quote(vdb));
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("segments kept 1"), std::string::npos) << r.output;
    r = runCli("-q info --json " + quote(vdb));
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto j = nlohmann::json::parse(r.output);
    EXPECT_EQ(j["dims"], nlohmann::json({96, 96, 96}));
    EXPECT_GT(j["lumen_voxels"].get<long>(), 1000);
    EXPECT_LT(j["density_active_voxels"].get<long>(), 96L * 96 * 96 / 4);
    EXPECT_EQ(j["segments"].size(), 1u);
    EXPECT_LT(j["file_bytes"].get<double>(), 0.25 * j["dense_int16_bytes"].get<double>());
}

TEST(Cli, ConvertsSharedDicomSeries)
{
    const std::string dir = sharedData("ct-dicom-j2k");
    if (dir.empty()) GTEST_SKIP();
    const std::string vdb = outputPath("dicom.vdb");
    const CommandResult r = runCli("-q convert " + quote(dir) + " " + quote(vdb));
    // A 40 mm slab of abdomen: some bowel gas is expected; if none were found the error says so.
    if (r.exitCode == 6) GTEST_SKIP() << r.output;
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const CommandResult info = runCli("-q info --json " + quote(vdb));
    ASSERT_EQ(info.exitCode, 0);
    const auto j = nlohmann::json::parse(info.output);
    EXPECT_EQ(j["dims"], nlohmann::json({512, 512, 20}));
    EXPECT_NEAR(j["spacing_mm"][2].get<double>(), 2.0, 0.01);
}

TEST(Cli, ConvertsRealColonAsOneSegment)
{
    const std::string src = sharedData("colon-gca60/colon-gca60.nii.gz");
    if (src.empty()) GTEST_SKIP();
    const std::string vdb = outputPath("gca60.vdb");
    CommandResult r = runCli("-q convert " + quote(src) + " " + quote(vdb));
    ASSERT_EQ(r.exitCode, 0) << r.output;
    r = runCli("-q info --json " + quote(vdb));
    const auto j = nlohmann::json::parse(r.output);
    EXPECT_EQ(j["segments"].size(), 1u);
}

TEST(Cli, StockVdbPrintReadsTheAsset)
{
    if (run("command -v vdb_print").exitCode != 0)
        GTEST_SKIP() << "vdb_print not installed (libopenvdb-tools)";
    const std::string nii = outputPath("p.nii.gz"), vdb = outputPath("p.vdb");
    ASSERT_EQ(runCli("-q phantom " + quote(nii) + " --size 64").exitCode, 0);
    ASSERT_EQ(runCli("-q convert " + quote(nii) + " " + quote(vdb)).exitCode, 0);
    const CommandResult r = run("vdb_print -l -m " + quote(vdb));
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("density"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("lumen"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("vdbslab_format_version"), std::string::npos) << r.output;
}

TEST(Cli, InterruptLeavesNoPartialOutput)
{
    const std::string nii = outputPath("big.nii.gz");
    ASSERT_EQ(runCli("-q phantom " + quote(nii) + " --size 256").exitCode, 0);
    const std::string vdb = outputPath("interrupted.vdb");
    const std::string dir = fs::path(vdb).parent_path().string();
    // Ctrl-C until it stops: the first signal that arrives after start-up asks the conversion to
    // stop at its next check; a second one stops at once (both must leave nothing behind).
    const CommandResult r =
        run("'" + cliPath() + "' -q convert " + quote(nii) + " " + quote(vdb) +
            " & pid=$!; for i in $(seq 100); do sleep 0.3; kill -INT $pid 2>/dev/null || break; done;"
            " wait $pid; echo exit=$?");
    EXPECT_NE(r.output.find("exit=130"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(vdb));
    EXPECT_EQ(countFilesContaining(dir, ".tmp"), 0);
}

TEST(Cli, InterruptedBenchWritesNoReport)
{
    const std::string dir = outputPath("interrupted-bench");
    const CommandResult r =
        run("'" + cliPath() + "' -q bench --phantom 64 --frames 5000 --res 64x64 -o " + quote(dir) +
            " & pid=$!; for i in $(seq 100); do sleep 0.3; kill -INT $pid 2>/dev/null || break; done;"
            " wait $pid; echo exit=$?");
    EXPECT_NE(r.output.find("exit=130"), std::string::npos) << r.output;
    for (const char* f : {"bench.csv", "bench.json", "bench.md", "speed-vs-error.png"})
        EXPECT_FALSE(fs::exists(fs::path(dir) / f)) << f;
    if (fs::exists(dir)) {
        EXPECT_EQ(countFilesContaining(dir, ".tmp"), 0);
    }
}

TEST(Cli, InterruptedFlythroughLeavesNoFrames)
{
    // Frames are written one by one; a fly-through stopped part way takes back the frames it
    // wrote and the folder it made (like a failed bench its report).
    const std::string nii = outputPath("fly.nii.gz"), vdb = outputPath("fly.vdb");
    ASSERT_EQ(runCli("-q phantom " + quote(nii) + " --size 64").exitCode, 0);
    ASSERT_EQ(runCli("-q convert " + quote(nii) + " " + quote(vdb)).exitCode, 0);
    ASSERT_EQ(runCli("-q centerline " + quote(vdb) + " --store").exitCode, 0);
    for (const std::string renderer : {"reference", "slab"}) { // the slab renderer's casts poll too
        const std::string dir = outputPath("fly-frames/nested");
        const CommandResult r = run(
            "'" + cliPath() + "' -q flythrough " + quote(vdb) + " -o " + quote(dir) + " --renderer " +
            renderer + " --frames 100000 --res 64x64 & pid=$!; for i in $(seq 1200); do [ -e " + quote(dir) +
            "/frame_0003.png ] && break; sleep 0.05; done; kill -INT $pid; wait $pid; echo exit=$?");
        EXPECT_NE(r.output.find("exit=130"), std::string::npos) << renderer << ": " << r.output;
        EXPECT_FALSE(fs::exists(fs::path(dir).parent_path()))
            << renderer << ": frames or folders left behind";
    }
}

TEST(Cli, SlabRenderFlythroughAndBench)
{
    const std::string nii = outputPath("slab-phantom.nii.gz"), vdb = outputPath("slab-phantom.vdb");
    ASSERT_EQ(runCli("-q phantom " + quote(nii) + " --size 64").exitCode, 0);
    ASSERT_EQ(runCli("-q convert " + quote(nii) + " " + quote(vdb)).exitCode, 0);
    ASSERT_EQ(runCli("-q centerline " + quote(vdb) + " --store").exitCode, 0);
    for (const char* warp : {"plane", "portal", "mesh", "mipmesh"}) {
        const std::string png = outputPath(std::string("slab-") + warp + ".png");
        const CommandResult r = runCli("render " + quote(vdb) + " -o " + quote(png) +
                                       " --res 48x48 --renderer slab --compositor cpu --warp " + warp);
        ASSERT_EQ(r.exitCode, 0) << r.output;
        EXPECT_NE(r.output.find("ms/frame"), std::string::npos) << r.output;
        EXPECT_NE(r.output.find(std::string("warp ") + warp), std::string::npos) << r.output;
        EXPECT_TRUE(fs::exists(png));
    }
    // A coarse ray grid: the reference's whole frame, the slab renderer's exact layers.
    for (const char* renderer : {"reference", "slab"}) {
        const std::string png = outputPath(std::string("pitch-") + renderer + ".png");
        const CommandResult p =
            runCli("render " + quote(vdb) + " -o " + quote(png) + " --res 48x48 --pitch 3 " +
                   "--exact-layers 1 --compositor cpu --renderer " + renderer);
        ASSERT_EQ(p.exitCode, 0) << p.output;
        EXPECT_NE(p.output.find("1 ray per 3x3 px"), std::string::npos) << p.output;
        EXPECT_TRUE(fs::exists(png));
        // Adaptive refinement of the coarse grid.
        const CommandResult q =
            runCli("render " + quote(vdb) + " -o " + quote(png) + " --res 48x48 --pitch 3 --refine 0.03 " +
                   "--exact-layers 1 --compositor cpu --renderer " + renderer);
        ASSERT_EQ(q.exitCode, 0) << q.output;
        EXPECT_NE(q.output.find("1 ray per 3x3 px, refined at 0.03"), std::string::npos) << q.output;
    }
    // Rays crossing the air alone, without their packet's beam: the same frame, byte for byte.
    auto bytes = [](const std::string& path) {
        std::ifstream in(path, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    };
    const std::string beamPng = outputPath("beams.png"), alonePng = outputPath("beams-off.png");
    ASSERT_EQ(runCli("-q render " + quote(vdb) + " -o " + quote(beamPng) + " --res 64x64").exitCode, 0);
    ASSERT_EQ(
        runCli("-q render " + quote(vdb) + " -o " + quote(alonePng) + " --res 64x64 --no-beams").exitCode, 0);
    EXPECT_FALSE(bytes(beamPng).empty());
    EXPECT_EQ(bytes(beamPng), bytes(alonePng));
    EXPECT_EQ(runCli("render " + quote(vdb) + " -o " + quote(outputPath("refine-bad.png")) +
                     " --pitch 2 --refine 2")
                  .exitCode,
              2);
    EXPECT_EQ(
        runCli("render " + quote(vdb) + " -o " + quote(outputPath("pitch-bad.png")) + " --pitch 17").exitCode,
        2);
    // Slab fly-throughs of 5 frames: each prints what it ran with (the options reached the renderer).
    const auto slabFly = [&](const std::string& options, const std::string& expected) {
        const CommandResult f = runCli("flythrough " + quote(vdb) + " -o " + quote(outputPath("slab-fly")) +
                                       " --frames 5 --res 32x32 --renderer slab --no-write " + options);
        EXPECT_EQ(f.exitCode, 0) << options << ": " << f.output;
        EXPECT_NE(f.output.find(expected), std::string::npos) << options << ": " << f.output;
    };
    slabFly("", "fps");
    slabFly("--prefetch 3", "slab images cast ahead");
    // The defaults (deferred shading, holes cast, the exact near field, sets blended), and the
    // paper's method.
    slabFly("", ", deferred shading, holes below opacity 0.5 cast exactly, exact near field 50 mm (1 ray per "
                "8x8 px), sets blended within 10 deg");
    slabFly("--near-field 20 --near-field-pitch 2", ", exact near field 20 mm (1 ray per 2x2 px)");
    slabFly("--deferred-shading", ", deferred shading");
    {
        const CommandResult f = runCli("flythrough " + quote(vdb) + " -o " + quote(outputPath("slab-fly")) +
                                       " --frames 5 --res 32x32 --renderer slab --no-write --baked-shading "
                                       "--hole-fill 0 --switch-blend 0 --near-field 0");
        EXPECT_EQ(f.exitCode, 0) << f.output;
        EXPECT_NE(f.output.find("fps"), std::string::npos) << f.output;
        for (const char* feature : {"deferred", "holes", "blended", "near field"})
            EXPECT_EQ(f.output.find(feature), std::string::npos) << feature << ": " << f.output;
    }
    // Smooth set switching and the paper's regular mesh grid, from the command line.
    slabFly("--prefetch 2 --switch-blend 5 --mesh-merge 0", "sets blended within 5 deg");
    slabFly("--mesh-merge 0", "regular mesh grid");
    slabFly("--switch-fade 3 --mesh-merge 2.5",
            "planar blocks merged within 2.5 voxels"); // the fade in place of the blend
    slabFly("--switch-fade 3", "set switches faded over 3 frames");
    CommandResult r;
    for (const char* bad :
         {"--switch-blend 46", "--switch-fade -1", "--mesh-merge -1", "--switch-fade 3 --switch-blend 5",
          "--near-field -1", "--near-field nan", "--near-field-pitch 0", "--near-field-pitch 17"}) {
        const std::string png = outputPath("switch-bad.png");
        r = runCli("render " + quote(vdb) + " -o " + quote(png) + " --res 32x32 --renderer slab " + bad);
        EXPECT_EQ(r.exitCode, 2) << bad << ": " << r.output;
        EXPECT_FALSE(fs::exists(png)) << bad;
    }
    EXPECT_EQ(runCli("flythrough " + quote(vdb) + " -o " + quote(outputPath("ref-fly")) +
                     " --frames 2 --res 32x32 --no-write --prefetch 3")
                  .exitCode,
              2)
        << "the reference caches nothing to prefetch";
    // L3: the second run reads what the first wrote; a folder that cannot be made is exit 4.
    const std::string db = outputPath("cli-l3");
    fs::remove_all(db);
    const std::string fly = "flythrough " + quote(vdb) + " -o " + quote(outputPath("slab-fly")) +
                            " --frames 3 --res 32x32 --renderer slab --no-write --disk-cache " + quote(db);
    ASSERT_EQ(runCli(fly).exitCode, 0);
    r = runCli(fly);
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("disk cache " + db), std::string::npos) << r.output;
    EXPECT_EQ(countFilesContaining(db, ""), 1) << "one folder per input digest";
    const std::string blocker = outputPath("cli-l3-file");
    std::ofstream(blocker) << "x";
    r = runCli("render " + quote(vdb) + " -o " + quote(outputPath("l3-bad.png")) +
               " --res 32x32 --renderer slab --disk-cache " + quote(blocker + "/db"));
    EXPECT_EQ(r.exitCode, 4) << r.output;
    EXPECT_NE(r.output.find("cli-l3-file"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(outputPath("l3-bad.png"))) << "no partial output";
    EXPECT_EQ(runCli("render " + quote(vdb) + " -o " + quote(outputPath("l3-ref.png")) +
                     " --res 32x32 --disk-cache " + quote(db))
                  .exitCode,
              2);
    const std::string dir = outputPath("bench");
    r = runCli("-q bench " + quote(vdb) + " --frames 3 --res 32x32 --peers 1 --sweep default,thickness -o " +
               quote(dir));
    ASSERT_EQ(r.exitCode, 0) << r.output;
    for (const char* f : {"bench.csv", "bench.json", "bench.md", "speed-vs-error.png"})
        EXPECT_TRUE(fs::exists(fs::path(dir) / f)) << f;
    EXPECT_NE(r.output.find("| configuration |"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("slab mesh, thickness 6 mm ("), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("Temporal stability"), std::string::npos) << r.output;
    // Peers: a row each, timed where installed (scripts/debian-packages.txt installs both).
    EXPECT_NE(r.output.find("| vdb_render |"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("| VTK fixed-point CPU mapper |"), std::string::npos) << r.output;
    if (run("command -v vdb_render").exitCode == 0) {
        EXPECT_EQ(r.output.find("| vdb_render | - |"), std::string::npos)
            << "vdb_render is installed" << r.output;
    }
    EXPECT_EQ(countFilesContaining(dir, ".f32"), 0) << "the peers' scratch volume is removed";
    EXPECT_EQ(runCli("-q bench " + quote(vdb) + " --sweep warp -o " + quote(dir)).exitCode, 2);
    EXPECT_EQ(runCli("-q bench " + quote(vdb) + " --preset bone -o " + quote(dir)).exitCode, 2);
    // Bad input: neither asset nor --phantom, and a missing asset.
    EXPECT_EQ(runCli("-q bench -o " + quote(dir)).exitCode, 2);
    EXPECT_EQ(runCli("-q bench /nonexistent.vdb -o " + quote(dir)).exitCode, 3);
}
