// vdbslab (internal): the CPU compositor, a tiled sort-middle rasterizer (Molnar et al. 1994):
// runs of triangles (chunks) are clipped at the near plane, projected, set up and binned to
// 32x32 pixel tiles in parallel, then the tiles are rasterized in parallel (TBB), each walking
// the chunks in draw order so that its pixels receive their fragments in exactly the global
// order, and stopping once all its pixels reached the termination alpha. Hand-written because
// Mesa's llvmpipe draws only 1-2 M triangles/s on these machines (issue 5); edge functions with
// the top-left fill rule (Pineda 1988) so shared mesh edges are blended exactly once,
// perspective-correct attributes.
#include "render/Compositor.h"
#include "render/SpecularPower.h"
#include "util/ParallelFor.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

// Rasterizing is the frame's hot loop. Built a second time for AVX2 (VEX three-operand forms,
// SSE4.1 rounding, minimum and maximum) it is faster with the same bits: FMA, which would round
// differently, is not enabled. The dynamic loader picks the clone the CPU runs (ifunc), so the
// library still runs on every x86-64.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__ELF__)
#define VDBSLAB_HOT_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define VDBSLAB_HOT_CLONES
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
    for (int i = 0; i < 3; ++i)
        for (int c = 0; c < 3; ++c) m.basis[i][c] = rows[i][c];
    return m;
}

