// vdbslab command: reference or slab renderer behind one call (see FrameRenderer.h).
#include "FrameRenderer.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/render/TransferFunctionFile.h>

#include <iomanip>
#include <sstream>

namespace vdbslab::cli {

FrameRenderer::FrameRenderer(const RenderArgs& a, const Asset& asset, Interrupter* interrupter) : mArgs(a)
{
    const TransferFunction tf = loadTransferFunction(a.preset);
    if (a.renderer == "reference") {
        if (!a.diskCache.empty())
            throw CLI::ValidationError("--disk-cache",
                                       "needs --renderer slab (the reference caches nothing)");
        mReference = std::make_unique<ReferenceRenderer>(asset.density, tf);
        mReferenceOptions = renderOptions(a, interrupter);
        if (!mReferenceOptions.exhaustive) mReference->skipStructure(); // built once, not per frame
        return;
    }
    auto sets = std::make_shared<const SlabSets>(slabSetsOf(asset, a.thickness, interrupter));
    mSlab = std::make_unique<SlabRenderer>(asset.density, asset.lumen, std::move(sets), tf,
                                           slabRenderOptions(a, interrupter));
}

SlabRenderOptions slabRenderOptions(const RenderArgs& a, Interrupter* interrupter)
{
    SlabRenderOptions o;
    o.warp = parseWarpMode(a.warp);
    o.cache = parseCacheMode(a.cache);
    o.compositor = parseCompositor(a.compositor);
    o.toleranceDeg = a.tolerance;
    o.meshPlanarToleranceVoxels = a.meshMerge;
    o.switchBlendDegrees = a.switchBlend; // --switch-fade excludes --switch-blend: the default then
    o = o.withSwitchFade(a.switchFade);   // gives way to the fade
    o.deferredShading = a.deferredShading;
    o.holeFillAlpha = a.holeFill;
    o.nearFieldMm = a.nearFieldMm;
    o.nearFieldPixelPitch = a.nearFieldPitch;
    o.stepVoxels = a.step;
    o.exactLayers = a.exactLayers;
    o.exactPixelPitch = a.pitch;
    o.exactRefineThreshold = a.refine;
    o.diskCachePath = a.diskCache;
    o.diskCacheBytes = std::uint64_t(a.diskCacheMiB * 1048576.0);
    o.interrupter = interrupter; // Ctrl-C stops a slab frame's casts too
    return o;
}

void FrameRenderer::render(const Camera& camera, Image& out)
{
    if (mSlab)
        mSlab->render(camera, out, &mSlabStats);
    else
        mReference->renderInto(camera, mReferenceOptions, out, &mReferenceStats);
}

std::size_t FrameRenderer::prefetch(const std::vector<Camera>& upcoming, std::size_t maxImages)
{
    return mSlab ? mSlab->prefetch(upcoming, maxImages) : 0;
}

std::string FrameRenderer::describe() const
{
    auto refined = [this] {
        if (!(mArgs.refine > 0.0f)) return std::string();
        std::ostringstream s;
        s << ", refined at " << mArgs.refine;
        return s.str();
    };
    const std::string pitch = mArgs.pitch > 1 ? ", 1 ray per " + std::to_string(mArgs.pitch) + "x" +
                                                    std::to_string(mArgs.pitch) + " px" + refined()
                                              : std::string();
    if (!mSlab)
        return std::string("reference (") + (mArgs.exhaustive ? "exhaustive" : "skipping") + pitch + ")";
    const SlabRenderOptions& o = mSlab->options();
    const std::string exact =
        o.exactLayers > 0 ? ", " + std::to_string(o.exactLayers) + " exact layers" + pitch : std::string();
    std::ostringstream extra; // the settings that leave the defaults
    if (o.warp == WarpMode::Mesh &&
        o.meshPlanarToleranceVoxels != SlabRenderOptions().meshPlanarToleranceVoxels) {
        if (o.meshPlanarToleranceVoxels > 0.0)
            extra << ", planar blocks merged within " << o.meshPlanarToleranceVoxels << " voxels";
        else
            extra << ", regular mesh grid";
    }
    if (o.deferredShading) extra << ", deferred shading";
    if (o.holeFillAlpha > 0.0f) extra << ", holes below opacity " << o.holeFillAlpha << " cast exactly";
    if (o.nearFieldMm > 0.0)
        extra << ", exact near field " << o.nearFieldMm << " mm (1 ray per " << o.nearFieldPixelPitch << "x"
              << o.nearFieldPixelPitch << " px)";
    if (o.switchBlendDegrees > 0.0)
        extra << ", sets blended within " << o.switchBlendDegrees << " deg of a set boundary";
    else if (o.switchFadeFrames > 0)
        extra << ", set switches faded over " << o.switchFadeFrames << " frames";
    return std::string("slab (warp ") + toString(o.warp) + ", cache " + toString(o.cache) + ", thickness " +
           std::to_string(mSlab->slabSets().thickness) + exact + extra.str() + ", " +
           mSlab->compositorName() + " compositor" +
           (o.diskCachePath.empty() ? "" : ", disk cache " + mSlab->diskCacheFolder()) + ")";
}

std::string FrameRenderer::compositorReason() const
{
    return mSlab ? mSlab->compositorReason() : std::string();
}

std::string FrameRenderer::lastFrameStats() const
{
    std::ostringstream s;
    s << std::fixed << std::setprecision(2);
    if (!mSlab) {
        const ReferenceRenderStats& r = mReferenceStats;
        s << "rays " << r.rays << "  samples/ray "
          << double(r.samples) / double(std::max<std::uint64_t>(1, r.rays)) << "  shaded/ray "
          << double(r.shadedSamples) / double(std::max<std::uint64_t>(1, r.rays)) << "  terminated "
          << r.terminatedRays;
        return s.str();
    }
    const SlabFrameStats& t = mSlabStats;
    s << "axis "
      << "xyz"[std::max(0, t.axis)] << "  slabs visible " << t.slabsVisible << " rendered " << t.slabsRendered
      << " reused " << t.slabsReused << "  ms: visibility " << t.msVisibility << " slabs " << t.msSlabRender
      << " warp " << t.msWarp << " composite " << t.msComposite << "  triangles " << t.triangles
      << "  fragments " << t.fragments << "  L2 hits " << t.hostHits << " misses " << t.hostMisses
      << "  L1 hits " << t.textureHits << " misses " << t.textureMisses << "  uploaded " << t.bytesUploaded
      << " B";
    if (!mSlab->options().diskCachePath.empty())
        s << "  L3 hits " << t.diskHits << " writes " << t.diskWrites << " evictions " << t.diskEvictions;
    return s.str();
}

} // namespace vdbslab::cli
