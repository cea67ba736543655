// vdbslab: the slab-based renderer (Li, Kaufman, Kreeger 2001, sections 5-6; docs/slab-renderer.md).
//
// Per frame: choose the slab set whose axis is closest to the view direction and cull it with the
// portals (slab/Visibility.h); give every visible slab an image: from the cache when one exists for
// a quantized projection direction within the tolerance, else a parallel (oblique, shear-warp
// style) projection of the slab's sub-volume onto its front face, ray cast by the exact reference
// caster (ReferenceRenderer::renderRays) at 0.5-voxel pixel spacing, with its depth image; warp
// each image in perspective onto a plane, the portal model or a depth mesh (regular or the
// decimated "mipmesh"), and composite the slabs front to back. The compositing runs on OpenGL
// (EGL, headless) or on a tiled multithreaded CPU rasterizer; both draw the same triangles in the
// same order.
//
// Uses the same Camera and Image as ReferenceRenderer, so the two are interchangeable.
#pragma once

#include <vdbslab/render/Camera.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/render/ReferenceRenderer.h>
#include <vdbslab/render/TransferFunction.h>
#include <vdbslab/slab/SlabSet.h>
#include <vdbslab/slab/Visibility.h>
#include <vdbslab/util/Interrupt.h>

#include <openvdb/openvdb.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace vdbslab {

struct Asset;

/// How a slab image is mapped into the perspective frame (paper Fig. 3, Fig. 4, Fig. 8, sec. 6).
enum class WarpMode {
    Plane,  ///< a textured rectangle at the slab's middle plane
    Portal, ///< the portal model: outer border on the front face, the back portals on the back face
    Mesh,   ///< a regular triangle mesh lifted by the slab's depth image
    MipMesh ///< a pyramid of decimated depth meshes, the level picked by projected screen error
};

/// Which slab-image caches are used (the paper's Table 1).
enum class CacheMode {
    None,          ///< every visible slab is ray cast every frame
    Host,          ///< L2: slab images in host memory
    HostAndTexture ///< L2 + L1: warp-ready resources (GL textures and meshes; CPU meshes)
};

enum class CompositorKind {
    Auto, ///< GL on a hardware OpenGL 3.3 driver; CPU on a software one (measured faster) or none
    Cpu,
    Gl
};

WarpMode parseWarpMode(const std::string& name);         ///< "plane", "portal", "mesh", "mipmesh"
CacheMode parseCacheMode(const std::string& name);       ///< "none", "host", "host+texture"
CompositorKind parseCompositor(const std::string& name); ///< "auto", "cpu", "gl"
const char* toString(WarpMode mode);
const char* toString(CacheMode mode);

