// vdbslab command: the renderer `render`, `flythrough` and `bench` ask for (--renderer reference |
// slab), behind one call, so every command treats the two alike.
#pragma once

#include "RenderCli.h"

#include <vdbslab/render/SlabRenderer.h>

#include <memory>
#include <string>
#include <vector>

namespace vdbslab::cli {

class FrameRenderer
{
public:
    /// Builds the asked renderer (slab: loads or builds the slab sets, chooses the compositor).
    FrameRenderer(const RenderArgs& args, const Asset& asset, Interrupter* interrupter);
    /// One frame into `out` (the slab renderer reuses its storage when the size matches).
    void render(const Camera& camera, Image& out);
    /// Slab renderer: SlabRenderer::prefetch (the images cast); the reference caches nothing: 0.
    std::size_t prefetch(const std::vector<Camera>& upcoming, std::size_t maxImages);
    bool isSlab() const { return bool(mSlab); }
    /// e.g. "reference (skipping)" or "slab (warp mesh, cache host+texture, cpu compositor)".
    std::string describe() const;
    /// Why this compositor (slab renderer only; empty otherwise).
    std::string compositorReason() const;
    /// One line of the last frame's statistics.
    std::string lastFrameStats() const;
    const SlabFrameStats& lastSlabStats() const { return mSlabStats; }

private:
    RenderArgs mArgs;
    std::unique_ptr<ReferenceRenderer> mReference;
    ReferenceRenderOptions mReferenceOptions;
    ReferenceRenderStats mReferenceStats;
    std::unique_ptr<SlabRenderer> mSlab;
    SlabFrameStats mSlabStats;
};

} // namespace vdbslab::cli
