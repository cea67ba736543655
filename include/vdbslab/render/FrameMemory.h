// vdbslab: what one rendered frame holds at its peak, so that a caller can refuse an image size
// the machine cannot hold before any work, with one clear error, instead of meeting the kernel's
// OOM killer half way through (`vdbslab render` / `flythrough` and the Python renderers do).
#pragma once

#include <vdbslab/asset/Asset.h>

#include <cstdint>
#include <string>

namespace vdbslab {

/// Which renderer draws the frame.
enum class RendererKind { Reference, Slab };

/// Bytes the process holds besides its frames and the asset's grids (libraries, thread pools,
/// GL), counted by every frame budget (the bench's too).
constexpr std::uint64_t kProcessBytes = std::uint64_t(256) << 20;

/// Bytes a pixel at the peak of one frame: the slope of the peak resident set between 2048^2 and
/// 4096^2 on the 128^3 phantom (2026-12-23), with a few bytes to spare: the reference 35.2 with a
/// PNG written (counted 38), the slab renderer 54.9 (its composited and hole-fill frames, deferred
/// normals; counted 58). Writing an EXR adds 4 (`exr`). The slab caches have their own budgets.
std::uint64_t frameBytesPerPixel(RendererKind renderer, bool exr = false);

/// The most one width x height frame of `renderer` needs, in bytes, with the asset's grids
/// (`asset`'s density and lumen) and kProcessBytes. At 12000^2 the measured peaks were 7.73 GiB
/// (slab) against 8.03 counted and 5.54 GiB (reference, EXR) against 5.88.
std::uint64_t frameBytes(RendererKind renderer, int width, int height, const Asset& asset, bool exr = false);

/// Throws ResourceError when frameBytes exceeds `budgetBytes`, naming the size, the renderer, what
/// it needs and the budget; `hint` ends the message in parentheses (how to raise the budget).
void checkFrameMemory(RendererKind renderer, int width, int height, const Asset& asset,
                      std::uint64_t budgetBytes, const std::string& hint, bool exr = false);

} // namespace vdbslab
