// vdbslab: the slab-based renderer's frame loop (Li, Kaufman, Kreeger 2001, sec. 5-6; the design
// and its measurements are in docs/slab-renderer.md).
//
// By default every slab is projected along the (quantized) view direction, as in the paper; the
// alternative, along the direction from the eye to each slab, keeps images valid while the head
// turns in place but measured less accurate along fly-throughs (docs/slab-renderer.md).
#include <vdbslab/render/SlabRenderer.h>

#include <vdbslab/asset/Asset.h>

#include "render/Compositor.h"
#include "render/FrameCheck.h"
#include "render/HoleFill.h"
#include "render/LruCache.h"
#include "render/NearField.h"
#include "render/SlabImage.h"
#include "render/SlabImageStore.h"
#include "render/WarpMesh.h"
#include "util/ParallelFor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <unordered_set>

namespace vdbslab {

using namespace render_detail;

WarpMode parseWarpMode(const std::string& n)
{
    if (n == "plane") return WarpMode::Plane;
    if (n == "portal") return WarpMode::Portal;
    if (n == "mesh") return WarpMode::Mesh;
    if (n == "mipmesh") return WarpMode::MipMesh;
    throw Error("unknown warp mode '" + n + "' (plane, portal, mesh, mipmesh)");
}

CacheMode parseCacheMode(const std::string& n)
{
    if (n == "none") return CacheMode::None;
    if (n == "host") return CacheMode::Host;
    if (n == "host+texture" || n == "texture") return CacheMode::HostAndTexture;
    throw Error("unknown cache mode '" + n + "' (none, host, host+texture)");
}

CompositorKind parseCompositor(const std::string& n)
{
    if (n == "auto") return CompositorKind::Auto;
    if (n == "cpu") return CompositorKind::Cpu;
    if (n == "gl") return CompositorKind::Gl;
    throw Error("unknown compositor '" + n + "' (auto, cpu, gl)");
}

const char* toString(WarpMode m)
{
    switch (m) {
    case WarpMode::Plane:
        return "plane";
    case WarpMode::Portal:
        return "portal";
    case WarpMode::Mesh:
        return "mesh";
    case WarpMode::MipMesh:
        return "mipmesh";
    }
    return "?";
}

const char* toString(CacheMode m)
{
    switch (m) {
    case CacheMode::None:
        return "none";
    case CacheMode::Host:
        return "host";
    case CacheMode::HostAndTexture:
        return "host+texture";
    }
    return "?";
}

ViewFrustum toViewFrustum(const Camera& c)
{
    ViewFrustum f;
    f.eye = c.eye, f.direction = c.direction, f.up = c.up;
    f.fovYDeg = c.fovYDegrees;
    f.aspect = double(c.width) / double(c.height);
    f.nearMm = c.nearMm;
    return f;
}

namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0)
{
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// The one interrupter of a frame's ray casts (slab images cast in parallel, exact layers, holes),
/// polled by one thread at a time: interrupters need not be thread-safe (the CLI's draws a bar).
class SerialInterrupter : public Interrupter
{
public:
    Interrupter* inner = nullptr;
    bool wasInterrupted(int) override
    {
        const std::lock_guard<std::mutex> lock(mMutex);
        return inner && inner->wasInterrupted(-1);
    }

private:
    std::mutex mMutex;
};

/// The options of the slab renderer's own ray casts (slab images, exact layers, holes), which
/// poll `polls` (null: none).
ReferenceRenderOptions castOptions(const SlabRenderOptions& o, Interrupter* polls = nullptr)
{
    ReferenceRenderOptions ro;
    ro.interrupter = polls;
    ro.stepVoxels = o.stepVoxels;
    ro.shading = o.shading;
    ro.threaded = o.threaded;
    ro.terminationAlpha = o.terminationAlpha;
    ro.refineThreshold = o.exactRefineThreshold; // renderClipped's coarse grid only
    return ro;
}

/// Step 5 of a frame: the holes of `frame` (and of `second`, blended with it) cast exactly
/// (HoleFill.h), counted and timed in `st`. False when there were none (the frame is unchanged).
bool castHoles(const ReferenceRenderer& caster, const Camera& camera, const SlabRenderOptions& o,
               Interrupter* polls, Image& frame, Image* second, SlabFrameStats& st)
{
    const auto t = Clock::now();
    st.holePixels = fillHoles(caster, camera, castOptions(o, polls), o.holeFillAlpha, frame, second);
    st.msHoles = msSince(t);
    return st.holePixels > 0;
}

/// Cache key of a slab image: slab (26 bits), axis (2), sign (1), slope indices (9 + 9, |i| < 256
/// since the tolerance is >= 0.5 degrees), front cut in half voxels relative to the box (17; 0 =
/// none). Distinct images always get distinct keys within those ranges, which the constructor
/// and the slab sets guarantee (ids < 2^26, cuts within the box).
std::uint64_t imageKey(int axis, std::uint32_t slab, const SlabDirection& d, const Slab& sl)
{
    std::uint64_t front = 0;
    if (d.front2 != SlabDirection::kNoFront)
        front = std::uint64_t(std::clamp(d.front2 - 2 * (sl.box.min()[axis] - 8) + 1, 1, (1 << 17) - 1));
    return std::uint64_t(slab & ((1u << 26) - 1)) << 38 | std::uint64_t(axis) << 36 |
           std::uint64_t(d.sigma > 0) << 35 | std::uint64_t(d.iu + 256) << 26 |
           std::uint64_t(d.iv + 256) << 17 | front;
}

/// Warp meshes of one slab image: one, or the mipmesh levels.
struct WarpSet
{
    std::vector<WarpMesh> levels;
    std::size_t bytes() const
    {
        std::size_t b = sizeof(*this);
        for (const WarpMesh& m : levels) b += m.bytes();
        return b;
    }
};

/// One visible slab of a frame: its front-to-back distances, quantized projection and cache key.
struct Entry
{
    std::uint32_t slab;
    double layerDist, boxDist;
    SlabDirection dir;
    std::uint64_t key;
};

} // namespace