struct SlabRenderOptions
{
    WarpMode warp = WarpMode::Mesh;
    CacheMode cache = CacheMode::HostAndTexture;
    CompositorKind compositor = CompositorKind::Auto;
    /// Embedding: composite with the GL context current on the constructing thread (a host
    /// application's) instead of opening a headless one; implies the GL compositor.
    bool useCurrentGlContext = false;
    /// Projection directions are quantized to this angular step (degrees, per in-plane slope
    /// angle); a cached image is reused while the wanted direction quantizes to the same cell.
    double toleranceDeg = 3.0;
    /// Project every slab along the view direction (false: the paper's choice, and the more
    /// accurate one measured) or each along the direction from the eye to its centre (true: no
    /// slab image goes stale when the head turns in place). See docs/slab-renderer.md.
    bool perSlabDirection = false;
    /// The slabs of the `exactLayers` layers nearest the eye (0: none, 1: the eye's own layer)
    /// are ray cast exactly in perspective every frame (the reference caster's own rays, clipped
    /// to them) instead of warping parallel images of them: the knob between the paper's method
    /// (0) and the exact image (all layers). See docs/slab-renderer.md for what each costs.
    int exactLayers = 0;
    /// Those exact layers are cast with one ray per `exactPixelPitch` x `exactPixelPitch` pixels
    /// and upsampled bilinearly (1: every pixel, the exact image). The near wall they show is
    /// smooth at screen scale, and their cost is per ray (docs/slab-renderer.md).
    int exactPixelPitch = 1;
    /// With exactPixelPitch > 1: their coarse grid is refined adaptively at this threshold
    /// (ReferenceRenderOptions::refineThreshold; 0: none).
    float exactRefineThreshold = 0.0f;
    double pixelSpacingVoxels = 0.5; ///< slab image pixel spacing (paper: 0.5 voxel)
    double stepVoxels = 0.5;         ///< sample distance of the slab ray casts
    int marginVoxels = 2;            ///< slab boxes grow by this much (the wall beyond the lumen)
    int meshGridPixels = 4;          ///< Mesh: vertex spacing in slab image pixels (4 = 2 voxels)
    /// Mesh: aligned blocks of up to 2^meshMergeLevels x 2^meshMergeLevels grid cells whose
    /// vertices lie within this many voxels (of depth) of the block's two corner triangles are
    /// drawn as those two: a restricted quadtree, crack free, drawing no fragment the regular grid
    /// does not (docs/slab-renderer.md). 0: the regular grid of the paper.
    double meshPlanarToleranceVoxels = 1.0;
    int meshMergeLevels = 2;
    int mipmeshBaseGridPixels = 4;     ///< MipMesh: level 0 vertex spacing (as Mesh), then decimated
    double mipmeshScreenErrorPx = 1.0; ///< MipMesh: largest projected geometric error allowed
    std::size_t hostCacheBytes = std::size_t(512) << 20;
    std::size_t textureCacheBytes = std::size_t(256) << 20;
    /// L3: a folder for the on-disk slab image database (empty: none; ignored with
    /// CacheMode::None). Images missing from L2 are read from it when present, and every image
    /// cast is written to it, so a later run along the same views (another session, a
    /// pre-rendering pass) casts nothing. Keyed by a digest of the density, slab sets, transfer
    /// function, shading and image options, so a changed input never serves a stale image.
    std::string diskCachePath;
    /// L3 budget for the whole folder: beyond it the least recently used images are deleted
    /// (files of earlier runs count by age), whichever input's digest folder holds them, so the
    /// folders of changed inputs do not pile up (one left empty is removed).
    std::uint64_t diskCacheBytes = std::uint64_t(4) << 30;
    /// Smooth slab-set switching (the paper's open problem): for this many frames after the set
    /// changes, render() cross-fades the new set's image with the old set's, which is rendered
    /// too (those frames cost about twice); 0: switch at once. renderToFramebuffer composites such
    /// frames in memory and draws the result over its framebuffer.
    int switchFadeFrames = 0;
    /// Smooth slab-set switching by view angle: where the view direction is within this many
    /// degrees of the boundary between its two nearest slab axes (where both are 45 degrees off
    /// for directions between two axes), render() blends the two sets' images, the farther one's
    /// weight falling linearly from 1/2 on the boundary to 0 at the band's edge. The weights are
    /// continuous in the view direction, so crossing the boundary changes the frame gradually;
    /// outside the band the nearer axis is used (no hysteresis). Frames in the band cost about
    /// twice. 0: off. switchFadeFrames is the alternative: the renderer refuses both (renderToFramebuffer:
    /// as for the fade). The default 10 is the band that stops switches popping (docs/bench-report.md).
    double switchBlendDegrees = 10.0;
    float terminationAlpha = 0.99f; ///< slab ray casts and the CPU compositor stop here
    bool shading = true;
    /// Deferred shading (with `shading`): slab images hold the unlit colour and an opacity-
    /// weighted normal per texel, and the compositor lights each fragment with the headlight
    /// of its own pixel's ray, as the reference does, instead of the slab's projection
    /// direction baked into the image (the paper's method, whose view-dependent shading is
    /// most of its error: docs/slab-renderer.md, "Deferred shading"). Costs a second texture
    /// (the images take twice the memory) and the lighting per fragment, on either compositor
    /// (the GL one in its fragment shader). On by default, as the most accurate setting measured
    /// (docs/slab-renderer.md, "Defaults"); false: the paper's.
    bool deferredShading = true;
    /// Holes: after compositing, every pixel whose opacity is below this value (no slab image
    /// covered its ray: near the eye, where a slab's parallel projection misses walls that the
    /// perspective ray meets, or where a warp mesh was clipped) is ray cast exactly with the
    /// reference caster and takes that ray's value. From inside a closed lumen every
    /// reference ray ends on a wall, so such pixels are errors of the method, not of the scene.
    /// 0: off (the paper's). renderToFramebuffer fills them too (reading its own framebuffer back
    /// first).
    float holeFillAlpha = 0.5f;
    /// An exact near field (0: none): after compositing, the camera's own rays are cast by the
    /// reference caster up to this many millimetres along each ray from the eye, one ray per
    /// `nearFieldPixelPitch` x `nearFieldPixelPitch` pixels (upsampled bilinearly), and the slab
    /// frame is composited behind them. Unlike the exact layers it is bounded by distance, not by
    /// slab planes, so it moves with the eye: a plane crossing or a set switch changes nothing in
    /// it, and the warp's largest errors (walls near the eye, seen edge-on by the parallel rays)
    /// leave the frame. The default 50 mm keeps the real colon's crossings and switches within the
    /// 4/255 margin, which no setting without it does, for 7-16 % more time a frame
    /// (docs/slab-renderer.md, "Exact near field"). Not cast with exactLayers > 0: their rays
    /// already start at the eye. renderToFramebuffer composites such frames in memory and draws
    /// the result over its framebuffer.
    double nearFieldMm = 50.0;
    int nearFieldPixelPitch = 8;
    bool threaded = true;
    /// Polled while a frame (or prefetch) casts: its slab images, exact layers and holes, one
    /// thread at a time; InterruptedError, and the caches keep only what a finished frame put
    /// there. A long cold frame (a large image, a first frame of many slabs) stops within one
    /// cast's tile. SlabRenderer::setInterrupter changes it between frames.
    Interrupter* interrupter = nullptr;
    /// Culling options; wallMarginVoxels is replaced by marginVoxels (the wall slabs are those
    /// whose grown boxes hold the wall beyond a plane).
    VisibilityOptions visibility;

