// Centerline storage (JSON text in the asset's file metadata, see docs/centerline.md) and the
// comparison with a reference polyline (exact point-to-segment distances, brute force: paths have
// a few thousand points, so O(N M) is milliseconds and needs no spatial index; with the lumen, the
// wall clearance where the lines part).
#include <vdbslab/asset/Asset.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/util/Error.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace vdbslab {

namespace {

using nlohmann::json;
using openvdb::Vec3d;

double rounded(double v, double unit)
{
    return std::round(v / unit) * unit;
}

json vecArray(const Vec3d& v, double unit)
{
    return json::array({rounded(v.x(), unit), rounded(v.y(), unit), rounded(v.z(), unit)});
}

Vec3d readVec(const json& j)
{
    if (!j.is_array() || j.size() != 3) throw std::invalid_argument("expected [x, y, z]");
    return Vec3d(j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>());
}

Vec3d nearestOnSegment(const Vec3d& p, const Vec3d& a, const Vec3d& b)
{
    const Vec3d ab = b - a;
    const double len2 = ab.dot(ab);
    const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    return a + ab * t;
}

struct Nearest
{
    double distance = std::numeric_limits<double>::infinity();
    Vec3d point;
};

/// The point of the polylines nearest to p.
Nearest nearestOnPolylines(const Vec3d& p, const std::vector<std::vector<Vec3d>>& lines)
{
    Nearest best;
    auto consider = [&](const Vec3d& q) {
        const double d = (q - p).length();
        if (d < best.distance) best = {d, q};
    };
    for (const auto& line : lines) {
        if (line.size() == 1) consider(line[0]);
        for (std::size_t i = 1; i < line.size(); ++i) consider(nearestOnSegment(p, line[i - 1], line[i]));
    }
    return best;
}

} // namespace

std::string centerlineToJson(const Centerline& centerline)
{
    json paths = json::array();
    for (const auto& path : centerline.paths) {
        json pos = json::array(), dir = json::array(), up = json::array(), arc = json::array(),
             rad = json::array();
        for (const CameraPathPoint& p : path) {
            pos.push_back(vecArray(p.position, 1e-4));
            dir.push_back(vecArray(p.direction, 1e-6));
            up.push_back(vecArray(p.up, 1e-6));
            arc.push_back(rounded(p.arcLengthMm, 1e-4));
            rad.push_back(rounded(p.radiusMm, 1e-4));
        }
        json jp;
        jp["length_mm"] = path.empty() ? 0.0 : rounded(path.back().arcLengthMm, 1e-4);
        jp["point_count"] = path.size();
        jp["position_mm"] = std::move(pos);
        jp["direction"] = std::move(dir);
        jp["up"] = std::move(up);
        jp["arc_length_mm"] = std::move(arc);
        jp["radius_mm"] = std::move(rad);
        paths.push_back(std::move(jp));
    }
    json j;
    j["format"] = "vdbslab_centerline";
    j["version"] = 1;
    j["space"] = "world RAS millimetres";
    j["step_mm"] = centerline.stepMm;
    j["paths"] = std::move(paths);
    return j.dump(1);
}

Centerline centerlineFromJson(const std::string& text, const std::string& what)
{
    try {
        const json j = json::parse(text);
        if (j.at("format").get<std::string>() != "vdbslab_centerline")
            throw std::invalid_argument("not a vdbslab centerline");
        if (j.at("version").get<int>() > 1) throw std::invalid_argument("newer centerline version");
        Centerline c;
        c.stepMm = j.at("step_mm").get<double>();
        for (const json& jp : j.at("paths")) {
            const json& pos = jp.at("position_mm");
            const json& dir = jp.at("direction");
            const json& up = jp.at("up");
            const json& arc = jp.at("arc_length_mm");
            const json& rad = jp.at("radius_mm");
            const std::size_t n = pos.size();
            if (dir.size() != n || up.size() != n || arc.size() != n || rad.size() != n)
                throw std::invalid_argument("path arrays differ in length");
            std::vector<CameraPathPoint> path(n);
            for (std::size_t i = 0; i < n; ++i) {
                path[i].position = readVec(pos[i]);
                path[i].direction = readVec(dir[i]);
                path[i].up = readVec(up[i]);
                path[i].arcLengthMm = arc[i].get<double>();
                path[i].radiusMm = rad[i].get<double>();
            }
            c.paths.push_back(std::move(path));
        }
        return c;
    } catch (const std::exception& e) {
        throw InputError(what, std::string("malformed centerline: ") + e.what());
    }
}