struct SlabRenderer::Impl
{
    std::unique_ptr<ReferenceRenderer> caster;
    /// Deferred shading (SlabRenderOptions::deferredShading with shading): the caster's lighting,
    /// which the compositor applies per fragment; null when the slab images are lit.
    const ShadingParameters* lit = nullptr;
    openvdb::BoolGrid::ConstPtr lumen;
    std::unique_ptr<SlabVisibility> visibility;
    LruCache<SlabImage> hostCache;
    std::unique_ptr<SlabImageStore> disk; ///< L3 (SlabRenderOptions::diskCachePath), or null
    LruCache<WarpSet> meshCache;
    CpuCompositor cpu;
    std::unique_ptr<GlCompositor> gl;
    std::string compositorReason;
    /// The set choice's state: the last frame's set (hysteresis) and, with switchFadeFrames, the
    /// old set and the frames it still fades over.
    struct SetSchedule
    {
        int previousAxis = -1;
        int fadeAxis = -1, fadeLeft = 0;
    } schedule;
    Image blendScratch;   ///< the other set's frame when two are blended
    Image presentScratch; ///< renderToFramebuffer's blended frame, composited in memory
    VisibleSet visible;
    /// Keys of L2 images that prefetch() cast and no frame has used yet (SlabFrameStats::prefetchHits).
    std::unordered_set<std::uint64_t> prefetched;
    std::vector<std::vector<std::uint32_t>> orders;
    std::vector<std::vector<float>> orderScratch; ///< per draw item (the orders are made in parallel)
    SerialInterrupter serialPolls; ///< SlabRenderOptions::interrupter, polled one thread at a time
    Interrupter* polls() { return serialPolls.inner ? &serialPolls : nullptr; }
};

