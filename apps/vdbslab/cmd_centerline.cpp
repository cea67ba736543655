// vdbslab centerline: the fly-through camera path of an asset (one path per lumen segment),
// printed, exported as JSON, stored in the asset, and optionally compared with a ground truth.
#include "CliCommon.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/util/AtomicFile.h>
#include <vdbslab/util/Error.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

namespace vdbslab::cli {

namespace {
struct CenterlineArgs
{
    std::string asset;
    std::string json;
    bool store = false;
    double stepMm = 1.0;
    double smoothingMm = 0.0;
    double centreWeight = 4.0;
    std::string from, to;
    std::string truth;
    double toleranceMm = 5.0;
};

openvdb::Vec3d triple(const std::string& text, const char* option)
{
    double v[3];
    if (!parseTriple(text, v)) throw CLI::ValidationError(option, "expected X,Y,Z in world millimetres");
    return {v[0], v[1], v[2]};
}

std::vector<openvdb::Vec3d> readTruth(const std::string& path)
{
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) // a pipe would block, a device never end
        throw InputError(path, std::filesystem::exists(path, ec) ? "is not a regular file" : "no such file");
    std::ifstream in(path);
    if (!in) throw InputError(path, "cannot open");
    try {
        const auto j = nlohmann::json::parse(in);
        std::vector<openvdb::Vec3d> out;
        for (const auto& p : j.at("centerline_world_mm"))
            out.emplace_back(p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>());
        if (out.empty()) throw std::invalid_argument("centerline_world_mm is empty");
        return out;
    } catch (const std::exception& e) {
        throw InputError(path, std::string("not a ground-truth JSON with centerline_world_mm: ") + e.what());
    }
}

int runCenterline(const CenterlineArgs& a, Context& ctx)
{
    if (a.from.empty() != a.to.empty()) throw CLI::ValidationError("--from/--to", "give both or neither");
    if (!a.json.empty()) checkWritable(a.json);
    if (a.store) checkWritable(a.asset);
    checkOutputsDistinct({a.asset, a.truth}, {a.json});
    const std::vector<openvdb::Vec3d> truth =
        a.truth.empty() ? std::vector<openvdb::Vec3d>{} : readTruth(a.truth);

    Asset asset = readAsset(a.asset);
    Progress progress(ctx);
    CenterlineOptions o;
    o.stepMm = a.stepMm;
    o.smoothingMm = a.smoothingMm;
    o.centreWeight = a.centreWeight;
    if (!a.from.empty()) {
        o.from = triple(a.from, "--from");
        o.to = triple(a.to, "--to");
    }
    o.interrupter = &progress;
    const auto t0 = std::chrono::steady_clock::now();
    progress.start("centerline");
    const Centerline cl = computeCenterline(*asset.lumen, o);
    progress.end();
    const double seconds = secondsSince(t0);

    std::cout << std::fixed << std::setprecision(2);
    std::cout << "centerline of " << a.asset << ": " << cl.paths.size() << " path(s), step " << cl.stepMm
              << " mm, " << seconds << " s\n";
    for (std::size_t i = 0; i < cl.paths.size(); ++i) {
        const auto& p = cl.paths[i];
        double mean = 0.0, maxR = 0.0;
        for (const auto& q : p) {
            mean += q.radiusMm;
            maxR = std::max(maxR, q.radiusMm);
        }
        mean /= double(std::max<std::size_t>(p.size(), 1));
        std::cout << "  path " << i + 1 << ": length " << p.back().arcLengthMm << " mm, " << p.size()
                  << " points, radius mean " << mean << " max " << maxR << " mm, from ("
                  << p.front().position.x() << ", " << p.front().position.y() << ", "
                  << p.front().position.z() << ") to (" << p.back().position.x() << ", "
                  << p.back().position.y() << ", " << p.back().position.z() << ") mm\n";
    }

    if (!truth.empty()) {
        const CenterlineComparison c = compareCenterlines(cl, truth, a.toleranceMm, asset.lumen.get());
        const openvdb::Vec3d vs = asset.lumen->voxelSize();
        const double voxel = std::min({vs.x(), vs.y(), vs.z()});
        auto both = [&](double mm) {
            std::ostringstream s;
            s << std::fixed << std::setprecision(2) << mm << " mm (" << mm / voxel << " vox)";
            return s.str();
        };
        std::cout << "  vs truth " << a.truth << " (" << truth.size() << " points; 1 vox = " << voxel
                  << " mm):\n"
                  << "    ours -> truth: mean " << both(c.meanToReferenceMm) << ", max "
                  << both(c.maxToReferenceMm) << "\n"
                  << "    truth -> ours: mean " << both(c.meanFromReferenceMm) << ", max "
                  << both(c.maxFromReferenceMm) << "\n"
                  << "    truth covered (within " << a.toleranceMm << " mm): " << 100.0 * c.coveredFraction
                  << " %\n";
        if (c.apartCount > 0) // which line leaves the centre where they part
            std::cout << "    where apart (" << c.apartCount << " truth points): wall clearance truth "
                      << c.apartReferenceClearanceMm << " mm, ours nearest " << c.apartOursClearanceMm
                      << " mm; ours more central at " << c.apartOursMoreCentral << "\n";
    }

    if (!a.json.empty()) {
        const std::string text = centerlineToJson(cl);
        writeAtomically(a.json, [&](const std::string& tmp) {
            std::ofstream out(tmp, std::ios::binary);
            out << text << '\n';
            out.close();
            if (!out) throw OutputError(a.json, "write failed");
        });
        note(ctx, "wrote " + a.json);
    }
    if (a.store) {
        storeCenterline(asset, cl);
        writeAsset(asset, a.asset);
        note(ctx, "stored the centerline in " + a.asset);
    }
    return kOk;
}
} // namespace

void addCenterlineCommand(CLI::App& app, Context& ctx)
{
    auto a = std::make_shared<CenterlineArgs>();
    CLI::App* sub =
        app.add_subcommand("centerline", "Compute the colon centerline and fly-through camera path");
    sub->add_option("asset", a->asset, "Asset (.vdb) written by convert or phantom")->required();
    sub->add_option("--json", a->json, "Write the paths (positions, directions, ups, radii) as JSON");
    sub->add_flag("--store", a->store, "Store the paths in the asset (metadata vdbslab_centerline_v1)");
    sub->add_option("--step", a->stepMm, "Arc-length step between camera positions (mm)")
        ->check(finiteRange(kCenterlineStepMm.lo, kCenterlineStepMm.hi));
    sub->add_option("--smoothing", a->smoothingMm,
                    "Gaussian smoothing sigma (mm of arc length; 0 = 2 voxels)")
        ->check(finiteRange(kCenterlineSmoothingMm.lo, kCenterlineSmoothingMm.hi));
    sub->add_option("--centre-weight", a->centreWeight,
                    "Exponent of the centre penalty (larger = more central)")
        ->check(finiteRange(kCenterlineCentreWeight.lo, kCenterlineCentreWeight.hi));
    sub->add_option("--from", a->from, "Start point X,Y,Z (world RAS mm); with --to, one path between them");
    sub->add_option("--to", a->to, "End point X,Y,Z (world RAS mm)");
    sub->add_option("--truth", a->truth, "Compare with a ground-truth JSON holding centerline_world_mm");
    sub->add_option("--tolerance", a->toleranceMm, "Truth points closer than this count as covered (mm)")
        ->check(finiteRange(0.001, 1e4));
    sub->callback([a, &ctx] { ctx.exitCode = runCenterline(*a, ctx); });
}

} // namespace vdbslab::cli
