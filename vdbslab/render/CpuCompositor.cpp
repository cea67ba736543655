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
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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

typedef float F4 __attribute__((vector_size(16)));

/// Premultiplied RGBA8 texel -> 4 floats in [0, 255] (the byte widening in SSE2 where there is
/// one: per-lane scalar conversions were a sixth of the compositor's time).
inline F4 unpack(std::uint32_t c)
{
#if defined(__SSE2__)
    const __m128i zero = _mm_setzero_si128();
    return F4(_mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_unpacklo_epi8(_mm_cvtsi32_si128(int(c)), zero), zero)));
#else
    return F4{float(c & 0xff), float((c >> 8) & 0xff), float((c >> 16) & 0xff), float(c >> 24)};
#endif
}

/// Two adjacent texels p[0], p[1] (one 8-byte load where SSE2 is there).
inline void unpackPair(const std::uint32_t* p, F4& a, F4& b)
{
#if defined(__SSE2__)
    const __m128i zero = _mm_setzero_si128();
    const __m128i w = _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)), zero);
    a = F4(_mm_cvtepi32_ps(_mm_unpacklo_epi16(w, zero)));
    b = F4(_mm_cvtepi32_ps(_mm_unpackhi_epi16(w, zero)));
#else
    a = unpack(p[0]), b = unpack(p[1]);
#endif
}

/// floor(x) for x already in a range well inside int.
inline int floorInRange(float x)
{
    const int i = int(x);
    return i - (x < float(i) ? 1 : 0);
}

/// Bilinear fetch with clamped edges, texel centres at k + 0.5 (as GL_LINEAR, CLAMP_TO_EDGE), in
/// [0, 1]. Coordinates beyond [-1, size] read the edge texel twice, so clamping them there first
/// changes nothing but keeps the integer conversion defined (and a NaN coordinate reads texel 0).
inline F4 fetch(const SlabImage& img, float s, float t)
{
    const int w = img.proj.width, h = img.proj.height;
    const float x = std::min(float(w), std::max(-1.0f, s - 0.5f));
    const float y = std::min(float(h), std::max(-1.0f, t - 0.5f));
    const int ix = floorInRange(x), iy = floorInRange(y);
    const float ax = x - float(ix), ay = y - float(iy);
    const int y0 = std::max(iy, 0), y1 = std::min(iy + 1, h - 1);
    const std::uint32_t* row0 = img.rgba.data() + std::size_t(y0) * w;
    const std::uint32_t* row1 = img.rgba.data() + std::size_t(y1) * w;
    F4 c00, c10, c01, c11;
    if (ix >= 0 && ix + 1 < w) {
        unpackPair(row0 + ix, c00, c10), unpackPair(row1 + ix, c01, c11);
    } else {
        const int x0 = std::max(ix, 0), x1 = std::min(ix + 1, w - 1);
        c00 = unpack(row0[x0]), c10 = unpack(row0[x1]), c01 = unpack(row1[x0]), c11 = unpack(row1[x1]);
    }
    const F4 top = c00 + ax * (c10 - c00), bottom = c01 + ax * (c11 - c01);
    return (top + ay * (bottom - top)) * (1.0f / 255.0f);
}