SlabRenderer::SlabRenderer(openvdb::FloatGrid::ConstPtr density, openvdb::BoolGrid::ConstPtr lumen,
                           std::shared_ptr<const SlabSets> sets, TransferFunction tf,
                           const SlabRenderOptions& o, ShadingParameters shading)
    : mImpl(std::make_unique<Impl>()), mSets(std::move(sets)), mOptions(o)
{
    if (!density || !lumen || !mSets) throw Error("slab renderer: density, lumen and slab sets are required");
    if (!lumen->transform().isLinear() || !(density->transform() == lumen->transform()))
        throw Error("slab renderer: density and lumen grids must share one affine transform");
    castOptions(o).validate(); // step, termination and refinement of its ray casts
    if (!(o.toleranceDeg >= 0.5 && o.toleranceDeg <= 45.0))
        throw Error("slab renderer: reuse tolerance must be in [0.5, 45] degrees");
    if (!(o.pixelSpacingVoxels >= 0.05 && o.pixelSpacingVoxels <= 8.0))
        throw Error("slab renderer: slab pixel spacing must be in [0.05, 8] voxels");
    if (o.marginVoxels < 0 || o.marginVoxels > 64)
        throw Error("slab renderer: margin must be in [0, 64] voxels");
    if (o.meshGridPixels < 1 || o.meshGridPixels > 256 || o.mipmeshBaseGridPixels < 1 ||
        o.mipmeshBaseGridPixels > 256)
        throw Error("slab renderer: mesh grids must be in [1, 256] pixels");
    if (!(o.meshPlanarToleranceVoxels >= 0.0 && o.meshPlanarToleranceVoxels <= 64.0))
        throw Error("slab renderer: mesh planar tolerance must be in [0, 64] voxels");
    if (o.meshMergeLevels < 0 || o.meshMergeLevels > 6)
        throw Error("slab renderer: mesh merge levels must be in [0, 6]");
    if (!(o.mipmeshScreenErrorPx > 0.0)) throw Error("slab renderer: mipmesh screen error must be > 0");
    if (o.exactPixelPitch < 1 || o.exactPixelPitch > 16)
        throw Error("slab renderer: exact layers' pixel pitch must be in [1, 16]");
    if (!(o.exactRefineThreshold >= 0.0f && o.exactRefineThreshold <= 1.0f))
        throw Error("slab renderer: exact layers' refine threshold must be in [0, 1]");
    if (o.switchFadeFrames < 0 || o.switchFadeFrames > 1000)
        throw Error("slab renderer: switch fade must be in [0, 1000] frames");
    if (!(o.switchBlendDegrees >= 0.0 && o.switchBlendDegrees <= 45.0))
        throw Error("slab renderer: switch blend band must be in [0, 45] degrees");
    // The blend (on by default) would silently take the fade's place.
    if (o.switchFadeFrames > 0 && o.switchBlendDegrees > 0.0)
        throw Error(
            "slab renderer: a switch fade needs the switch blend off (switchBlendDegrees 0): they are "
            "alternatives");
    if (!(o.holeFillAlpha >= 0.0f && o.holeFillAlpha <= 1.0f))
        throw Error("slab renderer: hole fill opacity must be in [0, 1]");
    if (!(o.nearFieldMm >= 0.0 && o.nearFieldMm <= 1e6))
        throw Error("slab renderer: near field must be in [0, 1e6] mm");
    if (o.nearFieldPixelPitch < 1 || o.nearFieldPixelPitch > 16)
        throw Error("slab renderer: near field's pixel pitch must be in [1, 16]");
    for (int a = 0; a < 3; ++a)
        if ((*mSets)[a].slabs.size() >= (std::size_t(1) << 26))
            throw ResourceError("slab renderer: more than 2^26 slabs in one set (cache keys hold 26 bits)");
    mImpl->caster = std::make_unique<ReferenceRenderer>(std::move(density), std::move(tf), shading);
    if (o.shading && o.deferredShading) mImpl->lit = &mImpl->caster->shading();
    mImpl->lumen = std::move(lumen);
    mImpl->serialPolls.inner = o.interrupter;
    // The wall beyond a layer plane is drawn by the next layer's slabs whose sub-volume (box grown
    // by the margin in-plane) holds it: exactly the wall slabs the culling lists with this margin.
    VisibilityOptions vo = o.visibility;
    vo.wallMarginVoxels = o.marginVoxels;
    mImpl->visibility = std::make_unique<SlabVisibility>(*mSets, *mImpl->lumen, vo);
    mImpl->hostCache = LruCache<SlabImage>(o.cache == CacheMode::None ? 0 : o.hostCacheBytes);
    if (!o.diskCachePath.empty() && o.cache != CacheMode::None)
        mImpl->disk = std::make_unique<SlabImageStore>(
            o.diskCachePath,
            slabImageDigest(mImpl->caster->grid(), *mSets, mImpl->caster->transferFunction(), shading, o),
            o.diskCacheBytes, mImpl->lit != nullptr);
    mImpl->meshCache = LruCache<WarpSet>(o.cache == CacheMode::HostAndTexture ? o.textureCacheBytes : 0);

    const std::size_t glBudget = o.cache == CacheMode::HostAndTexture ? o.textureCacheBytes : 0;
    if (o.useCurrentGlContext) {
        mImpl->gl = GlCompositor::createForCurrentContext();
        mImpl->gl->setCacheBudget(glBudget);
        mImpl->compositorReason = "the caller's GL context (" + mImpl->gl->renderer() + ")";
    } else if (o.compositor == CompositorKind::Cpu) {
        mImpl->compositorReason = "cpu compositor requested";
    } else {
        try {
            auto gl = GlCompositor::createHeadless();
            gl->setCacheBudget(glBudget);
            if (o.compositor == CompositorKind::Auto && gl->isSoftware()) {
                // Measured (docs/slab-renderer.md, "CPU compositor against llvmpipe"): the CPU
                // compositor is faster than Mesa's software rasterizers along fly-throughs on the same
                // cores, starts without a context and gives the same bits on every machine.
                mImpl->compositorReason = "GL renderer " + gl->renderer() +
                                          " is software; the CPU compositor is faster here: using cpu";
            } else {
                mImpl->compositorReason =
                    "GL renderer " + gl->renderer() +
                    (o.compositor == CompositorKind::Gl ? " (requested)" : " (hardware)");
                mImpl->gl = std::move(gl);
            }
        } catch (const Error& e) {
            if (o.compositor == CompositorKind::Gl) throw;
            mImpl->compositorReason = std::string("no usable GL (") + e.what() + "): using cpu";
        }
    }
}