namespace {

constexpr int kTile = 32;

/// A vertex after clipping: camera space and texel coordinates.
struct ClipVertex
{
    double x, y, z, s, t;
};

/// A projected triangle with its rasterization set-up, made once however many tiles it touches.
struct ScreenTriangle
{
    float X[3], Y[3];                ///< pixels, counter-clockwise in the y-down frame
    float A[3], B[3], C[3], invA[3]; ///< edge k, opposite vertex k: E_k = A_k x + B_k y + C_k
    double plane[3][3];              ///< 1/z, s/z, t/z (ortho: 1, s, t): f0 at vertex 0, d/dx, d/dy
    int x0, x1, y0, y1;              ///< pixel bounds, inclusive, clamped to [-1, W] x [-1, H]
    std::uint32_t item;
    std::uint8_t topLeft; ///< bit k: edge k is a top or a left edge
    float normal[3];      ///< deferred shading only: the unit world-space normal, 0 if degenerate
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

typedef std::int32_t I4 __attribute__((vector_size(16)));

inline F4 splat(float v)
{
    return F4{v, v, v, v};
}

/// Lanes 0-3 of a comparison result as bits 0-3.
inline std::uint32_t laneBits(I4 m)
{
#if defined(__SSE2__)
    return std::uint32_t(_mm_movemask_ps(_mm_castsi128_ps(__m128i(m))));
#else
    return std::uint32_t((m[0] & 1) | (m[1] & 2) | (m[2] & 4) | (m[3] & 8));
#endif
}

/// 1 / sqrt(v) to about 23 bits: the SSE estimate and one Newton step (NaN at 0: the callers
/// keep v away from 0 or discard that lane). Four lanes of lighting need it twice; sqrtps and
/// divps each took longer than the rest of the lighting.
inline F4 rsqrt4(F4 v)
{
#if defined(__SSE2__)
    const F4 y = F4(_mm_rsqrt_ps(__m128(v)));
    return y * (1.5f - 0.5f * v * y * y);
#else
    return F4{1.0f / std::sqrt(v[0]), 1.0f / std::sqrt(v[1]), 1.0f / std::sqrt(v[2]), 1.0f / std::sqrt(v[3])};
#endif
}

inline F4 sqrt4(F4 v)
{
#if defined(__SSE2__)
    return F4(_mm_sqrt_ps(__m128(v)));
#else
    return F4{std::sqrt(v[0]), std::sqrt(v[1]), std::sqrt(v[2]), std::sqrt(v[3])};
#endif
}

/// Where four bilinear fetches read, with clamped edges and texel centres at k + 0.5 (as
/// GL_LINEAR, CLAMP_TO_EDGE): the texel left of / above each sample and the weights of the next.
/// Coordinates beyond [-1, size] read the edge texel twice, so clamping them there first changes
/// nothing but keeps the integer conversion defined (and a NaN coordinate reads texel -1, the
/// border copy of texel 0). The texels read, from -1 to size + 1, are all in BorderedTexels.
struct Footprint4
{
    I4 ix, iy;
    F4 ax, ay;
};

inline Footprint4 footprint(int w, int h, F4 s, F4 t)
{
    auto clampEdge = [](F4 v, float size) {
        v = v > -1.0f ? v : splat(-1.0f); // NaN -> -1
        return v < size ? v : splat(size);
    };
    auto floorInRange = [](F4 v) { // v well inside int
        const I4 i = __builtin_convertvector(v, I4);
        return i + (v < __builtin_convertvector(i, F4)); // true is -1
    };
    const F4 x = clampEdge(s - 0.5f, float(w)), y = clampEdge(t - 0.5f, float(h));
    Footprint4 f;
    f.ix = floorInRange(x), f.iy = floorInRange(y);
    f.ax = x - __builtin_convertvector(f.ix, F4), f.ay = y - __builtin_convertvector(f.iy, F4);
    return f;
}

/// The bilinear fetch of the texels at p, p + 1 (row y) and p + stride, p + stride + 1 (row y + 1)
/// of a bordered texture, weights (ax, ay), in [0, 1].
inline F4 fetch(const std::uint32_t* p, int stride, float ax, float ay)
{
    F4 c00, c10, c01, c11;
    unpackPair(p, c00, c10), unpackPair(p + stride, c01, c11);
    const F4 top = c00 + ax * (c10 - c00), bottom = c01 + ax * (c11 - c01);
    return (top + ay * (bottom - top)) * (1.0f / 255.0f);
}

/// `hit` where `depth` has no hit yet and the fragment's `alpha` is not zero, else `depth`: the
/// first fragment of non-zero opacity sets a pixel's depth. In SSE2 masks rather than the
/// compiler's branches, which transparent texels, coming in patches, mispredict.
inline float firstHit(float depth, float alpha, float hit)
{
#if defined(__SSE2__)
    const __m128 d = _mm_set_ss(depth);
    const __m128 take = _mm_and_ps(_mm_cmpeq_ss(d, _mm_set_ss(Image::kNoHit)),
                                   _mm_cmpgt_ss(_mm_set_ss(alpha), _mm_setzero_ps()));
    return _mm_cvtss_f32(_mm_or_ps(_mm_and_ps(take, _mm_set_ss(hit)), _mm_andnot_ps(take, d)));
#else
    return depth == Image::kNoHit && alpha > 0.0f ? hit : depth;
#endif
}

/// The set-up of the triangle with projected vertices x, y and attributes 1/z, s/z, t/z, false
/// when it is degenerate, not finite or off the W x H screen.
///
/// Coverage is each pixel centre's edge functions E_k = A_k x + (B_k y + C_k) with the top-left
/// rule: the edge shared by two triangles gives exactly negated values in both (negation is exact
/// in IEEE arithmetic), so its pixels are blended exactly once. The perspective-correct
/// attributes are planes in screen space from the first vertex, in double (no accumulated
/// rounding along a row).
bool setUp(const float (&x)[3], const float (&y)[3], const float* const (&attr)[3], int W, int H,
           ScreenTriangle& t)
{
    float area = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
    if (!(std::abs(area) > 1e-12f)) return false; // degenerate or not finite
    const float xmin = std::min({x[0], x[1], x[2]}), xmax = std::max({x[0], x[1], x[2]});
    const float ymin = std::min({y[0], y[1], y[2]}), ymax = std::max({y[0], y[1], y[2]});
    if (xmax < 0.0f || ymax < 0.0f || xmin > float(W) || ymin > float(H)) return false;
    // Clamped before the conversion to int (far-off vertices); every tile clamps further.
    auto clampTo = [](float v, int n) { return int(std::min(float(n), std::max(-1.0f, v))); };
    t.x0 = clampTo(std::floor(xmin), W), t.x1 = clampTo(std::ceil(xmax), W);
    t.y0 = clampTo(std::floor(ymin), H), t.y1 = clampTo(std::ceil(ymax), H);
    // Orient counter-clockwise in a y-down frame (positive area) by swapping two vertices.
    int idx[3] = {0, 1, 2};
    if (area < 0) std::swap(idx[1], idx[2]), area = -area;
    for (int k = 0; k < 3; ++k) t.X[k] = x[idx[k]], t.Y[k] = y[idx[k]];
    const float *X = t.X, *Y = t.Y;
    t.topLeft = 0;
    for (int k = 0; k < 3; ++k) {
        const int a = (k + 1) % 3, b = (k + 2) % 3;
        t.A[k] = Y[a] - Y[b], t.B[k] = X[b] - X[a];
        t.C[k] = X[a] * Y[b] - X[b] * Y[a];
        if ((t.A[k] == 0.0f && t.B[k] < 0.0f) || t.A[k] > 0.0f) t.topLeft |= std::uint8_t(1u << k);
        t.invA[k] = t.A[k] != 0.0f ? 1.0f / t.A[k] : 0.0f;
    }
    const double dx1 = double(X[1]) - X[0], dy1 = double(Y[1]) - Y[0], dx2 = double(X[2]) - X[0],
                 dy2 = double(Y[2]) - Y[0];
    const double inv = 1.0 / (dx1 * dy2 - dy1 * dx2);
    for (int n = 0; n < 3; ++n) {
        const double f0 = attr[n][idx[0]], f1 = double(attr[n][idx[1]]) - f0,
                     f2 = double(attr[n][idx[2]]) - f0;
        t.plane[n][0] = f0, t.plane[n][1] = (f1 * dy2 - f2 * dy1) * inv;
        t.plane[n][2] = (f2 * dx1 - f1 * dx2) * inv;
    }
    return true;
}

/// What a tile knows about its pixels while it rasterizes.
struct TileState
{
    int px0, py0, px1, py1; ///< pixel rectangle [px0, px1) x [py0, py1)
    std::uint32_t full;     ///< the done mask of a whole row
    int fullRows;           ///< rows whose pixels are all done
    std::uint32_t done[32]; ///< bit x: pixel px0 + x of the row reached the termination alpha
};

/// Deferred shading (SlabRenderOptions::deferredShading): the item's normal texels and what the
/// headlight of each pixel's ray needs, the camera's world basis (right, up, forward).
struct Lighting
{
    const BorderedTexels* normal = nullptr;
    float right[3], up[3], forward[3];
    float ambient, diffuse, specular, shininess;
    bool integralShininess;
};

/// The unit world-space normal of the camera-space triangle v (0 when degenerate).
inline void triangleNormal(const CameraMap& cam, const ClipVertex* v, float* n)
{
    const openvdb::Vec3d a(v[1].x - v[0].x, v[1].y - v[0].y, v[1].z - v[0].z),
        b(v[2].x - v[0].x, v[2].y - v[0].y, v[2].z - v[0].z);
    openvdb::Vec3d c = a.cross(b);
    const double len = c.length();
    c = len > 0.0 && std::isfinite(len) ? c / len : openvdb::Vec3d(0.0);
    for (int k = 0; k < 3; ++k)
        n[k] = float(c[0] * cam.basis[0][k] + c[1] * cam.basis[1][k] + c[2] * cam.basis[2][k]);
}

/// x^n lane by lane as the reference computes the specular power (SpecularPower.h).
inline F4 specularPower4(F4 x, const Lighting& l)
{
    if (!l.integralShininess)
        return F4{std::pow(x[0], l.shininess), std::pow(x[1], l.shininess), std::pow(x[2], l.shininess),
                  std::pow(x[3], l.shininess)};
    return binaryPower(x, unsigned(l.shininess), splat(1.0f));
}

/// The headlight of four fragments from their bilinearly fetched normal texels `n` (bytes / 255:
/// the biased opacity-weighted normal sum in R, G, B and the alpha in A) seen along world
/// directions (vx, vy, vz) (not unit, squared length vv): the factors D and S of the lit colour
/// min(alpha, D c + S alpha) of unlit premultiplied colour c. That is the reference's two-sided
/// headlight min(1, c (ambient + diffuse ndl) + specular ndl^shininess) summed over the texel's
/// samples as if they shared the texel's mean normal (the clamp per sample becomes one at
/// alpha). Opacity without an oriented normal (|n| < alpha: samples of flat density, chiefly
/// where a slab's face cuts the tissue and the warp's surface stands for the wall the face
/// hides) takes the triangle's unit normal `tri` for its share; with neither, the fragment is
/// lit as facing the light, as the reference lights a vanishing gradient.
inline void headlight4(const F4 (&n)[4], F4 vx, F4 vy, F4 vz, F4 vv, const float* tri, const Lighting& l,
                       F4& D, F4& S)
{
    const float k = 255.0f / 127.0f, o = 128.0f / 127.0f; // n = b / 255 -> (b - 128) / 127
    F4 nx = F4{n[0][0], n[1][0], n[2][0], n[3][0]} * k - o;
    F4 ny = F4{n[0][1], n[1][1], n[2][1], n[3][1]} * k - o;
    F4 nz = F4{n[0][2], n[1][2], n[2][2], n[3][2]} * k - o;
    const F4 alpha = F4{n[0][3], n[1][3], n[2][3], n[3][3]};
    const F4 n2 = nx * nx + ny * ny + nz * nz;
    F4 deficit = alpha - n2 * rsqrt4(n2 > 1e-30f ? n2 : splat(1e-30f)); // |n|, 0 for no normal
    deficit = deficit > 0.0f ? deficit : splat(0.0f);
    const F4 side = nx * tri[0] + ny * tri[1] + nz * tri[2] < 0.0f ? -deficit : deficit;
    nx += side * tri[0], ny += side * tri[1], nz += side * tri[2];
    const F4 nn = nx * nx + ny * ny + nz * nz;
    F4 dot = nx * vx + ny * vy + nz * vz;
    dot = dot < 0.0f ? -dot : dot;
    F4 ndl = dot * rsqrt4(nn * vv);
    ndl = ndl < 1.0f ? ndl : splat(1.0f);
    ndl = nn > 1e-12f ? ndl : splat(1.0f); // also where 0 * inf gave NaN
    D = l.ambient + l.diffuse * ndl;
    S = l.specular * specularPower4(ndl, l);
}

/// One triangle's fragments inside a tile, blended under what `out` holds; returns the fragments
/// fetched. A row visits only the span the edges allow, widened by a pixel so that rounding of
/// the span never drops a covered centre, and within it only the pixels not yet done (a done
/// pixel takes no more fragments: half of the pixels a 512^3 path frame visited were done).
template <bool Lit>
VDBSLAB_HOT_CLONES std::uint64_t
rasterize(const ScreenTriangle& t, const BorderedTexels& tex, const CameraMap& cam, double sxScale,
          double syScale, float termination, TileState& tile, Image& out, const Lighting& lighting)
{
    const int x0 = std::max(tile.px0, t.x0), x1 = std::min(tile.px1 - 1, t.x1);
    const int y0 = std::max(tile.py0, t.y0), y1 = std::min(tile.py1 - 1, t.y1);
    if (x0 > x1 || y0 > y1) return 0;
    const float *X = t.X, *Y = t.Y, *A = t.A, *B = t.B, *C = t.C, *invA = t.invA;
    const float fxIz = float(t.plane[0][1]), fxSz = float(t.plane[1][1]), fxTz = float(t.plane[2][1]);
    const int W = cam.width;
    const float invSx = float(1.0 / sxScale), invSy = float(1.0 / syScale), halfW = float(cam.halfW),
                halfH = float(cam.halfH);
    std::uint64_t frags = 0;
    for (int y = y0; y <= y1; ++y) {
        std::uint32_t& done = tile.done[y - tile.py0];
        if (done == tile.full) continue;
        const float py = float(y) + 0.5f;
        float r[3];
        float lo = float(x0), hi = float(x1);
        bool empty = false;
        for (int k = 0; k < 3; ++k) {
            r[k] = B[k] * py + C[k];
            if (A[k] == 0.0f) {
                empty = empty || !(r[k] > 0.0f || (r[k] == 0.0f && (t.topLeft >> k & 1u)));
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
        const std::uint64_t span =
            ((std::uint64_t(2) << (xr - tile.px0)) - 1) & ~((std::uint64_t(1) << (xl - tile.px0)) - 1);
        std::uint32_t todo = std::uint32_t(span) & ~done;
        if (todo == 0) continue;
        // Attributes at (xl + 0.5, py) relative to the first vertex.
        const double dyv = double(py) - Y[0], dxv = double(xl) + 0.5 - X[0];
        const float rowIz = float(t.plane[0][0] + t.plane[0][2] * dyv + t.plane[0][1] * dxv);
        const float rowSz = float(t.plane[1][0] + t.plane[1][2] * dyv + t.plane[1][1] * dxv);
        const float rowTz = float(t.plane[2][0] + t.plane[2][2] * dyv + t.plane[2][1] * dxv);
        const float ny = halfH - py * invSy, ny2 = ny * ny;
        float* row = out.rgba.data() + 4 * (std::size_t(y) * W);
        float* drow = out.depth.data() + std::size_t(y) * W;
        // Two passes over the row. First four pixels at a time (a group of the tile's row):
        // coverage, 1/z, texel coordinates and ray lengths in SIMD lanes, kept per pixel. Then
        // the fetch and blend of each covered pixel, a loop without the lanes' branches, so that
        // the loads of consecutive fragments overlap. The lanes compute exactly what one pixel at
        // a time did (same operations, same order).
        alignas(16) std::int32_t foffset[kTile]; // from tex.at(0, 0): the texel left of / above
        alignas(16) float fax[kTile], fay[kTile], fhit[kTile], fdiffuse[kTile], fspecular[kTile];
        // Deferred shading: the world direction of pixel (x, y)'s ray is forward + nx right +
        // ny up (perspective; ortho: forward), nx and ny its image-plane position.
        const std::uint32_t* const normals = Lit ? lighting.normal->at(0, 0) : nullptr;
        float rowDir[3] = {0, 0, 0};
        if (Lit)
            for (int c = 0; c < 3; ++c)
                rowDir[c] = lighting.forward[c] + (cam.ortho ? 0.0f : ny * lighting.up[c]);
        std::uint32_t covered = 0;
        const F4 lane = {0.5f, 1.5f, 2.5f, 3.5f};
        for (std::uint32_t rest = todo; rest != 0;) {
            const int g = __builtin_ctz(rest) & ~3;
            const std::uint32_t group = (rest >> g) & 0xFu;
            rest &= ~(0xFu << g);
            const F4 px = splat(float(tile.px0 + g)) + lane; // float(x) + 0.5f exactly (x < 2^24)
            I4 in = px == px;
            for (int k = 0; k < 3; ++k) {
                const F4 e = A[k] * px + r[k];
                const I4 topLeft = I4{} - int(t.topLeft >> k & 1u); // all ones on a top-left edge
                in &= (e > 0.0f) | ((e == 0.0f) & topLeft);
            }
            const std::uint32_t lanes = group & laneBits(in);
            if (lanes == 0) continue;
            covered |= lanes << g;
            const F4 dx = px - (float(xl) + 0.5f); // float(x - xl) exactly
            const F4 iz = rowIz + fxIz * dx;
            const F4 zz = 1.0f / iz;
            const Footprint4 fp =
                footprint(tex.width(), tex.height(), (rowSz + fxSz * dx) * zz, (rowTz + fxTz * dx) * zz);
            const F4 nx = px * invSx - halfW;
            const F4 hit = cam.ortho ? zz : zz * sqrt4(1.0f + nx * nx + ny2);
            const I4 offset = fp.iy * tex.stride() + fp.ix;
            std::memcpy(foffset + g, &offset, sizeof(offset));
            std::memcpy(fax + g, &fp.ax, sizeof(fp.ax)), std::memcpy(fay + g, &fp.ay, sizeof(fp.ay));
            std::memcpy(fhit + g, &hit, sizeof(hit));
            if (Lit) {
                F4 n[4];
                for (int j = 0; j < 4; ++j)
                    n[j] = fetch(normals + offset[j], tex.stride(), fp.ax[j], fp.ay[j]);
                const F4 dnx = cam.ortho ? splat(0.0f) : nx;
                F4 D, S;
                headlight4(n, rowDir[0] + dnx * lighting.right[0], rowDir[1] + dnx * lighting.right[1],
                           rowDir[2] + dnx * lighting.right[2],
                           cam.ortho ? splat(1.0f) : 1.0f + dnx * dnx + ny2, t.normal, lighting, D, S);
                std::memcpy(fdiffuse + g, &D, sizeof(D)), std::memcpy(fspecular + g, &S, sizeof(S));
            }
        }
        frags += std::uint64_t(__builtin_popcount(covered));
        // Locals, not the tile's and texture's members, which GCC reloads after every store.
        const std::uint32_t* const texels = tex.at(0, 0);
        const int stride = tex.stride();
        float* const tileRow = row + 4 * tile.px0;
        float* const tileDepth = drow + tile.px0;
        std::uint32_t rowDone = done;
        for (; covered != 0; covered &= covered - 1) {
            const int bit = __builtin_ctz(covered);
            F4 src = fetch(texels + foffset[bit], stride, fax[bit], fay[bit]);
            if (Lit) { // min(alpha, D c + S alpha) in R, G, B; alpha stays
                const F4 a = splat(src[3]);
                F4 lit = src * fdiffuse[bit] + fspecular[bit] * a;
                lit = lit < a ? lit : a;
                src = F4{lit[0], lit[1], lit[2], src[3]};
            }
            // Distance along the pixel's ray from the eye (perspective), as the reference, at the
            // first fragment of non-zero opacity. A zero texel blends as a no-op (d + 0 = d).
            tileDepth[bit] = firstHit(tileDepth[bit], src[3], fhit[bit]);
            float* dst = tileRow + 4 * bit;
            F4 d;
            std::memcpy(&d, dst, sizeof(d));
            d += (1.0f - d[3]) * src;
            std::memcpy(dst, &d, sizeof(d));
            // Without a branch: most pixels terminate at their first fragment, which would
            // mispredict about every other time and serialise the fragments behind the fetch.
            rowDone |= std::uint32_t(d[3] >= termination) << bit;
        }
        done = rowDone;
        if (done == tile.full) ++tile.fullRows;
    }
    return frags;
}

constexpr std::uint32_t kChunkTriangles = 1024;

} // namespace

/// The geometry of a run of up to kChunkTriangles triangles of one item, binned to tiles: chunks
/// are set up in parallel and each tile then walks them in draw order.
struct CpuCompositor::Chunk
{
    std::uint32_t item = 0, begin = 0, end = 0; ///< triangles [begin, end) of the item's order
    std::vector<ScreenTriangle> tris;
    std::vector<std::uint32_t> binned;   ///< indices into tris, grouped by tile, in draw order
    std::vector<std::uint32_t> binStart; ///< per tile, its first entry in binned (tiles + 1)
    std::vector<std::uint32_t> tileOf;   ///< scratch: per entry, its tile
    std::vector<std::uint32_t> triOf;    ///< scratch: per entry, its triangle
};

struct CpuCompositor::State
{
    std::vector<Chunk> chunks;
    std::vector<std::vector<openvdb::Vec3d>> camPos; ///< per item, its mesh in camera space
    std::vector<std::uint64_t> tileFragments;
};

CpuCompositor::CpuCompositor() : mState(std::make_unique<State>()) {}
CpuCompositor::~CpuCompositor() = default;

void CpuCompositor::composite(const CameraMap& cam, const std::vector<DrawItem>& items, float termination,
                              bool threaded, Image& out, CompositeStats& stats, const Image* front,
                              const ShadingParameters* deferred)
{
    Lighting lighting{};
    if (deferred) {
        for (int c = 0; c < 3; ++c)
            lighting.right[c] = float(cam.basis[0][c]), lighting.up[c] = float(cam.basis[1][c]),
            lighting.forward[c] = float(cam.basis[2][c]);
        lighting.ambient = deferred->ambient, lighting.diffuse = deferred->diffuse;
        lighting.specular = deferred->specular, lighting.shininess = deferred->shininess;
        lighting.integralShininess = integralShininess(deferred->shininess);
        for (const DrawItem& d : items)
            if (d.image->normal.width() != d.image->rgba.width() ||
                d.image->normal.height() != d.image->rgba.height())
                throw Error("CPU compositor: deferred shading needs every slab image's normal texels");
    }
    State& st = *mState;
    const int W = cam.width, H = cam.height;
    if (front && (front->width != W || front->height != H))
        throw Error("CPU compositor: front image size differs");
    // A caller's image of the right size is reused and each tile clears (or copies `front` into)
    // its own pixels, in parallel; a new one comes cleared.
    const std::size_t pixels = std::size_t(W) * H;
    const bool cleared =
        !(out.width == W && out.height == H && out.rgba.size() == 4 * pixels && out.depth.size() == pixels);
    if (cleared) out = Image(W, H);
    const int ntx = (W + kTile - 1) / kTile, nty = (H + kTile - 1) / kTile;
    const std::size_t tiles = std::size_t(ntx) * nty;

    // Geometry: camera space per item, then per chunk clip at z = zNear, project, set up, bin.
    const double sxScale = 0.5 * W / cam.halfW, syScale = 0.5 * H / cam.halfH;
    st.camPos.resize(std::max(st.camPos.size(), items.size()));
    util_detail::forEachIndex(threaded, items.size(), [&](std::size_t it) {
        const WarpMesh& m = *items[it].mesh;
        std::vector<openvdb::Vec3d>& p = st.camPos[it];
        p.resize(m.position.size());
        for (std::size_t i = 0; i < p.size(); ++i) p[i] = cam.toCamera(m.position[i]);
    });
    std::size_t nChunks = 0;
    for (std::uint32_t it = 0; it < items.size(); ++it)
        for (std::uint32_t b = 0; b < items[it].triangles; b += kChunkTriangles, ++nChunks) {
            if (st.chunks.size() == nChunks) st.chunks.emplace_back();
            Chunk& c = st.chunks[nChunks];
            c.item = it, c.begin = b, c.end = std::min(items[it].triangles, b + kChunkTriangles);
        }
    util_detail::forEachIndex(threaded, nChunks, [&](std::size_t ci) {
        Chunk& c = st.chunks[ci];
        c.tris.clear(), c.tileOf.clear(), c.triOf.clear();
        auto emit = [&](const ClipVertex* v) {
            float x[3], y[3], iz[3], sz[3], tz[3];
            for (int k = 0; k < 3; ++k) {
                const double w = cam.ortho ? 1.0 : 1.0 / v[k].z;
                x[k] = float((v[k].x * w + cam.halfW) * sxScale);
                y[k] = float((cam.halfH - v[k].y * w) * syScale);
                iz[k] = float(w), sz[k] = float(v[k].s * w), tz[k] = float(v[k].t * w);
            }
            ScreenTriangle t;
            const float* const attr[3] = {iz, sz, tz};
            if (!setUp(x, y, attr, W, H, t)) return;
            t.item = c.item;
            if (deferred) triangleNormal(cam, v, t.normal);
            const float xmax = std::max({x[0], x[1], x[2]}), ymax = std::max({y[0], y[1], y[2]});
            const int bx0 = std::max(0, t.x0) / kTile,
                      bx1 = std::min(ntx - 1, int(std::min(xmax, float(W))) / kTile);
            const int by0 = std::max(0, t.y0) / kTile,
                      by1 = std::min(nty - 1, int(std::min(ymax, float(H))) / kTile);
            const std::uint32_t id = std::uint32_t(c.tris.size());
            c.tris.push_back(t);
            for (int by = by0; by <= by1; ++by)
                for (int bx = bx0; bx <= bx1; ++bx)
                    c.tileOf.push_back(std::uint32_t(by * ntx + bx)), c.triOf.push_back(id);
        };
        const DrawItem& d = items[c.item];
        const WarpMesh& m = *d.mesh;
        const std::vector<openvdb::Vec3d>& camPos = st.camPos[c.item];
        for (std::uint32_t k = c.begin; k < c.end; ++k) {
            const std::uint32_t tri = d.order[k];
            ClipVertex v[3];
            int inside = 0;
            for (int n = 0; n < 3; ++n) {
                const std::uint32_t vi = m.triangles[3 * tri + std::uint32_t(n)];
                const openvdb::Vec3d& p = camPos[vi];
                v[n] = {p[0], p[1], p[2], m.texel[vi][0], m.texel[vi][1]};
                inside += p[2] >= cam.zNear ? 1 : 0;
            }
            if (inside == 3) {
                emit(v);
                continue;
            }
            if (inside == 0) continue;
            // Sutherland-Hodgman against z = zNear: a triangle or a quad (two triangles).
            ClipVertex poly[4];
            int n = 0;
            for (int e = 0; e < 3; ++e) {
                const ClipVertex &a = v[e], &b = v[(e + 1) % 3];
                const bool ain = a.z >= cam.zNear, bin = b.z >= cam.zNear;
                if (ain) poly[n++] = a;
                if (ain != bin) poly[n++] = lerp(a, b, (cam.zNear - a.z) / (b.z - a.z));
            }
            emit(poly);
            if (n == 4) {
                const ClipVertex second[3] = {poly[0], poly[2], poly[3]};
                emit(second);
            }
        }
        // A counting sort by tile, stable: each tile's triangles stay in draw order.
        c.binStart.assign(tiles + 1, 0);
        for (const std::uint32_t tile : c.tileOf) ++c.binStart[tile + 1];
        for (std::size_t i = 0; i < tiles; ++i) c.binStart[i + 1] += c.binStart[i];
        c.binned.resize(c.tileOf.size());
        std::vector<std::uint32_t>& next = c.tileOf; // reused in place: read each tile, then write
        for (std::size_t e = 0; e < next.size(); ++e) {
            const std::uint32_t tile = next[e];
            next[e] = c.binStart[tile]++; // the entry's slot, and the bin's end moves on
        }
        for (std::size_t e = 0; e < next.size(); ++e) c.binned[next[e]] = c.triOf[e];
        for (std::size_t i = tiles; i > 0; --i) c.binStart[i] = c.binStart[i - 1]; // back to starts
        c.binStart[0] = 0;
    });
    for (const DrawItem& d : items) stats.triangles += d.triangles;

    // Rasterization, one tile per task: its pixels first (cleared or copied from `front`), then
    // every chunk's triangles binned to it, in draw order, until all its pixels are done.
    st.tileFragments.assign(tiles, 0);
    util_detail::forEachIndex(threaded, tiles, [&](std::size_t tileIndex) {
        TileState tile;
        tile.px0 = int(tileIndex % std::size_t(ntx)) * kTile,
        tile.py0 = int(tileIndex / std::size_t(ntx)) * kTile;
        tile.px1 = std::min(W, tile.px0 + kTile), tile.py1 = std::min(H, tile.py0 + kTile);
        const int tw = tile.px1 - tile.px0, th = tile.py1 - tile.py0;
        tile.full = std::uint32_t((std::uint64_t(1) << tw) - 1);
        tile.fullRows = 0;
        for (int y = 0; y < th; ++y) {
            const std::size_t first = std::size_t(tile.py0 + y) * W + std::size_t(tile.px0);
            float* rgba = out.rgba.data() + 4 * first;
            float* depth = out.depth.data() + first;
            if (front) {
                std::memcpy(rgba, front->rgba.data() + 4 * first, sizeof(float) * 4 * std::size_t(tw));
                std::memcpy(depth, front->depth.data() + first, sizeof(float) * std::size_t(tw));
            } else if (!cleared) {
                std::fill(rgba, rgba + 4 * tw, 0.0f);
                std::fill(depth, depth + tw, Image::kNoHit);
            }
            // A cleared pixel (alpha 0) is done only when the termination is 0; front pixels
            // have their own alpha.
            std::uint32_t done = 0.0f >= termination ? tile.full : 0u;
            if (front)
                for (int x = 0; x < tw; ++x) done |= std::uint32_t(rgba[4 * x + 3] >= termination) << x;
            tile.done[y] = done;
            tile.fullRows += done == tile.full ? 1 : 0;
        }
        std::uint64_t frags = 0;
        for (std::size_t ci = 0; ci < nChunks && tile.fullRows < th; ++ci) {
            const Chunk& c = st.chunks[ci];
            const BorderedTexels& tex = items[c.item].image->rgba;
            Lighting lit = lighting;
            lit.normal = &items[c.item].image->normal;
            const std::uint32_t end = c.binStart[tileIndex + 1];
            for (std::uint32_t e = c.binStart[tileIndex]; e < end && tile.fullRows < th; ++e) {
                // A tile's triangles lie scattered in the chunk: fetch the next one's set-up early.
                if (e + 1 < end) {
                    const char* next = reinterpret_cast<const char*>(&c.tris[c.binned[e + 1]]);
                    for (std::size_t b = 0; b < sizeof(ScreenTriangle); b += 64) __builtin_prefetch(next + b);
                }
                frags += deferred ? rasterize<true>(c.tris[c.binned[e]], tex, cam, sxScale, syScale,
                                                    termination, tile, out, lit)
                                  : rasterize<false>(c.tris[c.binned[e]], tex, cam, sxScale, syScale,
                                                     termination, tile, out, lit);
            }
        }
        st.tileFragments[tileIndex] = frags;
    });
    for (std::uint64_t f : st.tileFragments) stats.fragments += f;
}

} // namespace vdbslab::render_detail
