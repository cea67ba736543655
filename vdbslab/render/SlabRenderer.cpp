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
#include "render/LruCache.h"
#include "render/SlabImage.h"
#include "render/WarpMesh.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>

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

} // namespace

struct SlabRenderer::Impl
{
    std::unique_ptr<ReferenceRenderer> caster;
    openvdb::BoolGrid::ConstPtr lumen;
    std::unique_ptr<SlabVisibility> visibility;
    LruCache<SlabImage> hostCache;
    LruCache<WarpSet> meshCache;
    CpuCompositor cpu;
    std::unique_ptr<GlCompositor> gl;
    std::string compositorReason;
    int previousAxis = -1;
    int fadeAxis = -1, fadeLeft = 0; ///< switchFadeFrames: the old set and frames still to fade
    VisibleSet visible;
    std::vector<std::vector<std::uint32_t>> orders;
    std::vector<float> orderScratch;
};

SlabRenderer::SlabRenderer(openvdb::FloatGrid::ConstPtr density, openvdb::BoolGrid::ConstPtr lumen,
                           std::shared_ptr<const SlabSets> sets, TransferFunction tf,
                           const SlabRenderOptions& o, ShadingParameters shading)
    : mImpl(std::make_unique<Impl>()), mSets(std::move(sets)), mOptions(o)
{
    if (!density || !lumen || !mSets) throw Error("slab renderer: density, lumen and slab sets are required");
    if (!lumen->transform().isLinear() || !(density->transform() == lumen->transform()))
        throw Error("slab renderer: density and lumen grids must share one affine transform");
    if (!(o.toleranceDeg >= 0.5 && o.toleranceDeg <= 45.0))
        throw Error("slab renderer: reuse tolerance must be in [0.5, 45] degrees");
    if (!(o.pixelSpacingVoxels >= 0.05 && o.pixelSpacingVoxels <= 8.0))
        throw Error("slab renderer: slab pixel spacing must be in [0.05, 8] voxels");
    if (o.marginVoxels < 0 || o.marginVoxels > 64)
        throw Error("slab renderer: margin must be in [0, 64] voxels");
    if (o.meshGridPixels < 1 || o.meshGridPixels > 256 || o.mipmeshBaseGridPixels < 1 ||
        o.mipmeshBaseGridPixels > 256)
        throw Error("slab renderer: mesh grids must be in [1, 256] pixels");
    if (!(o.mipmeshScreenErrorPx > 0.0)) throw Error("slab renderer: mipmesh screen error must be > 0");
    if (o.exactPixelPitch < 1 || o.exactPixelPitch > 16)
        throw Error("slab renderer: exact layers' pixel pitch must be in [1, 16]");
    if (!(o.exactRefineThreshold >= 0.0f && o.exactRefineThreshold <= 1.0f))
        throw Error("slab renderer: exact layers' refine threshold must be in [0, 1]");
    if (o.switchFadeFrames < 0 || o.switchFadeFrames > 1000)
        throw Error("slab renderer: switch fade must be in [0, 1000] frames");
    for (int a = 0; a < 3; ++a)
        if ((*mSets)[a].slabs.size() >= (std::size_t(1) << 26))
            throw ResourceError("slab renderer: more than 2^26 slabs in one set (cache keys hold 26 bits)");
    mImpl->caster = std::make_unique<ReferenceRenderer>(std::move(density), std::move(tf), shading);
    mImpl->lumen = std::move(lumen);
    // The wall beyond a layer plane is drawn by the next layer's slabs whose sub-volume (box grown
    // by the margin in-plane) holds it: exactly the wall slabs the culling lists with this margin.
    VisibilityOptions vo = o.visibility;
    vo.wallMarginVoxels = o.marginVoxels;
    mImpl->visibility = std::make_unique<SlabVisibility>(*mSets, *mImpl->lumen, vo);
    mImpl->hostCache = LruCache<SlabImage>(o.cache == CacheMode::None ? 0 : o.hostCacheBytes);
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
            mImpl->compositorReason =
                "GL renderer " + gl->renderer() +
                (o.compositor == CompositorKind::Gl ? " (requested)"
                 : gl->isSoftware()                 ? " (software, still faster than the CPU compositor "
                                                      "in our measurements: docs/slab-renderer.md)"
                                                    : " (hardware)");
            mImpl->gl = std::move(gl);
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

const ReferenceRenderer& SlabRenderer::caster() const
{
    return *mImpl->caster;
}

std::string SlabRenderer::compositorName() const
{
    return mImpl->gl ? "gl (" + mImpl->gl->renderer() + ")" : "cpu";
}

std::string SlabRenderer::compositorReason() const
{
    return mImpl->compositorReason;
}

void SlabRenderer::clearCaches()
{
    mImpl->hostCache.clear();
    mImpl->meshCache.clear();
    if (mImpl->gl) mImpl->gl->clearCache();
}

namespace {

/// Everything prepared for one frame: slab images and meshes, front to back.
struct FramePlan
{
    std::vector<std::shared_ptr<const SlabImage>> images;
    std::vector<std::shared_ptr<const WarpSet>> meshes;
    std::vector<DrawItem> items;
};

} // namespace

Image SlabRenderer::render(const Camera& camera, SlabFrameStats* stats)
{
    Image out;
    Impl& im = *mImpl;
    const int before = im.previousAxis;
    SlabFrameStats st;
    frame(camera, &out, 0, &st);
    const int n = mOptions.switchFadeFrames;
    if (n > 0 && before >= 0 && st.axis != before) im.fadeAxis = before, im.fadeLeft = n;
    if (n > 0 && im.fadeLeft > 0 && im.fadeAxis != st.axis) {
        // Linear in premultiplied colour: the old set's weight falls n / (n + 1), ..., 1 / (n + 1).
        SlabFrameStats fs;
        Image old;
        frame(camera, &old, 0, &fs, im.fadeAxis);
        const float w = float(im.fadeLeft) / float(n + 1);
        for (std::size_t i = 0; i < out.rgba.size(); ++i) out.rgba[i] += w * (old.rgba[i] - out.rgba[i]);
        for (std::size_t i = 0; i < out.depth.size(); ++i)
            out.depth[i] = std::min(out.depth[i], old.depth[i]);
        st.fadeAxis = im.fadeAxis, st.fadeWeight = w;
        st.msTotal += fs.msTotal;
        st.slabsRendered += fs.slabsRendered;
        st.triangles += fs.triangles, st.fragments += fs.fragments;
        --im.fadeLeft;
    } else {
        im.fadeLeft = 0;
    }
    if (stats) *stats = st;
    render_detail::checkFrame(out, "slab renderer");
    return out;
}

void SlabRenderer::renderToFramebuffer(const Camera& camera, unsigned int fbo, SlabFrameStats* stats)
{
    frame(camera, nullptr, fbo, stats);
}

void SlabRenderer::frame(const Camera& camera, Image* out, unsigned int fbo, SlabFrameStats* statsOut,
                         int forcedAxis)
{
    const auto t0 = Clock::now();
    camera.validate();
    Impl& im = *mImpl;
    const SlabRenderOptions& o = mOptions;
    SlabFrameStats st;
    st.compositor = compositorName();
    const openvdb::math::Transform& xf = im.lumen->transform();
    const openvdb::Vec3d eye = xf.worldToIndex(camera.eye);
    const openvdb::Vec3d viewDir =
        (xf.worldToIndex(camera.eye + camera.direction.unitSafe()) - eye).unitSafe();

    // 1. Slab set and visible slabs (orthographic views: every slab of the set).
    const ViewFrustum frustum = toViewFrustum(camera);
    const int axis = forcedAxis >= 0 ? forcedAxis : im.visibility->chooseAxis(frustum, im.previousAxis);
    if (forcedAxis < 0) im.previousAxis = axis;
    st.axis = axis;
    const SlabSet& set = (*mSets)[axis];
    if (camera.orthographic) {
        im.visible.slabs.resize(set.slabs.size());
        for (std::uint32_t s = 0; s < set.slabs.size(); ++s) im.visible.slabs[s] = s;
    } else {
        im.visibility->query(frustum, axis, im.visible);
    }
    const std::vector<std::uint32_t>& vis = im.visible.slabs;
    st.slabsVisible = std::uint32_t(vis.size());

    // Front to back: by the distance from the eye to the slab's layer along the axis, then to its box.
    struct Entry
    {
        std::uint32_t slab;
        double layerDist, boxDist;
        SlabDirection dir;
        std::uint64_t key;
    };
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
    st.msVisibility = msSince(t0);

    ReferenceRenderOptions ro;
    ro.stepVoxels = o.stepVoxels;
    ro.shading = o.shading;
    ro.threaded = o.threaded;
    ro.terminationAlpha = o.terminationAlpha;
    ro.refineThreshold = o.exactRefineThreshold; // renderClipped's coarse grid only

    // 2a. The eye's layer, exactly: the camera's rays clipped to the union of its slabs.
    const auto te = Clock::now();
    Image front;
    if (o.exactLayers > 0) {
        openvdb::BBoxd clip;
        std::size_t kept = 0;
        const std::int64_t eyeLayer = layerOfPosition(eye[axis], set.thickness);
        for (const Entry& e : entries) {
            const std::int64_t dl = std::abs(std::int64_t(set.slabs[e.slab].layer) - eyeLayer);
            if (dl < o.exactLayers) {
                clip.expand(slabSubVolume(set, e.slab, o.marginVoxels));
                ++st.slabsExact;
            } else {
                entries[kept++] = e;
            }
        }
        entries.resize(kept);
        if (st.slabsExact > 0) front = renderClipped(*im.caster, camera, clip, ro, o.exactPixelPitch);
    }
    st.msEyeLayer = msSince(te);

    // 2b. Slab images: L2 hits, the rest ray cast in parallel.
    const auto t1 = Clock::now();
    FramePlan plan;
    plan.images.resize(entries.size());
    std::vector<std::size_t> missing;
    for (std::size_t i = 0; i < entries.size(); ++i) {
        plan.images[i] = im.hostCache.find(entries[i].key);
        if (!plan.images[i]) missing.push_back(i);
    }
    st.hostHits = entries.size() - missing.size();
    st.hostMisses = missing.size();
    auto renderOne = [&](std::size_t k) {
        const Entry& e = entries[missing[k]];
        const SlabProjection proj =
            makeProjection(set, e.slab, e.dir, o.toleranceDeg, o.pixelSpacingVoxels, o.marginVoxels);
        plan.images[missing[k]] = std::make_shared<const SlabImage>(renderSlabImage(*im.caster, proj, ro));
    };
    if (o.threaded)
        tbb::parallel_for(std::size_t(0), missing.size(), renderOne);
    else
        for (std::size_t k = 0; k < missing.size(); ++k) renderOne(k);
    const std::uint64_t evictionsBefore = im.hostCache.evictions;
    for (const std::size_t i : missing)
        im.hostCache.insert(entries[i].key, plan.images[i], plan.images[i]->bytes());
    st.hostEvictions = im.hostCache.evictions - evictionsBefore;
    st.slabsRendered = std::uint32_t(missing.size());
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
        switch (o.warp) {
        case WarpMode::Plane:
            ws->levels.push_back(planeMesh(img));
            break;
        case WarpMode::Portal:
            ws->levels.push_back(portalMesh(img, set, entries[i].slab));
            break;
        case WarpMode::Mesh: {
            const PortalFrame frame = portalFrame(img, set, entries[i].slab);
            ws->levels.push_back(depthMesh(img, o.meshGridPixels, &frame));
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
        plan.meshes[i] = std::move(ws);
    };
    if (o.threaded)
        tbb::parallel_for(std::size_t(0), toBuild.size(), buildOne);
    else
        for (std::size_t k = 0; k < toBuild.size(); ++k) buildOne(k);
    for (const std::size_t i : toBuild)
        im.meshCache.insert(entries[i].key, plan.meshes[i], plan.meshes[i]->bytes());
    st.textureHits = entries.size() - toBuild.size();
    st.textureMisses = toBuild.size();
    st.textureEvictions = im.meshCache.evictions - meshEvictionsBefore;

    const CameraMap cam = makeCameraMap(camera, xf, im.caster->voxelSizeMm());
    im.orders.resize(entries.size());
    plan.items.resize(entries.size());
    for (std::size_t i = 0; i < entries.size(); ++i) {
        const WarpSet& ws = *plan.meshes[i];
        std::size_t level = 0;
        while (level + 1 < ws.levels.size() &&
               ws.levels[level + 1].errorVoxels * pxPerVoxel(i) <= o.mipmeshScreenErrorPx)
            ++level;
        const WarpMesh& mesh = ws.levels[level];
        occlusionOrder(mesh, epipole(plan.images[i]->proj, eye), im.orders[i], im.orderScratch);
        DrawItem& d = plan.items[i];
        d.image = plan.images[i].get();
        d.mesh = &mesh;
        d.order = im.orders[i].data();
        d.triangles = std::uint32_t(im.orders[i].size());
        d.textureKey = entries[i].key;
        d.meshLevel = std::uint32_t(level);
    }
    st.msWarp = msSince(t2);

    // 4. Compositing.
    const auto t3 = Clock::now();
    CompositeStats cs;
    if (im.gl) {
        const Image* f = front.width > 0 ? &front : nullptr;
        if (out)
            im.gl->composite(cam, plan.items, *out, cs, f);
        else
            im.gl->compositeInto(fbo, cam, plan.items, cs, f);
        st.textureHits = cs.textureHits, st.textureMisses = cs.textureMisses;
        st.textureEvictions = cs.textureEvictions;
    } else {
        if (!out) throw Error("slab renderer: rendering into a GL framebuffer needs the GL compositor");
        im.cpu.composite(cam, plan.items, o.terminationAlpha, o.threaded, *out, cs,
                         front.width > 0 ? &front : nullptr);
    }
    st.triangles = cs.triangles;
    st.fragments = cs.fragments;
    st.bytesUploaded = cs.bytesUploaded;
    st.hostCacheBytes = im.hostCache.bytes(), st.meshCacheBytes = im.meshCache.bytes();
    st.gpuCacheBytes = cs.gpuCacheBytes;
    st.msComposite = msSince(t3);
    st.msTotal = msSince(t0);
    if (statsOut) *statsOut = st;
}

} // namespace vdbslab
