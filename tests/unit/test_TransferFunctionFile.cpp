// Tests for vdbslab/render/TransferFunctionFile.h: presets by name, JSON files of control points,
// the round trip of every preset, and one clear InputError for every bad file.
#include <vdbslab/render/TransferFunctionFile.h>

#include <vdbslab/util/Error.h>

#include "TestSupport.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

using namespace vdbslab;

namespace {

std::string writeText(const std::string& name, const std::string& text)
{
    const std::string path = test::outputPath(name);
    std::ofstream(path, std::ios::binary) << text;
    return path;
}

/// The InputError message of loading `presetOrPath` (empty when it loads).
std::string loadError(const std::string& presetOrPath)
{
    try {
        loadTransferFunction(presetOrPath);
    } catch (const InputError& e) {
        return e.what();
    }
    return {};
}

} // namespace

TEST(TransferFunctionFile, PresetsByNameAndTheirJsonRoundTrip)
{
    for (const std::string& name : TransferFunction::presetNames()) {
        const TransferFunction preset = loadTransferFunction(name);
        EXPECT_EQ(preset.name(), name);
        const std::string path = writeText(name + ".json", transferFunctionToJson(preset));
        const TransferFunction back = loadTransferFunction(path);
        EXPECT_EQ(back.name(), name);
        EXPECT_EQ(back.referenceStepVoxels(), preset.referenceStepVoxels());
        ASSERT_EQ(back.points().size(), preset.points().size());
        for (std::size_t i = 0; i < back.points().size(); ++i) { // the same floats, bit for bit
            const TransferPoint &p = preset.points()[i], &q = back.points()[i];
            EXPECT_EQ(q.hu, p.hu);
            EXPECT_EQ(q.r, p.r);
            EXPECT_EQ(q.g, p.g);
            EXPECT_EQ(q.b, p.b);
            EXPECT_EQ(q.a, p.a);
        }
        for (float hu = -1100.0f; hu < 1600.0f; hu += 37.5f)
            EXPECT_EQ(back.evaluate(hu), preset.evaluate(hu));
    }
}

TEST(TransferFunctionFile, AFileOfItsOwnWithDefaults)
{
    // Only the points: the name is the file's stem, the reference step one voxel; points in any
    // order are sorted by HU.
    const std::string path =
        writeText("bright-wall.JSON",
                  R"({"points": [[100, 1, 1, 1, 1], [-1024, 0, 0, 0, 0], [-500, 1, 0.5, 0.5, 0.5]]})");
    const TransferFunction tf = loadTransferFunction(path);
    EXPECT_EQ(tf.name(), "bright-wall");
    EXPECT_EQ(tf.referenceStepVoxels(), 1.0);
    ASSERT_EQ(tf.points().size(), 3u);
    EXPECT_EQ(tf.points().front().hu, -1024.0f);
    EXPECT_FLOAT_EQ(tf.evaluate(-762.0f)[3], 0.25f);
    const TransferFunction named = transferFunctionFromJson(
        R"({"format": "vdbslab_transfer_function", "version": 1, "name": "x", "reference_step_voxels": 0.5,
            "points": [[0, 0, 0, 0, 0]]})",
        "text");
    EXPECT_EQ(named.name(), "x");
    EXPECT_EQ(named.referenceStepVoxels(), 0.5);
}

TEST(TransferFunctionFile, EveryBadFileIsOneInputErrorNamingIt)
{
    struct Bad
    {
        std::string name, text, cause;
    };
    const std::string big((std::size_t(1) << 20) + 1, ' ');
    std::string many = R"({"points": [)";
    for (int i = 0; i < 4097; ++i) many += std::string(i ? "," : "") + "[" + std::to_string(i) + ",0,0,0,0]";
    many += "]}";
    for (const Bad& b :
         {Bad{"not-json.json", "{points: 1", "not JSON"},
          Bad{"no-points.json", R"({"name": "x"})", "no \"points\" array"},
          Bad{"empty.json", R"({"points": []})", "no points"}, Bad{"many.json", many, "over 4096"},
          Bad{"short-point.json", R"({"points": [[0, 1, 1, 1]]})", "point 0 is not"},
          Bad{"string-value.json", R"({"points": [[0, "1", 1, 1, 1]]})", "point 0 is not"},
          Bad{"huge-hu.json", R"({"points": [[1e300, 1, 1, 1, 1]]})", "HU outside"},
          Bad{"opacity-2.json", R"({"points": [[0, 1, 1, 1, 2]]})", "in [0, 1]"},
          Bad{"negative.json", R"({"points": [[0, -0.5, 1, 1, 1]]})", "in [0, 1]"},
          Bad{"step.json", R"({"reference_step_voxels": 0, "points": [[0, 1, 1, 1, 1]]})",
              "reference_step_voxels"},
          Bad{"format.json", R"({"format": "vtk", "points": [[0, 1, 1, 1, 1]]})", "format"},
          Bad{"big.json", big, "over 1 MiB"}}) {
        const std::string path = writeText(b.name, b.text);
        const std::string message = loadError(path);
        EXPECT_NE(message.find(path), std::string::npos) << b.name << ": " << message;
        EXPECT_NE(message.find(b.cause), std::string::npos) << b.name << ": " << message;
    }
    EXPECT_NE(loadError(test::outputPath("missing.json")).find("no such file"), std::string::npos);
    const std::string folder = test::outputPath("folder.json");
    std::filesystem::create_directories(folder);
    EXPECT_NE(loadError(folder).find("not a regular file"), std::string::npos);
    EXPECT_NE(loadError("bone").find("not a preset"), std::string::npos);
    EXPECT_TRUE(namesTransferFunction("ctc") && namesTransferFunction("a/B.JSON"));
    EXPECT_FALSE(namesTransferFunction("bone") || namesTransferFunction("ctc.jsonx") ||
                 namesTransferFunction(""));
}
