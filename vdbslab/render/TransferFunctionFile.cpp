// vdbslab: transfer-function JSON files (include/vdbslab/render/TransferFunctionFile.h).
#include <vdbslab/render/TransferFunctionFile.h>

#include <vdbslab/util/Error.h>

#include "io/PathText.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace vdbslab {

namespace {

constexpr std::uintmax_t kMaxFileBytes = 1u << 20;
constexpr std::size_t kMaxPoints = 4096;

} // namespace

TransferFunction transferFunctionFromJson(const std::string& text, const std::string& source)
{
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
        throw InputError(source, std::string("not JSON: ") + e.what());
    }
    auto fail = [&](const std::string& why) -> TransferFunction {
        throw InputError(source, "not a transfer function (" + why +
                                     "); expected {\"points\": [[HU, r, g, b, opacity], ...]}");
    };
    if (!j.is_object() || !j.contains("points") || !j["points"].is_array())
        return fail("no \"points\" array");
    if (j.contains("format") && j["format"] != "vdbslab_transfer_function")
        return fail("\"format\" is not \"vdbslab_transfer_function\"");
    if (j.contains("version") && j["version"] != 1) return fail("unknown \"version\"");
    const nlohmann::json& points = j["points"];
    if (points.empty()) return fail("no points");
    if (points.size() > kMaxPoints) return fail(std::to_string(points.size()) + " points, over 4096");
    std::vector<TransferPoint> out;
    for (std::size_t i = 0; i < points.size(); ++i) {
        const nlohmann::json& p = points[i];
        if (!p.is_array() || p.size() != 5 ||
            !std::all_of(p.begin(), p.end(), [](const nlohmann::json& v) { return v.is_number(); }))
            return fail("point " + std::to_string(i) + " is not [HU, r, g, b, opacity]");
        // Checked as doubles: a float conversion of 1e300 would be undefined, and +-inf.
        const double hu = p[0].get<double>();
        if (!(std::abs(hu) <= 1e6)) return fail("point " + std::to_string(i) + ": HU outside +-1e6");
        for (int c = 1; c < 5; ++c) {
            const double v = p[c].get<double>();
            if (!(v >= 0.0 && v <= 1.0))
                return fail("point " + std::to_string(i) + ": colour and opacity must be in [0, 1]");
        }
        out.push_back(
            {float(hu), p[1].get<float>(), p[2].get<float>(), p[3].get<float>(), p[4].get<float>()});
    }
    double step = 1.0;
    if (j.contains("reference_step_voxels")) {
        if (!j["reference_step_voxels"].is_number()) return fail("\"reference_step_voxels\" is not a number");
        step = j["reference_step_voxels"].get<double>();
        if (!(step >= 1e-3 && step <= 1e3)) return fail("\"reference_step_voxels\" outside [0.001, 1000]");
    }
    std::string name = fs::path(source).stem().string();
    if (j.contains("name")) {
        if (!j["name"].is_string()) return fail("\"name\" is not a string");
        name = j["name"].get<std::string>().substr(0, 200);
    }
    return TransferFunction(std::move(out), name, step);
}

bool namesTransferFunction(const std::string& presetOrPath)
{
    const std::vector<std::string> presets = TransferFunction::presetNames();
    return io_detail::hasExtension(presetOrPath, ".json") ||
           std::find(presets.begin(), presets.end(), presetOrPath) != presets.end();
}

TransferFunction loadTransferFunction(const std::string& presetOrPath)
{
    if (!namesTransferFunction(presetOrPath))
        throw InputError("transfer function '" + presetOrPath + "'",
                         "not a preset (ctc, soft-tissue) nor a .json file of control points");
    if (!io_detail::hasExtension(presetOrPath, ".json")) return TransferFunction::preset(presetOrPath);
    const std::string& path = presetOrPath;
    std::error_code ec;
    if (!fs::exists(path, ec)) throw InputError(path, "no such file");
    if (!fs::is_regular_file(path, ec)) throw InputError(path, "is not a regular file");
    if (fs::file_size(path, ec) > kMaxFileBytes)
        throw InputError(path, "over 1 MiB: not a transfer function file");
    std::ifstream in(path, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    if (!in && !in.eof()) throw InputError(path, "cannot read");
    return transferFunctionFromJson(text.str(), path);
}

std::string transferFunctionToJson(const TransferFunction& tf)
{
    nlohmann::json points = nlohmann::json::array();
    for (const TransferPoint& p : tf.points()) points.push_back({p.hu, p.r, p.g, p.b, p.a});
    const nlohmann::json j = {{"format", "vdbslab_transfer_function"},
                              {"version", 1},
                              {"name", tf.name()},
                              {"reference_step_voxels", tf.referenceStepVoxels()},
                              {"points", points}};
    return j.dump(1) + "\n";
}

} // namespace vdbslab