    /// Whether render() casts the near field: nearFieldMm > 0 and no exact layers (the rule the
    /// renderer and the frame count, FrameMemory.h, share).
    bool castsNearField() const { return nearFieldMm > 0.0 && exactLayers == 0; }

    /// These options with the paper's method in place of the four defaults that go beyond it:
    /// lighting baked into the slab images, holes left, one slab set at a time, no near field.
    SlabRenderOptions paperMethod() const
    {
        SlabRenderOptions o = *this;
        o.deferredShading = false;
        o.holeFillAlpha = 0.0f;
        o.switchBlendDegrees = 0.0;
        o.nearFieldMm = 0.0;
        return o;
    }

    /// These options with set switches cross-faded over `frames` frames (switchFadeFrames) in place
    /// of the blend, its alternative: the blend is turned off when `frames` > 0 (the CLI's
    /// `--switch-fade`, Python's switch_fade_frames without switch_blend_degrees).
    SlabRenderOptions withSwitchFade(int frames) const
    {
        SlabRenderOptions o = *this;
        o.switchFadeFrames = frames;
        if (frames > 0) o.switchBlendDegrees = 0.0;
        return o;
    }
};

/// What one frame did (all times in milliseconds).
struct SlabFrameStats
{
    int axis = -1;
    double msVisibility = 0, msEyeLayer = 0, msSlabRender = 0, msWarp = 0, msComposite = 0, msTotal = 0;
    std::uint32_t slabsVisible = 0, slabsRendered = 0, slabsReused = 0;
    std::uint32_t slabsExact = 0;    ///< slabs of the eye's layer cast in perspective (exactEyeLayer)
    std::uint64_t holePixels = 0;    ///< pixels cast exactly as holes (holeFillAlpha; blended: either set's)
    double msHoles = 0;              ///< their ray casting and blending
    std::uint64_t nearFieldRays = 0; ///< rays of the exact near field (nearFieldMm; blended: once)
    double msNearField = 0;          ///< their casting and compositing
    std::uint32_t prefetchHits = 0;  ///< L2 hits on images that prefetch() cast and no frame had used
    std::uint64_t hostHits = 0, hostMisses = 0, hostEvictions = 0;
    std::uint64_t textureHits = 0, textureMisses = 0, textureEvictions = 0;
    std::uint64_t diskHits = 0, diskWrites = 0; ///< L3: images read from / written to the database
    std::uint64_t diskEvictions = 0;            ///< L3: images deleted over its budget
    std::uint64_t diskCacheBytes = 0;           ///< L3: bytes of this input's images after the frame
    std::uint64_t triangles = 0;                ///< triangles handed to the compositor
    std::uint64_t fragments = 0;                ///< pixel-slab blends done (CPU path)
    std::uint64_t bytesUploaded = 0;            ///< texture + geometry bytes sent to GL (GL path)
    /// Bytes the caches hold after the frame: slab images (host, L2), warp meshes (host, L1) and
    /// GL textures + mesh buffers (GL path, L1; driver memory, in host RAM on llvmpipe).
    std::uint64_t hostCacheBytes = 0, meshCacheBytes = 0, gpuCacheBytes = 0;
    std::string compositor;  ///< "cpu" or "gl (<renderer string>)"
    int fadeAxis = -1;       ///< the other set blended in (switchFadeFrames, switchBlendDegrees), or -1
    float fadeWeight = 0.0f; ///< its weight in this frame
};

/// A camera in the visibility module's terms.
ViewFrustum toViewFrustum(const Camera& camera);

