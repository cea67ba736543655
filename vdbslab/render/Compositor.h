// vdbslab (internal): what the slab renderer hands to a compositor, and the two compositors.
//
// A frame is a list of draw items, front to back: a slab image (the texture) with a warp mesh and
// the order in which to draw its triangles. Both compositors draw exactly these triangles in
// exactly this order with premultiplied front-to-back blending ("under": dst += (1 - dst.a) src),
// perspective-correct texture coordinates and bilinear filtering with clamped edges, so their
// images agree up to rasterization rounding (docs/slab-renderer.md gives the measured tolerance).
#pragma once

#include "render/WarpMesh.h"

#include <vdbslab/render/Camera.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/render/ReferenceRenderer.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace vdbslab::render_detail {

/// Index space -> camera space (x right, y up, z forward, mm) and the projection to pixels.
struct CameraMap
{
    double A[3][3] = {{0}}, b[3] = {0}; ///< camera = A * index + b (b absorbs the eye: no large offsets)
    bool ortho = false;
    double halfW = 1, halfH = 1; ///< tan-space (perspective) or mm (ortho) half window
    int width = 1, height = 1;
    double zNear = 1e-3;        ///< triangles are clipped here (mm)
    double basis[3][3] = {{0}}; ///< the camera's right, up and forward in world space (unit)

    openvdb::Vec3d toCamera(const openvdb::Vec3f& p) const
    {
        return {A[0][0] * p[0] + A[0][1] * p[1] + A[0][2] * p[2] + b[0],
                A[1][0] * p[0] + A[1][1] * p[1] + A[1][2] * p[2] + b[1],
                A[2][0] * p[0] + A[2][1] * p[1] + A[2][2] * p[2] + b[2]};
    }
};

/// `voxelMm`: the smallest voxel spacing (the near clip never goes below 1e-3 of it).
CameraMap makeCameraMap(const Camera& camera, const openvdb::math::Transform& xf, double voxelMm);

struct DrawItem
{
    const SlabImage* image = nullptr;
    const WarpMesh* mesh = nullptr;
    const std::uint32_t* order = nullptr; ///< triangle indices into mesh, front to back
    std::uint32_t triangles = 0;
    std::uint64_t textureKey = 0; ///< identifies the image (the GL texture cache key)
    std::uint32_t meshLevel = 0;  ///< with textureKey, identifies the mesh (mipmesh level)
};

struct CompositeStats
{
    std::uint64_t triangles = 0, fragments = 0, bytesUploaded = 0;
    std::uint64_t textureHits = 0, textureMisses = 0, textureEvictions = 0;
    std::uint64_t gpuCacheBytes = 0; ///< texture and mesh buffer bytes the GL caches hold after it
};

/// The tiled multithreaded CPU rasterizer.
class CpuCompositor
{
public:
    CpuCompositor();
    ~CpuCompositor();
    /// Composites `items` into `out` (size = camera size), starting from `front` (what lies in
    /// front of every item, e.g. the exactly cast eye layer) or from transparent black.
    /// `termination`: pixels whose alpha reached it take no more fragments (1 = never stop).
    /// `deferred`: light each fragment with these parameters and its pixel's ray (deferred
    /// shading: every item's image has normal texels and unlit colour), else draw the texels.
    void composite(const CameraMap& cam, const std::vector<DrawItem>& items, float termination, bool threaded,
                   Image& out, CompositeStats& stats, const Image* front = nullptr,
                   const ShadingParameters* deferred = nullptr);

private:
    struct Chunk;
    struct State;
    std::unique_ptr<State> mState;
};

/// The OpenGL 3.3 core compositor. Owns a headless EGL context unless it is made for the caller's
/// current context (embedding). Keeps slab textures and mesh buffers resident (L1, LRU by bytes).
class GlCompositor
{
public:
    /// Opens its own context: EGL device platform (GPU drivers), else surfaceless Mesa, else
    /// the default display. Throws Error naming the failing step when none works.
    static std::unique_ptr<GlCompositor> createHeadless();
    /// Uses the context current on this thread (throws Error when there is none or it is < 3.3).
    static std::unique_ptr<GlCompositor> createForCurrentContext();
    ~GlCompositor();

    /// Renderer string, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
    std::string renderer() const;
    /// True for Mesa's software rasterizers (llvmpipe, softpipe, swrast).
    bool isSoftware() const;
    /// L1 budget; 0 disables L1 (every texture and buffer re-uploaded every frame).
    void setCacheBudget(std::size_t bytes);
    void clearCache();

    /// Composites into its own framebuffer (starting from `front`, as CpuCompositor) and reads
    /// it back into `out`.
    /// `deferred`: light the fragments, as CpuCompositor::composite.
    void composite(const CameraMap& cam, const std::vector<DrawItem>& items, Image& out,
                   CompositeStats& stats, const Image* front = nullptr,
                   const ShadingParameters* deferred = nullptr);
    /// Composites into framebuffer `fbo` of the current context (y up), over its content.
    /// `beforeBlit`, when given, may change the composited frame (read back, top row first, as
    /// composite() returns it) before it goes over `fbo`, and returns whether it did: the hole
    /// fill.
    void compositeInto(unsigned int fbo, const CameraMap& cam, const std::vector<DrawItem>& items,
                       CompositeStats& stats, const Image* front = nullptr,
                       const ShadingParameters* deferred = nullptr,
                       const std::function<bool(Image&)>& beforeBlit = nullptr);
    /// Draws `frame` (premultiplied RGBA, top row first) over framebuffer `fbo` of the current
    /// context, as compositeInto draws its own: for frames composited in memory.
    void present(unsigned int fbo, const Image& frame);

    struct Impl;

private:
    explicit GlCompositor(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> mImpl;
};

} // namespace vdbslab::render_detail