std::unique_ptr<SlabRenderer> SlabRenderer::fromAsset(const Asset& asset, TransferFunction tf,
                                                      const SlabRenderOptions& options)
{
    if (!asset.density || !asset.lumen) throw Error("slab renderer: asset has no density or lumen grid");
    return std::make_unique<SlabRenderer>(asset.density, asset.lumen,
                                          std::make_shared<const SlabSets>(slabSetsOf(asset)), std::move(tf),
                                          options);
}

SlabRenderer::~SlabRenderer() = default;

void SlabRenderer::setInterrupter(Interrupter* interrupter)
{
    mOptions.interrupter = interrupter;
    mImpl->serialPolls.inner = interrupter;
}

const ReferenceRenderer& SlabRenderer::caster() const
{
    return *mImpl->caster;
}

std::string SlabRenderer::compositorName() const
{
    return mImpl->gl ? "gl (" + mImpl->gl->renderer() + ")" : "cpu";
}

std::string SlabRenderer::diskCacheFolder() const
{
    return mImpl->disk ? mImpl->disk->folder() : std::string();
}

std::string SlabRenderer::compositorReason() const
{
    return mImpl->compositorReason;
}

void SlabRenderer::clearCaches()
{
    mImpl->hostCache.clear();
    mImpl->meshCache.clear();
    mImpl->prefetched.clear();
    if (mImpl->gl) mImpl->gl->clearCache();
}

namespace {

/// The sets one render() frame draws: `first`, and `second` (-1: none) blended in at `weight`.
struct FrameSets
{
    int first = -1, second = -1;
    float weight = 0.0f;
};

/// The sets of the next render() frame for `view`, advancing the schedule as that frame does:
/// with switchBlendDegrees the two nearest axes near their boundary (no history), else the
/// hysteresis choice and, for switchFadeFrames frames after it changes, the old set fading out.
/// prefetch() runs the same schedule forward on a copy, so it casts what the frames will draw.
FrameSets nextFrameSets(const SlabVisibility& visibility, const SlabRenderOptions& o, const ViewFrustum& view,
                        SlabRenderer::Impl::SetSchedule& sc)
{
    FrameSets f;
    if (o.switchBlendDegrees > 0.0) {
        const SlabVisibility::NearestAxes n = visibility.nearestAxes(view);
        f.first = sc.previousAxis = n.first;
        sc.fadeLeft = 0;
        if (n.gapDeg < o.switchBlendDegrees)
            f.second = n.second, f.weight = float(0.5 * (1.0 - n.gapDeg / o.switchBlendDegrees));
        return f;
    }
    const int before = sc.previousAxis, frames = o.switchFadeFrames;
    f.first = sc.previousAxis = visibility.chooseAxis(view, sc.previousAxis);
    if (frames > 0 && before >= 0 && f.first != before) sc.fadeAxis = before, sc.fadeLeft = frames;
    if (frames > 0 && sc.fadeLeft > 0 && sc.fadeAxis != f.first) {
        // The old set's weight falls n / (n + 1), ..., 1 / (n + 1).
        f.second = sc.fadeAxis, f.weight = float(sc.fadeLeft) / float(frames + 1);
        --sc.fadeLeft;
    } else {
        sc.fadeLeft = 0;
    }
    return f;
}

/// Everything prepared for one frame: slab images and meshes, front to back.
struct FramePlan
{
    std::vector<std::shared_ptr<const SlabImage>> images;
    std::vector<std::shared_ptr<const WarpSet>> meshes;
    std::vector<DrawItem> items;
};

/// Step 1 of a frame: the visible slabs of set `axis` (orthographic views: every slab of the set),
/// front to back by the distance from the eye to the slab's layer along the axis, then to its box,
/// each with its quantized projection direction and cache key.
std::vector<Entry> planSlabs(SlabRenderer::Impl& im, const SlabSet& set, const SlabRenderOptions& o,
                             const Camera& camera, int axis)
{
    const openvdb::math::Transform& xf = im.lumen->transform();
    const openvdb::Vec3d eye = xf.worldToIndex(camera.eye);
    const openvdb::Vec3d viewDir =
        (xf.worldToIndex(camera.eye + camera.direction.unitSafe()) - eye).unitSafe();
    if (camera.orthographic) {
        im.visible.slabs.resize(set.slabs.size());
        for (std::uint32_t s = 0; s < set.slabs.size(); ++s) im.visible.slabs[s] = s;
    } else {
        im.visibility->query(toViewFrustum(camera), axis, im.visible);
    }
    const std::vector<std::uint32_t>& vis = im.visible.slabs;
    std::vector<Entry> entries;
    entries.reserve(vis.size());
    for (const std::uint32_t s : vis) {
        const Slab& sl = set.slabs[s];
        const double w0 = sl.box.min()[axis] - 0.5, w1 = sl.box.max()[axis] + 0.5;
        const double layerDist = std::max({0.0, w0 - eye[axis], eye[axis] - w1});
        double boxDist2 = 0.0;
        openvdb::Vec3d centre;
        for (int a = 0; a < 3; ++a) {
            const double lo = sl.box.min()[a] - 0.5, hi = sl.box.max()[a] + 0.5;
            const double d = std::max({0.0, lo - eye[a], eye[a] - hi});
            boxDist2 += d * d;
            centre[a] = 0.5 * (lo + hi);
        }
        // Projection direction: towards the slab (default) or the view direction, pointing away
        // from the eye along the axis whenever the eye is outside the slab's layer range.
        openvdb::Vec3d d = viewDir;
        if (layerDist > 0.0) {
            if (o.perSlabDirection) d = centre - eye;
            const double side = centre[axis] - eye[axis];
            if (d[axis] * side < 0.0) d[axis] = -d[axis];
        }
        SlabDirection q = quantizeDirection(d, axis, o.toleranceDeg);
        // A slab around the eye's plane: only what lies ahead of the eye can be seen along q.
        if (layerDist == 0.0)
            q.front2 = q.sigma > 0 ? int(std::floor(2.0 * eye[axis])) : int(std::ceil(2.0 * eye[axis]));
        entries.push_back({s, layerDist, std::sqrt(boxDist2), q, imageKey(axis, s, q, sl)});
    }
    std::stable_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
        return a.layerDist != b.layerDist ? a.layerDist < b.layerDist : a.boxDist < b.boxDist;
    });
    return entries;
}

