// vdbslab (internal): the slab renderer's exact near field.
//
// The paper's warped parallel projections (Li, Kaufman & Kreeger, sections 5-6) are least
// accurate near the eye: there the parallel rays see the walls edge-on, and the depth meshes
// stretch across what the perspective eye sees behind them (docs/bench-report.md, "The real colon
// pops"). Casting the eye's slab layers exactly instead (the exact layers) moves that error to the
// layer's far plane, which jumps by a layer each time the eye crosses a plane. The near field is
// bounded by distance from the eye instead, so it moves with the eye and neither a plane crossing
// nor a set switch changes it: the camera's own rays, cast by the reference caster on the
// reference's sample lattice up to `reachMm` from the eye (at a coarse pitch, upsampled: the near
// wall is smooth at screen scale), with the slab frame composited behind them.
#pragma once

#include <vdbslab/render/Camera.h>
#include <vdbslab/render/ReferenceRenderer.h>

#include <cstddef>

namespace vdbslab::render_detail {

/// Puts the camera's exact rays up to `reachMm` along each ray in front of `frame` (the camera's
/// size, premultiplied RGBA and depth): frame = near + (1 - near alpha) * frame (the over
/// operator; the slabs' share of the near interval is faint where the near rays are not already
/// opaque, so counting it twice there costs little), and the near ray's depth where it hit
/// anything. One ray per `pixelPitch` x `pixelPitch` pixels, upsampled bilinearly
/// (renderPitched, with `options.refineThreshold`). Returns the rays cast (0 where `reachMm` is
/// not beyond the camera's near distance). Deterministic.
std::size_t castNearField(const ReferenceRenderer& caster, const Camera& camera,
                          const ReferenceRenderOptions& options, double reachMm, int pixelPitch,
                          Image& frame);

} // namespace vdbslab::render_detail