void storeCenterline(Asset& asset, const Centerline& centerline)
{
    asset.extraMetadata.removeMeta(kCenterlineMetadataKey);
    asset.extraMetadata.insertMeta(kCenterlineMetadataKey,
                                   openvdb::StringMetadata(centerlineToJson(centerline)));
}

std::optional<Centerline> loadCenterline(const Asset& asset)
{
    if (!asset.extraMetadata[kCenterlineMetadataKey]) return std::nullopt;
    const auto text = asset.extraMetadata.getMetadata<openvdb::StringMetadata>(kCenterlineMetadataKey);
    if (!text) throw InputError(asset.source, std::string(kCenterlineMetadataKey) + " is not a string");
    return centerlineFromJson(text->value(), asset.source + " (" + kCenterlineMetadataKey + ")");
}

CenterlineComparison compareCenterlines(const Centerline& centerline, const std::vector<Vec3d>& reference,
                                        double toleranceMm, const openvdb::BoolGrid* lumen, bool threaded)
{
    CenterlineComparison r;
    std::vector<std::vector<Vec3d>> ours;
    std::size_t ourCount = 0;
    for (const auto& path : centerline.paths) {
        std::vector<Vec3d> line;
        for (const CameraPathPoint& p : path) line.push_back(p.position);
        ourCount += line.size();
        if (!line.empty()) ours.push_back(std::move(line));
    }
    if (ourCount == 0 || reference.empty()) return r;

    const std::vector<std::vector<Vec3d>> ref{reference};
    for (const auto& line : ours)
        for (const Vec3d& p : line) {
            const double d = nearestOnPolylines(p, ref).distance;
            r.meanToReferenceMm += d;
            r.maxToReferenceMm = std::max(r.maxToReferenceMm, d);
        }
    r.meanToReferenceMm /= double(ourCount);

    std::size_t covered = 0;
    std::vector<Vec3d> apart, apartNearest; // where the lines part, and our nearest points there
    for (const Vec3d& p : reference) {
        const Nearest n = nearestOnPolylines(p, ours);
        r.meanFromReferenceMm += n.distance;
        r.maxFromReferenceMm = std::max(r.maxFromReferenceMm, n.distance);
        if (n.distance <= toleranceMm)
            ++covered;
        else
            apart.push_back(p), apartNearest.push_back(n.point);
    }
    r.meanFromReferenceMm /= double(reference.size());
    r.coveredFraction = double(covered) / double(reference.size());
    if (lumen && !apart.empty()) {
        r.apartCount = apart.size();
        apart.insert(apart.end(), apartNearest.begin(), apartNearest.end()); // one transform for both
        const std::vector<double> clearance = wallClearanceMm(*lumen, apart, threaded);
        for (std::size_t k = 0; k < r.apartCount; ++k) {
            const double theirs = clearance[k], mine = clearance[r.apartCount + k];
            r.apartReferenceClearanceMm += theirs;
            r.apartOursClearanceMm += mine;
            if (mine > theirs) ++r.apartOursMoreCentral;
        }
        r.apartReferenceClearanceMm /= double(r.apartCount);
        r.apartOursClearanceMm /= double(r.apartCount);
    }
    return r;
}

std::vector<CameraPathPoint> resamplePath(const std::vector<CameraPathPoint>& path, int count)
{
    std::vector<CameraPathPoint> out;
    if (path.empty() || count < 1) return out;
    const double length = path.back().arcLengthMm;
    std::size_t j = 0;
    for (int f = 0; f < count; ++f) {
        const double s = count == 1 ? 0.5 * length : length * f / (count - 1);
        while (j + 1 < path.size() && path[j + 1].arcLengthMm < s) ++j;
        const CameraPathPoint& a = path[j];
        const CameraPathPoint& b = path[std::min(j + 1, path.size() - 1)];
        const double span = b.arcLengthMm - a.arcLengthMm;
        const double w = span > 0.0 ? std::clamp((s - a.arcLengthMm) / span, 0.0, 1.0) : 0.0;
        CameraPathPoint p;
        p.position = a.position + w * (b.position - a.position);
        p.direction = (a.direction + w * (b.direction - a.direction)).unitSafe();
        p.up = (a.up + w * (b.up - a.up)).unitSafe();
        p.arcLengthMm = s;
        p.radiusMm = a.radiusMm + w * (b.radiusMm - a.radiusMm);
        out.push_back(p);
    }
    return out;
}

} // namespace vdbslab