/// Takes the slabs of the `exactLayers` layers nearest the eye (index position `eyeAxis` along
/// the set's axis) out of `entries`; returns how many, with the union of their sub-volumes in `clip`.
std::uint32_t takeExactLayers(std::vector<Entry>& entries, const SlabSet& set, const SlabRenderOptions& o,
                              double eyeAxis, openvdb::BBoxd& clip)
{
    if (o.exactLayers <= 0) return 0;
    std::uint32_t taken = 0;
    std::size_t kept = 0;
    const std::int64_t eyeLayer = layerOfPosition(eyeAxis, set.thickness);
    for (const Entry& e : entries) {
        const std::int64_t dl = std::abs(std::int64_t(set.slabs[e.slab].layer) - eyeLayer);
        if (dl < o.exactLayers) {
            clip.expand(slabSubVolume(set, e.slab, o.marginVoxels));
            ++taken;
        } else {
            entries[kept++] = e;
        }
    }
    entries.resize(kept);
    return taken;
}

/// The slab images of entries[which[k]] into images[which[k]]: read from the disk database (L3)
/// when it holds them, else ray cast (in parallel) and written to it. Returns the images cast.
std::size_t obtainImages(SlabRenderer::Impl& im, const SlabSet& set, const SlabRenderOptions& o,
                         const std::vector<Entry>& entries, const std::vector<std::size_t>& which,
                         std::vector<std::shared_ptr<const SlabImage>>& images, SlabFrameStats* st)
{
    std::vector<SlabProjection> proj(which.size());
    std::vector<std::size_t> cast;
    for (std::size_t k = 0; k < which.size(); ++k) {
        const Entry& e = entries[which[k]];
        proj[k] = makeProjection(set, e.slab, e.dir, o.toleranceDeg, o.pixelSpacingVoxels, o.marginVoxels);
        if (im.disk) images[which[k]] = im.disk->read(e.key, proj[k]);
        if (!images[which[k]])
            cast.push_back(k);
        else if (st)
            ++st->diskHits;
    }
    ReferenceRenderOptions ro = castOptions(o, im.polls());
    if (im.lit) ro.shading = false, ro.normals = true; // lit per fragment by the compositor
    auto renderOne = [&](std::size_t c) {
        const std::size_t k = cast[c];
        images[which[k]] = std::make_shared<const SlabImage>(renderSlabImage(*im.caster, proj[k], ro));
    };
    util_detail::forEachIndex(o.threaded, cast.size(), renderOne);
    if (im.disk) {
        const std::uint64_t evictions = im.disk->evictions, writes = im.disk->writes;
        for (const std::size_t k : cast) im.disk->write(entries[which[k]].key, *images[which[k]]);
        if (st) {
            st->diskWrites += im.disk->writes - writes;
            st->diskEvictions += im.disk->evictions - evictions;
            st->diskCacheBytes = im.disk->bytes();
        }
    }
    return cast.size();
}

} // namespace

Image SlabRenderer::render(const Camera& camera, SlabFrameStats* stats)
{
    Image out;
    render(camera, out, stats);
    return out;
}

