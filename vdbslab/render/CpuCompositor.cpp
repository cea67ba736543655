// vdbslab (internal): the CPU compositor, a tiled sort-middle rasterizer (Molnar et al. 1994):
// triangles are clipped at the near plane, projected and binned to 32x32 pixel tiles in draw
// order, then the tiles are rasterized in parallel (TBB), each tile's pixels receiving their
// fragments in exactly the global order. Hand-written because Mesa's llvmpipe draws only 1-2 M
// triangles/s on these machines (issue 5); edge functions with the top-left fill rule (Pineda
// 1988) so shared mesh edges are blended exactly once, perspective-correct attributes.
#include "render/Compositor.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace vdbslab::render_detail {

CameraMap makeCameraMap(const Camera& camera, const openvdb::math::Transform& xf, double voxelMm)
{
    camera.validate();
    openvdb::Vec3d f, r, u;
    camera.basis(f, r, u);
    const openvdb::Vec3d o = xf.indexToWorld(openvdb::Vec3d(0.0));
    const openvdb::Vec3d e[3] = {xf.indexToWorld(openvdb::Vec3d(1, 0, 0)) - o,
                                 xf.indexToWorld(openvdb::Vec3d(0, 1, 0)) - o,
                                 xf.indexToWorld(openvdb::Vec3d(0, 0, 1)) - o};
    const openvdb::Vec3d rel = o - camera.eye;
    const openvdb::Vec3d rows[3] = {r, u, f};
    CameraMap m;
    for (int i = 0; i < 3; ++i) {
        for (int k = 0; k < 3; ++k) m.A[i][k] = rows[i].dot(e[k]);
        m.b[i] = rows[i].dot(rel);
    }
    m.ortho = camera.orthographic;
    m.width = camera.width, m.height = camera.height;
    const double aspect = double(camera.width) / camera.height;
    m.halfH =
        camera.orthographic ? 0.5 * camera.orthoHeightMm : std::tan(0.5 * camera.fovYDegrees * M_PI / 180.0);
    m.halfW = m.halfH * aspect;
    m.zNear = std::max(camera.nearMm, 1e-3 * voxelMm);
    return m;
}

namespace {

constexpr int kTile = 32;

/// A vertex after clipping: camera space and texel coordinates.
struct ClipVertex
{
    double x, y, z, s, t;
};

/// A projected triangle ready to rasterize.
struct ScreenTriangle
{
    float x[3], y[3];          ///< pixels
    float iz[3], sz[3], tz[3]; ///< 1/z, s/z, t/z (ortho: 1, s, t)
    std::uint32_t item;
};

ClipVertex lerp(const ClipVertex& a, const ClipVertex& b, double t)
{
    return {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.z + t * (b.z - a.z), a.s + t * (b.s - a.s),
            a.t + t * (b.t - a.t)};
}

inline void unpack(std::uint32_t c, float* out)
{
    constexpr float k = 1.0f / 255.0f;
    out[0] = float(c & 0xff) * k, out[1] = float((c >> 8) & 0xff) * k;
    out[2] = float((c >> 16) & 0xff) * k, out[3] = float(c >> 24) * k;
}

/// Bilinear fetch with clamped edges, texel centres at k + 0.5 (as GL_LINEAR, CLAMP_TO_EDGE).
inline void fetch(const SlabImage& img, float s, float t, float* out)
{
    const int w = img.proj.width, h = img.proj.height;
    const float x = s - 0.5f, y = t - 0.5f;
    const float fx0 = std::floor(x), fy0 = std::floor(y);
    const float ax = x - fx0, ay = y - fy0;
    const int x0 = std::clamp(int(fx0), 0, w - 1), x1 = std::clamp(int(fx0) + 1, 0, w - 1);
    const int y0 = std::clamp(int(fy0), 0, h - 1), y1 = std::clamp(int(fy0) + 1, 0, h - 1);
    const std::uint32_t* row0 = img.rgba.data() + std::size_t(y0) * w;
    const std::uint32_t* row1 = img.rgba.data() + std::size_t(y1) * w;
    float c00[4], c10[4], c01[4], c11[4];
    unpack(row0[x0], c00), unpack(row0[x1], c10), unpack(row1[x0], c01), unpack(row1[x1], c11);
    for (int i = 0; i < 4; ++i) {
        const float top = c00[i] + ax * (c10[i] - c00[i]), bottom = c01[i] + ax * (c11[i] - c01[i]);
        out[i] = top + ay * (bottom - top);
    }
}

} // namespace

struct CpuCompositor::State
{
    std::vector<ScreenTriangle> tris;
    std::vector<std::vector<std::uint32_t>> bins;
    std::vector<std::uint64_t> tileFragments;
};

CpuCompositor::CpuCompositor() : mState(std::make_unique<State>()) {}
CpuCompositor::~CpuCompositor() = default;

