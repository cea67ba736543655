// vdbslab: what one rendered frame holds at its peak, so that a caller can refuse an image size
// the machine cannot hold before any work, with one clear error, instead of meeting the kernel's
// OOM killer half way through (`vdbslab render` / `flythrough` and the Python renderers do).
#pragma once

#include <vdbslab/asset/Asset.h>
#include <vdbslab/render/SlabRenderer.h>

#include <cstdint>
#include <string>

namespace vdbslab {

/// Bytes the process holds besides its frames and the asset's grids (libraries, thread pools,
/// GL), counted by every frame budget (the bench's too).
constexpr std::uint64_t kProcessBytes = std::uint64_t(256) << 20;

/// Bytes a pixel a renderer's own buffers hold at the peak of one frame, the frame it returns
/// (RGBA and depth floats, 20 bytes) included: the reference 20, the slab renderer 45 with its
/// defaults (its composited frame, the other set's where two are blended, 4 to spare for the hole
/// fill's and the deferred lighting's scratch, and 1 for the near field's coarse grid at pitch 8:
/// 2 at pitch 4, 5 at 2, 20 at 1, none without a near field), 20 more with exact layers (their
/// frame; no near field then), 6 more with a set-switch fade. Measured (2026-12-24, before the
/// near field) as the slope of the peak between 2048^2 and 4096^2 on the 128^3 phantom, less the
/// 20 of the frame a caller holds (below): 20.1, 40.3, 59.6 with 2 exact layers and 45.2 with a
/// 4-frame fade.
std::uint64_t referenceRenderBytesPerPixel();
std::uint64_t slabRenderBytesPerPixel(const SlabRenderOptions& options);

/// What a frame of a renderer costs a caller that also holds or writes one more frame (its
/// previous frame, or the PNG or EXR it writes): a name for messages and bytes a pixel, the
/// renderer's own (above) and 20, with 2 to spare and 4 more for an EXR. Measured, as above:
/// Python rendering in a loop, the previous frame held, 40.1 (reference), 60.3 (slab; 60.6 with the
/// near field, 2026-12-24), 79.6 (2 exact layers), 65.2 (fade) (benchmarks/frame_memory.py); `vdbslab
/// render` 35.2 (reference), 39.3 (with an EXR), 56.3 (slab, two sets blended), 60.2 (2 exact layers);
/// `vdbslab flythrough` 55-59 (slab), 60-65 (2 exact layers), 61 (fade) (the commands: docs/reliability.md,
/// "Limits and failure modes"; MemoryBudget.FramePeaksGrowNoFasterThanTheCountsPerPixel). Re-measured with
/// the near field (2026-12-24): `render` slab 56.3 and 60.2 again, `flythrough` slab 57.0 (6 frames,
/// `--renderer slab --compositor cpu`): its coarse grid is 0.3 bytes a pixel.
struct FrameCost
{
    std::string renderer; ///< "reference" or "slab"
    std::uint64_t bytesPerPixel = 0;
};
FrameCost referenceFrameCost(bool exr = false);
FrameCost slabFrameCost(const SlabRenderOptions& options, bool exr = false);

/// The most a width x height frame costs, in bytes, with the asset's grids (`asset`'s density
/// and lumen) and kProcessBytes. Measured peaks against it: `vdbslab render` at 12000^2, 7.73
/// GiB (slab; counted 9.1) and 5.54 GiB (reference, EXR; 6.4);
/// `MemoryBudget.FramePeaksStayWithinWhatTheBudgetsCount`.
std::uint64_t frameBytes(const FrameCost& cost, int width, int height, const Asset& asset);

/// Throws ResourceError when frameBytes exceeds `budgetBytes`, naming the size, the renderer, what
/// it needs and the budget; `hint` ends the message in parentheses (how to raise the budget).
void checkFrameMemory(const FrameCost& cost, int width, int height, const Asset& asset,
                      std::uint64_t budgetBytes, const std::string& hint);

} // namespace vdbslab