void SlabRenderer::render(const Camera& camera, Image& out, SlabFrameStats* stats)
{
    Impl& im = *mImpl;
    SlabFrameStats st;
    // Blends set `axis`'s frame of this camera into `out` at weight w (linear in premultiplied
    // colour; the nearer depth). Both frames' holes are filled before, in one cast.
    auto blendIn = [&](int axis, float w) {
        SlabFrameStats fs;
        Image& other = im.blendScratch; // reused: no new 5 MB image per blended frame
        frame(camera, &other, 0, &fs, axis, false);
        if (mOptions.holeFillAlpha > 0.0f) {
            castHoles(*im.caster, camera, mOptions, mImpl->polls(), out, &other, fs);
            fs.msTotal += fs.msHoles;
        }
        for (std::size_t i = 0; i < out.rgba.size(); ++i) out.rgba[i] += w * (other.rgba[i] - out.rgba[i]);
        for (std::size_t i = 0; i < out.depth.size(); ++i)
            out.depth[i] = std::min(out.depth[i], other.depth[i]);
        st.fadeAxis = axis, st.fadeWeight = w;
        st.msTotal += fs.msTotal;
        st.slabsRendered += fs.slabsRendered;
        st.triangles += fs.triangles, st.fragments += fs.fragments;
        st.holePixels += fs.holePixels, st.msHoles += fs.msHoles;
    };
    camera.validate();
    const FrameSets sets = nextFrameSets(*im.visibility, mOptions, toViewFrustum(camera), im.schedule);
    frame(camera, &out, 0, &st, sets.first, sets.second < 0);
    if (sets.second >= 0) blendIn(sets.second, sets.weight);
    if (mOptions.castsNearField()) { // once, over the blended frame: it is no set's
        const auto t = Clock::now();
        ReferenceRenderOptions ro = castOptions(mOptions, mImpl->polls());
        ro.refineThreshold = 0.0f;
        st.nearFieldRays = render_detail::castNearField(*im.caster, camera, ro, mOptions.nearFieldMm,
                                                        mOptions.nearFieldPixelPitch, out);
        st.msNearField = msSince(t);
        st.msTotal += st.msNearField;
    }
    if (stats) *stats = st;
    render_detail::checkFrame(out, "slab renderer");
}

void SlabRenderer::renderToFramebuffer(const Camera& camera, unsigned int fbo, SlabFrameStats* stats)
{
    Impl& im = *mImpl;
    if (!im.gl) throw Error("slab renderer: rendering into a GL framebuffer needs the GL compositor");
    // A headless compositor's context is not the host's: `fbo` would name nothing there.
    if (!mOptions.useCurrentGlContext)
        throw Error("slab renderer: rendering into the host's GL framebuffer needs a renderer made for "
                    "its context (SlabRenderOptions::useCurrentGlContext)");
    camera.validate();
    // The sets render() would draw. One: composite straight into the framebuffer. Two (a blend
    // or a fade), or a near field in front: the frame is render()'s, composited in memory, then
    // drawn over `fbo`.
    Impl::SetSchedule next = im.schedule;
    const FrameSets sets = nextFrameSets(*im.visibility, mOptions, toViewFrustum(camera), next);
    if (sets.second < 0 && !mOptions.castsNearField()) {
        im.schedule = next;
        frame(camera, nullptr, fbo, stats, sets.first);
        return;
    }
    render(camera, im.presentScratch, stats); // runs the same schedule step itself
    im.gl->present(fbo, im.presentScratch);
}

std::size_t SlabRenderer::prefetch(const std::vector<Camera>& upcoming, std::size_t maxImages,
                                   SlabFrameStats* stats)
{
    Impl& im = *mImpl;
    const SlabRenderOptions& o = mOptions;
    if (o.cache == CacheMode::None || maxImages == 0) return 0;
    for (const Camera& c : upcoming) c.validate();
    // The images the upcoming frames will look up, nearest frame first: each frame's sets come
    // from the set schedule run forward on a copy (render() keeps its own), the blended or
    // fading second set included.
    std::vector<Entry> wanted[3];
    std::unordered_set<std::uint64_t> seen;
    std::size_t count = 0;
    Impl::SetSchedule schedule = im.schedule;
    const openvdb::math::Transform& xf = im.lumen->transform();
    for (std::size_t f = 0; f < upcoming.size() && count < maxImages; ++f) {
        const Camera& camera = upcoming[f];
        const FrameSets sets = nextFrameSets(*im.visibility, o, toViewFrustum(camera), schedule);
        for (const int axis : {sets.first, sets.second}) {
            if (axis < 0) continue;
            const SlabSet& set = (*mSets)[axis];
            std::vector<Entry> entries = planSlabs(im, set, o, camera, axis);
            openvdb::BBoxd clip; // the exact layers are cast per frame, never cached
            takeExactLayers(entries, set, o, xf.worldToIndex(camera.eye)[axis], clip);
            for (const Entry& e : entries) {
                if (count == maxImages) break;
                if (!seen.insert(e.key).second || im.hostCache.contains(e.key)) continue;
                wanted[axis].push_back(e);
                ++count;
            }
        }
    }
    for (int a = 0; a < 3; ++a) {
        std::vector<std::size_t> all(wanted[a].size());
        for (std::size_t k = 0; k < all.size(); ++k) all[k] = k;
        std::vector<std::shared_ptr<const SlabImage>> images(all.size());
        obtainImages(im, (*mSets)[a], o, wanted[a], all, images, stats);
        for (std::size_t k = 0; k < all.size(); ++k) {
            im.hostCache.insert(wanted[a][k].key, images[k], images[k]->bytes());
            im.prefetched.insert(wanted[a][k].key);
        }
    }
    // Forget prefetched keys evicted before any frame used them (a path that changed course).
    if (im.prefetched.size() > 2 * im.hostCache.size() + 64)
        for (auto it = im.prefetched.begin(); it != im.prefetched.end();)
            it = im.hostCache.contains(*it) ? std::next(it) : im.prefetched.erase(it);
    return count;
}