/// One triangle's fragments inside the pixel rectangle [px0, px1) x [py0, py1) of a tile, blended
/// under what `out` holds; returns the fragments fetched.
///
/// Coverage is each pixel centre's edge functions E_k = A_k x + (B_k y + C_k) with the top-left
/// rule: the edge shared by two triangles gives exactly negated values in both (negation is exact
/// in IEEE arithmetic), so its pixels are blended exactly once. Each row only visits the span the
/// edges allow, widened by a pixel so that rounding of the span never drops a covered centre.
/// The perspective-correct attributes 1/z, s/z, t/z are planes in screen space, evaluated from
/// the first vertex (no accumulated rounding along a row).
std::uint64_t rasterize(const ScreenTriangle& t, const SlabImage& img, const CameraMap& cam, double sxScale,
                        double syScale, float termination, int px0, int py0, int px1, int py1, Image& out)
{
    float area = (t.x[1] - t.x[0]) * (t.y[2] - t.y[0]) - (t.y[1] - t.y[0]) * (t.x[2] - t.x[0]);
    // Orient counter-clockwise in a y-down frame (positive area) by swapping two vertices.
    int i0 = 0, i1 = 1, i2 = 2;
    if (area < 0) std::swap(i1, i2), area = -area;
    const float X[3] = {t.x[i0], t.x[i1], t.x[i2]}, Y[3] = {t.y[i0], t.y[i1], t.y[i2]};
    const int x0 = std::max(px0, int(std::floor(std::min({X[0], X[1], X[2]}))));
    const int x1 = std::min(px1 - 1, int(std::ceil(std::max({X[0], X[1], X[2]}))));
    const int y0 = std::max(py0, int(std::floor(std::min({Y[0], Y[1], Y[2]}))));
    const int y1 = std::min(py1 - 1, int(std::ceil(std::max({Y[0], Y[1], Y[2]}))));
    if (x0 > x1 || y0 > y1) return 0;
    // Edge k is opposite vertex k: E_k(p) = (b - a) x (p - a) with (a, b) = (v[k+1], v[k+2]).
    float A[3], B[3], C[3], invA[3];
    bool topLeft[3];
    for (int k = 0; k < 3; ++k) {
        const int a = (k + 1) % 3, b = (k + 2) % 3;
        A[k] = Y[a] - Y[b], B[k] = X[b] - X[a];
        C[k] = X[a] * Y[b] - X[b] * Y[a];
        topLeft[k] = (A[k] == 0.0f && B[k] < 0.0f) || A[k] > 0.0f;
        invA[k] = A[k] != 0.0f ? 1.0f / A[k] : 0.0f;
    }
    // Attribute planes f(x, y) = f0 + fx (x - X0) + fy (y - Y0), in double from the vertices.
    const int idx[3] = {i0, i1, i2};
    double plane[3][3]; // per attribute (1/z, s/z, t/z): f0, fx, fy
    {
        const double dx1 = double(X[1]) - X[0], dy1 = double(Y[1]) - Y[0], dx2 = double(X[2]) - X[0],
                     dy2 = double(Y[2]) - Y[0];
        const double inv = 1.0 / (dx1 * dy2 - dy1 * dx2);
        const float* attr[3] = {t.iz, t.sz, t.tz};
        for (int n = 0; n < 3; ++n) {
            const double f0 = attr[n][idx[0]], f1 = double(attr[n][idx[1]]) - f0,
                         f2 = double(attr[n][idx[2]]) - f0;
            plane[n][0] = f0, plane[n][1] = (f1 * dy2 - f2 * dy1) * inv,
            plane[n][2] = (f2 * dx1 - f1 * dx2) * inv;
        }
    }
    const float fxIz = float(plane[0][1]), fxSz = float(plane[1][1]), fxTz = float(plane[2][1]);
    const int W = cam.width;
    const float invSx = float(1.0 / sxScale), invSy = float(1.0 / syScale), halfW = float(cam.halfW),
                halfH = float(cam.halfH);
    std::uint64_t frags = 0;
    for (int y = y0; y <= y1; ++y) {
        const float py = float(y) + 0.5f;
        float r[3];
        float lo = float(x0), hi = float(x1);
        bool empty = false;
        for (int k = 0; k < 3; ++k) {
            r[k] = B[k] * py + C[k];
            if (A[k] == 0.0f) {
                empty = empty || !(r[k] > 0.0f || (r[k] == 0.0f && topLeft[k]));
                continue;
            }
            const float xs = -r[k] * invA[k] - 0.5f; // pixel whose centre lies on the edge (+-1e-4)
            if (A[k] > 0.0f)
                lo = std::max(lo, std::floor(xs) - 1.0f); // NaN leaves the bound as it is
            else
                hi = std::min(hi, std::ceil(xs) + 1.0f);
        }
        if (empty || lo > hi) continue;
        const int xl = int(lo), xr = int(hi);
        // Attributes at (x0 + 0.5, py) relative to the first vertex.
        const double dyv = double(py) - Y[0], dxv = double(xl) + 0.5 - X[0];
        const float rowIz = float(plane[0][0] + plane[0][2] * dyv + plane[0][1] * dxv);
        const float rowSz = float(plane[1][0] + plane[1][2] * dyv + plane[1][1] * dxv);
        const float rowTz = float(plane[2][0] + plane[2][2] * dyv + plane[2][1] * dxv);
        const float ny = halfH - py * invSy, ny2 = ny * ny;
        float* row = out.rgba.data() + 4 * (std::size_t(y) * W);
        float* drow = out.depth.data() + std::size_t(y) * W;
        for (int x = xl; x <= xr; ++x) {
            float* dst = row + 4 * x;
            if (dst[3] >= termination) continue;
            const float px = float(x) + 0.5f;
            bool in = true; // bitwise, not short-circuit: edge pixels mispredict
            for (int k = 0; k < 3; ++k) {
                const float e = A[k] * px + r[k];
                in &= (e > 0.0f) | ((e == 0.0f) & topLeft[k]);
            }
            if (!in) continue;
            const float dx = float(x - xl);
            const float iz = rowIz + fxIz * dx;
            const float zz = 1.0f / iz;
            const F4 src = fetch(img, (rowSz + fxSz * dx) * zz, (rowTz + fxTz * dx) * zz);
            ++frags;
            // Distance along the pixel's ray from the eye (perspective), as the reference, at the
            // first fragment of non-zero opacity; a select, since transparent texels come in
            // patches that mispredict. A zero texel blends as a no-op (d + 0 = d).
            const float nx = px * invSx - halfW;
            const float hit = cam.ortho ? zz : zz * std::sqrt(1.0f + nx * nx + ny2);
            drow[x] = drow[x] == Image::kNoHit && src[3] > 0.0f ? hit : drow[x];
            F4 d;
            std::memcpy(&d, dst, sizeof(d));
            d += (1.0f - d[3]) * src;
            std::memcpy(dst, &d, sizeof(d));
        }
    }
    return frags;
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
    // Not `out = front ? *front : Image(W, H)`: that conditional is a const prvalue, which
    // copy-assigns 5 MB per 512^2 frame (a third of the compositor's time).
    if (front)
        out = *front;
    else
        out = Image(W, H);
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
            frags += rasterize(t, *items[t.item].image, cam, sxScale, syScale, termination, px0, py0, px1,
                               py1, out);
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