class SlabRenderer
{
public:
    /// `density` (HU) and `lumen` must share one affine transform; `sets` are the lumen's slab
    /// sets (buildSlabSets or loadSlabSets). Throws Error on inconsistent inputs.
    SlabRenderer(openvdb::FloatGrid::ConstPtr density, openvdb::BoolGrid::ConstPtr lumen,
                 std::shared_ptr<const SlabSets> sets, TransferFunction transferFunction,
                 const SlabRenderOptions& options = {}, ShadingParameters shading = {});
    /// From an asset: its stored slab sets when present, else built at the default thickness
    /// (slabSetsOf(asset)); for another thickness give the constructor slabSetsOf(asset, d).
    static std::unique_ptr<SlabRenderer> fromAsset(const Asset& asset, TransferFunction transferFunction,
                                                   const SlabRenderOptions& options = {});
    ~SlabRenderer();
    SlabRenderer(const SlabRenderer&) = delete;
    SlabRenderer& operator=(const SlabRenderer&) = delete;

    /// Renders one frame into memory. Not thread-safe (the caches are state): one thread at a
    /// time, which may change between calls (a headless GL context is current only during a
    /// call, and the caller's EGL context is current again after it). Deterministic for a given
    /// sequence of frames, independent of the thread count.
    Image render(const Camera& camera, SlabFrameStats* stats = nullptr);
    /// The same frame into `out`, reusing its storage when it already has the camera's size (a
    /// viewer's frame loop then allocates and clears no 5 MB image per 512^2 frame: the CPU
    /// compositor clears each tile as it starts it, in parallel).
    void render(const Camera& camera, Image& out, SlabFrameStats* stats = nullptr);

    /// Embedding: composites into the caller's framebuffer object `fbo` of the GL context that is
    /// current on this thread (viewport = camera size, y up as GL expects), blending over what is
    /// there with premultiplied alpha. Needs a renderer made with `useCurrentGlContext` and a
    /// GL 3.3 core context; throws Error otherwise.
    void renderToFramebuffer(const Camera& camera, unsigned int fbo, SlabFrameStats* stats = nullptr);

    /// Prefetch (the paper's future work, sec. 9): ray casts into the host cache (L2) the slab
    /// images that render() will look up for the `upcoming` cameras (nearest first: the next frames
    /// of a fly-through path) and that it does not hold yet, at most `maxImages` of them. Nothing
    /// is composited, and the set choice's history is left alone (each upcoming frame's set is its
    /// hysteresis choice run forward from the current one). Called between frames with a small
    /// budget, it spreads the casts of a slab-set switch or a turn over the frames before it;
    /// frames are the same bits with or without it (a cached image equals a fresh one). The exact
    /// layers are not cached, so not prefetched. Returns the images it brought into L2, cast or
    /// read from the disk database (0 with CacheMode::None). Its disk database reads, writes and
    /// evictions are added to `stats` when given (the frame that paid for them).
    /// Not thread-safe, like render().
    std::size_t prefetch(const std::vector<Camera>& upcoming, std::size_t maxImages,
                         SlabFrameStats* stats = nullptr);

    /// Drops every cached slab image and resource held in memory (the disk database stays: its
    /// images are keyed by their inputs).
    void clearCaches();
    const SlabRenderOptions& options() const { return mOptions; }
    /// "cpu" or "gl (...)": the compositor this renderer uses.
    std::string compositorName() const;
    /// Why Auto chose what it chose (for the CLI to print).
    std::string compositorReason() const;
    /// The disk database's folder for this renderer's inputs (empty without one).
    std::string diskCacheFolder() const;
    const ReferenceRenderer& caster() const;
    /// Replaces SlabRenderOptions::interrupter (e.g. one that lives for a call: Python's Ctrl-C).
    void setInterrupter(Interrupter* interrupter);
    const SlabSets& slabSets() const { return *mSets; }

    struct Impl;

private:
    /// One frame with the set chosen with hysteresis, or of set `forcedAxis` (>= 0: the choice
    /// and its history are left alone).
    void frame(const Camera& camera, Image* out, unsigned int fbo, SlabFrameStats* stats, int forcedAxis = -1,
               bool fillHoles = true);

    std::unique_ptr<Impl> mImpl;
    std::shared_ptr<const SlabSets> mSets;
    SlabRenderOptions mOptions;
};

/// The cameras of the up to `ahead` frames after frame `f` of a path of `frames` frames
/// (`cameraAt(g)`: frame g's camera): what SlabRenderer::prefetch() takes once frame f is drawn.
template <class CameraAt>
std::vector<Camera> camerasAhead(std::size_t f, std::size_t ahead, std::size_t frames,
                                 const CameraAt& cameraAt)
{
    std::vector<Camera> next;
    for (std::size_t g = f + 1; g < frames && g - f <= ahead; ++g) next.push_back(cameraAt(g));
    return next;
}

} // namespace vdbslab