void SlabRenderer::frame(const Camera& camera, Image* out, unsigned int fbo, SlabFrameStats* statsOut,
                         int forcedAxis, bool holes)
{
    const auto t0 = Clock::now();
    camera.validate();
    Impl& im = *mImpl;
    const SlabRenderOptions& o = mOptions;
    checkInterrupt(im.polls());
    SlabFrameStats st;
    st.compositor = compositorName();
    const openvdb::math::Transform& xf = im.lumen->transform();
    const openvdb::Vec3d eye = xf.worldToIndex(camera.eye);

    // 1. Slab set (with hysteresis) and the visible slabs, front to back.
    const int axis = forcedAxis >= 0
                         ? forcedAxis
                         : im.visibility->chooseAxis(toViewFrustum(camera), im.schedule.previousAxis);
    if (forcedAxis < 0) im.schedule.previousAxis = axis;
    st.axis = axis;
    const SlabSet& set = (*mSets)[axis];
    std::vector<Entry> entries = planSlabs(im, set, o, camera, axis);
    st.slabsVisible = std::uint32_t(entries.size());
    st.msVisibility = msSince(t0);

    // 2a. The eye's layer, exactly: the camera's rays clipped to the union of its slabs.
    const auto te = Clock::now();
    Image front;
    openvdb::BBoxd clip;
    st.slabsExact = takeExactLayers(entries, set, o, eye[axis], clip);
    if (st.slabsExact > 0)
        front = renderClipped(*im.caster, camera, clip, castOptions(o, im.polls()), o.exactPixelPitch);
    st.msEyeLayer = msSince(te);

    // 2b. Slab images: L2 hits, the rest ray cast in parallel.
    const auto t1 = Clock::now();
    FramePlan plan;
    plan.images.resize(entries.size());
    std::vector<std::size_t> missing;
    for (std::size_t i = 0; i < entries.size(); ++i) {
        plan.images[i] = im.hostCache.find(entries[i].key);
        if (!plan.images[i])
            missing.push_back(i);
        else if (im.prefetched.erase(entries[i].key))
            ++st.prefetchHits;
    }
    st.hostHits = entries.size() - missing.size();
    st.hostMisses = missing.size();
    const std::size_t cast = obtainImages(im, set, o, entries, missing, plan.images, &st);
    const std::uint64_t evictionsBefore = im.hostCache.evictions;
    for (const std::size_t i : missing)
        im.hostCache.insert(entries[i].key, plan.images[i], plan.images[i]->bytes());
    st.hostEvictions = im.hostCache.evictions - evictionsBefore;
    st.slabsRendered = std::uint32_t(cast);
    st.slabsReused = std::uint32_t(entries.size()) - st.slabsRendered;
    st.msSlabRender = msSince(t1);

    // 3. Warp meshes (L1) and the occlusion-compatible triangle order for this eye.
    const auto t2 = Clock::now();
    plan.meshes.resize(entries.size());
    const std::uint64_t meshEvictionsBefore = im.meshCache.evictions;
    std::vector<std::size_t> toBuild;
    for (std::size_t i = 0; i < entries.size(); ++i) {
        plan.meshes[i] = im.meshCache.find(entries[i].key);
        if (!plan.meshes[i]) toBuild.push_back(i);
    }
    // Projected size of a voxel at slab i's nearest point, for the mipmesh's screen error.
    const double pxPerMm = camera.orthographic
                               ? camera.height / camera.orthoHeightMm
                               : 0.5 * camera.height / std::tan(0.5 * camera.fovYDegrees * M_PI / 180.0);
    const double voxelMm = im.caster->voxelSizeMm();
    const double zNear = std::max(camera.nearMm, 1e-3 * voxelMm);
    auto pxPerVoxel = [&](std::size_t i) {
        return camera.orthographic ? pxPerMm * voxelMm
                                   : pxPerMm * voxelMm / std::max(entries[i].boxDist * voxelMm, zNear);
    };
    auto buildOne = [&](std::size_t k) {
        const std::size_t i = toBuild[k];
        auto ws = std::make_shared<WarpSet>();
        const SlabImage& img = *plan.images[i];
        const NonZeroTexels texels(img); // one table for the merged blocks and the blank marks
        switch (o.warp) {
        case WarpMode::Plane:
            ws->levels.push_back(planeMesh(img));
            break;
        case WarpMode::Portal:
            ws->levels.push_back(portalMesh(img, set, entries[i].slab));
            break;
        case WarpMode::Mesh: {
            const PortalFrame frame = portalFrame(img, set, entries[i].slab);
            ws->levels.push_back(quadtreeDepthMesh(img, o.meshGridPixels, &frame, o.meshPlanarToleranceVoxels,
                                                   o.meshMergeLevels, &texels));
            break;
        }
        case WarpMode::MipMesh: {
            const PortalFrame frame = portalFrame(img, set, entries[i].slab);
            // Levels this slab can draw from here (a later, farther use keeps what was built).
            ws->levels =
                mipMesh(img, o.mipmeshBaseGridPixels, &frame, o.mipmeshScreenErrorPx / pxPerVoxel(i));
            break;
        }
        }
        for (WarpMesh& level : ws->levels) markBlankTriangles(level, texels);
        plan.meshes[i] = std::move(ws);
    };
    util_detail::forEachIndex(o.threaded, toBuild.size(), buildOne);
    for (const std::size_t i : toBuild)
        im.meshCache.insert(entries[i].key, plan.meshes[i], plan.meshes[i]->bytes());
    st.textureHits = entries.size() - toBuild.size();
    st.textureMisses = toBuild.size();
    st.textureEvictions = im.meshCache.evictions - meshEvictionsBefore;

    const CameraMap cam = makeCameraMap(camera, xf, im.caster->voxelSizeMm());
    im.orders.resize(entries.size());
    im.orderScratch.resize(entries.size());
    plan.items.resize(entries.size());
    auto orderOne = [&](std::size_t i) {
        const WarpSet& ws = *plan.meshes[i];
        std::size_t level = 0;
        while (level + 1 < ws.levels.size() &&
               ws.levels[level + 1].errorVoxels * pxPerVoxel(i) <= o.mipmeshScreenErrorPx)
            ++level;
        const WarpMesh& mesh = ws.levels[level];
        occlusionOrder(mesh, epipole(plan.images[i]->proj, eye), im.orders[i], im.orderScratch[i]);
        DrawItem& d = plan.items[i];
        d.image = plan.images[i].get();
        d.mesh = &mesh;
        d.order = im.orders[i].data();
        d.triangles = std::uint32_t(im.orders[i].size());
        d.textureKey = entries[i].key;
        d.meshLevel = std::uint32_t(level);
    };
    util_detail::forEachIndex(o.threaded, entries.size(), orderOne);
    st.msWarp = msSince(t2);

    // 4. Compositing.
    const auto t3 = Clock::now();
    CompositeStats cs;
    if (im.gl) {
        const Image* f = front.width > 0 ? &front : nullptr;
        if (out)
            im.gl->composite(cam, plan.items, *out, cs, f, im.lit);
        else if (holes && o.holeFillAlpha > 0.0f) // the host's framebuffer gets the filled frame
            im.gl->compositeInto(fbo, cam, plan.items, cs, f, im.lit, [&](Image& frame) {
                return castHoles(*im.caster, camera, o, im.polls(), frame, nullptr, st);
            });
        else
            im.gl->compositeInto(fbo, cam, plan.items, cs, f, im.lit);
        st.textureHits = cs.textureHits, st.textureMisses = cs.textureMisses;
        st.textureEvictions = cs.textureEvictions;
    } else {
        if (!out) throw Error("slab renderer: rendering into a GL framebuffer needs the GL compositor");
        im.cpu.composite(cam, plan.items, o.terminationAlpha, o.threaded, *out, cs,
                         front.width > 0 ? &front : nullptr, im.lit);
    }
    st.triangles = cs.triangles;
    st.fragments = cs.fragments;
    st.bytesUploaded = cs.bytesUploaded;
    st.hostCacheBytes = im.hostCache.bytes(), st.meshCacheBytes = im.meshCache.bytes();
    st.gpuCacheBytes = cs.gpuCacheBytes;
    st.msComposite = msSince(t3);

    // 5. Holes: pixels that no slab covered, cast exactly (HoleFill.h).
    if (out && holes && o.holeFillAlpha > 0.0f)
        castHoles(*im.caster, camera, o, im.polls(), *out, nullptr, st);
    st.msTotal = msSince(t0);
    if (statsOut) *statsOut = st;
}

} // namespace vdbslab
