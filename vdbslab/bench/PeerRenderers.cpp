// vdbslab: timing peers (see include/vdbslab/bench/PeerRenderers.h). The peers are other
// programs, so they run as child processes (popen) and report their own per-frame times; their
// start-up, file reading and image writing are not counted against them.
#include <vdbslab/bench/PeerRenderers.h>

#include <vdbslab/asset/Asset.h>

#include <openvdb/tools/Dense.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#ifndef VDBSLAB_SOURCE_DIR
#define VDBSLAB_SOURCE_DIR ""
#endif

namespace vdbslab {

namespace {

/// Runs a shell command; stdout and stderr together, and whether it exited with 0.
std::string runCapture(const std::string& command, bool& ok)
{
    std::string out;
    ok = false;
    FILE* p = popen((command + " 2>&1").c_str(), "r");
    if (!p) return out;
    std::array<char, 4096> buf;
    while (std::fgets(buf.data(), int(buf.size()), p)) out += buf.data();
    ok = pclose(p) == 0;
    return out;
}

/// Single-quoted for the shell (paths come from users).
std::string quoted(const std::string& s)
{
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

bool onPath(const std::string& program)
{
    bool ok = false;
    runCapture("command -v " + program, ok);
    return ok;
}

std::string vec(const openvdb::Vec3d& v)
{
    std::ostringstream s;
    s.precision(10);
    s << v[0] << "," << v[1] << "," << v[2];
    return s.str();
}

double median(std::vector<double> v)
{
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

std::string lastLines(const std::string& text, std::size_t n = 3)
{
    std::size_t start = text.size();
    for (std::size_t k = 0; k <= n && start > 0; ++k) {
        const std::size_t nl = text.rfind('\n', start - 1);
        if (nl == std::string::npos) {
            start = 0;
            break;
        }
        start = nl;
    }
    std::string s = text.substr(start < text.size() && text[start] == '\n' ? start + 1 : start);
    std::replace(s.begin(), s.end(), '\n', ' ');
    return s.empty() ? "no output" : s;
}

} // namespace

PeerTiming timeVdbRender(const std::string& assetPath, const std::vector<Camera>& cameras,
                         const PeerSettings& st)
{
    PeerTiming t;
    t.name = "vdb_render";
    if (!onPath("vdb_render")) {
        t.note = "not installed (Debian libopenvdb-tools)";
        return t;
    }
    const std::string out = (std::filesystem::path(st.workDir) / "vdb_render.png").string();
    for (const Camera& c : cameras) {
        std::ostringstream cmd;
        const openvdb::Vec3d look = c.eye + c.direction;
        cmd << "vdb_render " << quoted(assetPath) << " " << quoted(out) << " -res " << c.width << "x"
            << c.height << " -camera persp -translate " << vec(c.eye) << " -lookat " << vec(look) << " -up "
            << vec(c.up) << " -fov " << c.fovYDegrees << " -step " << st.stepVoxels << " -name density -cpus "
            << st.threads << " -v";
        bool ok = false;
        const std::string log = runCapture(cmd.str(), ok);
        // "... completed in X sec" follows reading and then ray-tracing: the last one is the render.
        const std::size_t pos = log.rfind("completed in ");
        if (!ok || pos == std::string::npos || log.find("ray-tracing") == std::string::npos) {
            t.note = "failed: " + lastLines(log);
            t.ms.clear();
            return t;
        }
        t.ms.push_back(1e3 * std::atof(log.c_str() + pos + 13));
        t.note = "its own ray-tracing time";
    }
    t.ran = !t.ms.empty();
    t.medianMs = median(t.ms);
    return t;
}

PeerTiming timeVtk(const Asset& asset, const TransferFunction& tf, const ShadingParameters& shading,
                   const std::vector<Camera>& cameras, const PeerSettings& st)
{
    PeerTiming t;
    t.name = "VTK fixed-point CPU mapper";
    const std::string script = st.vtkScript.empty() ? findVtkPeerScript() : st.vtkScript;
    if (script.empty() || !std::filesystem::exists(script)) {
        t.note = "benchmarks/vtk_peer.py not found (set VDBSLAB_VTK_PEER)";
        return t;
    }
    if (!onPath("xvfb-run") || !std::filesystem::exists("/usr/bin/python3")) {
        t.note = "needs xvfb-run and /usr/bin/python3 with python3-vtk9";
        return t;
    }
    if (!asset.density || cameras.empty() || asset.dims.x() <= 0) {
        t.note = "no density grid, dims or cameras";
        return t;
    }
    const openvdb::math::Mat4d m = asset.density->transform().baseMap()->getAffineMap()->getMat4();
    const double offDiagonal = std::abs(m(0, 1)) + std::abs(m(0, 2)) + std::abs(m(1, 0)) + std::abs(m(1, 2)) +
                               std::abs(m(2, 0)) + std::abs(m(2, 1));
    if (!(offDiagonal < 1e-9 && m(0, 0) > 0 && m(1, 1) > 0 && m(2, 2) > 0)) {
        t.note = "skipped: the transform is not axis-aligned with positive spacing";
        return t;
    }
    const std::filesystem::path dir(st.workDir);
    const std::string raw = (dir / "vtk-volume.f32").string(), scene = (dir / "vtk-scene.json").string();
    {
        const openvdb::CoordBBox box(openvdb::Coord(0), asset.dims - openvdb::Coord(1));
        openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box); // x fastest, as VTK
        openvdb::tools::copyToDense(*asset.density, dense);
        std::ofstream f(raw, std::ios::binary);
        f.write(reinterpret_cast<const char*>(dense.data()),
                std::streamsize(dense.valueCount() * sizeof(float)));
        if (!f.flush()) {
            t.note = "cannot write " + raw;
            return t;
        }
    }
    const double voxelMm = std::min({m(0, 0), m(1, 1), m(2, 2)});
    nlohmann::json j = {{"raw", raw},
                        {"dims", {asset.dims.x(), asset.dims.y(), asset.dims.z()}},
                        {"spacing", {m(0, 0), m(1, 1), m(2, 2)}},
                        {"origin", {m(3, 0), m(3, 1), m(3, 2)}},
                        {"width", cameras[0].width},
                        {"height", cameras[0].height},
                        {"fov", cameras[0].fovYDegrees},
                        {"step_mm", st.stepVoxels * voxelMm},
                        {"opacity_unit_mm", tf.referenceStepVoxels() * voxelMm},
                        {"ambient", shading.ambient},
                        {"diffuse", shading.diffuse},
                        {"specular", shading.specular},
                        {"shininess", shading.shininess},
                        {"threads", st.threads}};
    for (const TransferPoint& p : tf.points()) j["tf"].push_back({p.hu, p.r, p.g, p.b, p.a});
    for (const Camera& c : cameras) {
        const openvdb::Vec3d look = c.eye + c.direction;
        j["cameras"].push_back({{"eye", {c.eye[0], c.eye[1], c.eye[2]}},
                                {"lookat", {look[0], look[1], look[2]}},
                                {"up", {c.up[0], c.up[1], c.up[2]}}});
    }
    std::ofstream(scene) << j.dump() << "\n";
    bool ok = false;
    const std::string log = runCapture("xvfb-run -a /usr/bin/python3 " + quoted(script) + " " +
                                           quoted(scene) + " " + quoted((dir / "vtk.png").string()),
                                       ok);
    std::error_code ec;
    std::filesystem::remove(raw, ec);
    std::filesystem::remove(scene, ec);
    const std::size_t brace = log.rfind("{\"peer\"");
    if (!ok || brace == std::string::npos) {
        t.note = "failed: " + lastLines(log);
        return t;
    }
    try {
        const nlohmann::json r = nlohmann::json::parse(log.substr(brace, log.find('\n', brace) - brace));
        t.ms = r.at("per_camera_ms").get<std::vector<double>>();
        t.cpuMsPerFrame = r.at("cpu_ms_per_frame").get<double>();
        t.note = "VTK " + r.at("vtk").get<std::string>();
    } catch (const std::exception& e) {
        t.note = std::string("unreadable report: ") + e.what();
        return t;
    }
    t.ran = !t.ms.empty();
    t.medianMs = median(t.ms);
    return t;
}

std::string findVtkPeerScript()
{
    if (const char* env = std::getenv("VDBSLAB_VTK_PEER")) return env;
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (!ec) {
        const std::filesystem::path installed = exe.parent_path().parent_path() / "share/vdbslab/vtk_peer.py";
        if (std::filesystem::exists(installed, ec)) return installed.string();
    }
    const std::filesystem::path source = std::filesystem::path(VDBSLAB_SOURCE_DIR) / "benchmarks/vtk_peer.py";
    if (*VDBSLAB_SOURCE_DIR && std::filesystem::exists(source, ec)) return source.string();
    return {};
}

} // namespace vdbslab