void CpuCompositor::composite(const CameraMap& cam, const std::vector<DrawItem>& items, float termination,
                              bool threaded, Image& out, CompositeStats& stats, const Image* front)
{
    State& st = *mState;
    const int W = cam.width, H = cam.height;
    if (front && (front->width != W || front->height != H))
        throw Error("CPU compositor: front image size differs");
    out = front ? *front : Image(W, H);
    const int ntx = (W + kTile - 1) / kTile, nty = (H + kTile - 1) / kTile;
    st.bins.resize(std::size_t(ntx) * nty);
    for (auto& b : st.bins) b.clear();
    st.tris.clear();

    // Geometry: clip at z = zNear, project, bin. Sequential: the bins must keep the draw order.
    const double sxScale = 0.5 * W / cam.halfW, syScale = 0.5 * H / cam.halfH;
    std::vector<openvdb::Vec3d> camPos;
    auto emit = [&](const ClipVertex* v, std::uint32_t item) {
        ScreenTriangle t;
        t.item = item;
        for (int k = 0; k < 3; ++k) {
            const double iz = cam.ortho ? 1.0 : 1.0 / v[k].z;
            t.x[k] = float((v[k].x * iz + cam.halfW) * sxScale);
            t.y[k] = float((cam.halfH - v[k].y * iz) * syScale);
            t.iz[k] = float(iz), t.sz[k] = float(v[k].s * iz), t.tz[k] = float(v[k].t * iz);
        }
        const float area = (t.x[1] - t.x[0]) * (t.y[2] - t.y[0]) - (t.y[1] - t.y[0]) * (t.x[2] - t.x[0]);
        if (!(std::abs(area) > 1e-12f)) return; // degenerate or not finite
        const float x0 = std::min({t.x[0], t.x[1], t.x[2]}), x1 = std::max({t.x[0], t.x[1], t.x[2]});
        const float y0 = std::min({t.y[0], t.y[1], t.y[2]}), y1 = std::max({t.y[0], t.y[1], t.y[2]});
        if (x1 < 0.0f || y1 < 0.0f || x0 > float(W) || y0 > float(H)) return;
        const int bx0 = std::max(0, int(x0) / kTile),
                  bx1 = std::min(ntx - 1, int(std::min(x1, float(W))) / kTile);
        const int by0 = std::max(0, int(y0) / kTile),
                  by1 = std::min(nty - 1, int(std::min(y1, float(H))) / kTile);
        const std::uint32_t id = std::uint32_t(st.tris.size());
        st.tris.push_back(t);
        for (int by = by0; by <= by1; ++by)
            for (int bx = bx0; bx <= bx1; ++bx) st.bins[std::size_t(by) * ntx + bx].push_back(id);
    };
    for (std::uint32_t it = 0; it < items.size(); ++it) {
        const DrawItem& d = items[it];
        const WarpMesh& m = *d.mesh;
        camPos.resize(m.position.size());
        for (std::size_t i = 0; i < m.position.size(); ++i) camPos[i] = cam.toCamera(m.position[i]);
        for (std::uint32_t k = 0; k < d.triangles; ++k) {
            const std::uint32_t tri = d.order[k];
            ClipVertex v[3];
            int inside = 0;
            for (int c = 0; c < 3; ++c) {
                const std::uint32_t vi = m.triangles[3 * tri + std::uint32_t(c)];
                const openvdb::Vec3d& p = camPos[vi];
                v[c] = {p[0], p[1], p[2], m.texel[vi][0], m.texel[vi][1]};
                inside += p[2] >= cam.zNear ? 1 : 0;
            }
            ++stats.triangles;
            if (inside == 3) {
                emit(v, it);
                continue;
            }
            if (inside == 0) continue;
            // Sutherland-Hodgman against z = zNear: a triangle or a quad (two triangles).
            ClipVertex poly[4];
            int n = 0;
            for (int c = 0; c < 3; ++c) {
                const ClipVertex &a = v[c], &b = v[(c + 1) % 3];
                const bool ain = a.z >= cam.zNear, bin = b.z >= cam.zNear;
                if (ain) poly[n++] = a;
                if (ain != bin) poly[n++] = lerp(a, b, (cam.zNear - a.z) / (b.z - a.z));
            }
            emit(poly, it);
            if (n == 4) {
                const ClipVertex second[3] = {poly[0], poly[2], poly[3]};
                emit(second, it);
            }
        }
    }

    // Rasterization, one tile per task.
    st.tileFragments.assign(st.bins.size(), 0);
    auto tileBody = [&](std::size_t tile) {
        const int tx = int(tile) % ntx, ty = int(tile) / ntx;
        const int px0 = tx * kTile, py0 = ty * kTile, px1 = std::min(W, px0 + kTile),
                  py1 = std::min(H, py0 + kTile);
        std::uint64_t frags = 0;
        for (const std::uint32_t id : st.bins[tile]) {
            const ScreenTriangle& t = st.tris[id];
            const SlabImage& img = *items[t.item].image;
            float area = (t.x[1] - t.x[0]) * (t.y[2] - t.y[0]) - (t.y[1] - t.y[0]) * (t.x[2] - t.x[0]);
            // Orient counter-clockwise in a y-down frame (positive area) by swapping two vertices.
            int i0 = 0, i1 = 1, i2 = 2;
            if (area < 0) std::swap(i1, i2), area = -area;
            const float X[3] = {t.x[i0], t.x[i1], t.x[i2]}, Y[3] = {t.y[i0], t.y[i1], t.y[i2]};
            const float IZ[3] = {t.iz[i0], t.iz[i1], t.iz[i2]}, SZ[3] = {t.sz[i0], t.sz[i1], t.sz[i2]},
                        TZ[3] = {t.tz[i0], t.tz[i1], t.tz[i2]};
            const int x0 = std::max(px0, int(std::floor(std::min({X[0], X[1], X[2]}))));
            const int x1 = std::min(px1 - 1, int(std::ceil(std::max({X[0], X[1], X[2]}))));
            const int y0 = std::max(py0, int(std::floor(std::min({Y[0], Y[1], Y[2]}))));
            const int y1 = std::min(py1 - 1, int(std::ceil(std::max({Y[0], Y[1], Y[2]}))));
            if (x0 > x1 || y0 > y1) continue;
            // Edge k is opposite vertex k: E_k(p) = (b - a) x (p - a) with (a, b) = (v[k+1], v[k+2]).
            float A[3], B[3], C[3];
            bool topLeft[3];
            for (int k = 0; k < 3; ++k) {
                const int a = (k + 1) % 3, b = (k + 2) % 3;
                A[k] = Y[a] - Y[b], B[k] = X[b] - X[a];
                C[k] = X[a] * Y[b] - X[b] * Y[a];
                // Top edge: horizontal, going right in y-down CCW... left edge: going up.
                topLeft[k] = (A[k] == 0.0f && B[k] < 0.0f) || A[k] > 0.0f;
            }
            const float inv = 1.0f / area;
            for (int y = y0; y <= y1; ++y) {
                const float py = float(y) + 0.5f;
                float* row = out.rgba.data() + 4 * (std::size_t(y) * W);
                float* drow = out.depth.data() + std::size_t(y) * W;
                for (int x = x0; x <= x1; ++x) {
                    const float px = float(x) + 0.5f;
                    float e[3];
                    bool in = true;
                    for (int k = 0; k < 3; ++k) {
                        e[k] = A[k] * px + B[k] * py + C[k];
                        in = in && (e[k] > 0.0f || (e[k] == 0.0f && topLeft[k]));
                    }
                    if (!in) continue;
                    float* dst = row + 4 * x;
                    if (dst[3] >= termination) continue;
                    const float b0 = e[0] * inv, b1 = e[1] * inv, b2 = e[2] * inv;
                    const float iz = b0 * IZ[0] + b1 * IZ[1] + b2 * IZ[2];
                    const float zz = 1.0f / iz;
                    const float s = (b0 * SZ[0] + b1 * SZ[1] + b2 * SZ[2]) * zz;
                    const float tt = (b0 * TZ[0] + b1 * TZ[1] + b2 * TZ[2]) * zz;
                    float src[4];
                    fetch(img, s, tt, src);
                    ++frags;
                    if (src[3] <= 0.0f && src[0] <= 0.0f && src[1] <= 0.0f && src[2] <= 0.0f) continue;
                    if (drow[x] == Image::kNoHit && src[3] > 0.0f) {
                        // Distance along the pixel's ray from the eye (perspective), as the reference.
                        const double nx = (double(px) / sxScale - cam.halfW),
                                     ny = (cam.halfH - double(py) / syScale);
                        drow[x] = cam.ortho ? zz : float(double(zz) * std::sqrt(1.0 + nx * nx + ny * ny));
                    }
                    const float tr = 1.0f - dst[3];
                    dst[0] += tr * src[0], dst[1] += tr * src[1], dst[2] += tr * src[2],
                        dst[3] += tr * src[3];
                }
            }
        }
        st.tileFragments[tile] = frags;
    };
    if (threaded) {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, st.bins.size(), 1),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                              for (std::size_t t = r.begin(); t != r.end(); ++t) tileBody(t);
                          });
    } else {
        for (std::size_t t = 0; t < st.bins.size(); ++t) tileBody(t);
    }
    for (std::uint64_t f : st.tileFragments) stats.fragments += f;
}

} // namespace vdbslab::render_detail
