// vdbslab (internal): the slab renderer's holes, ray cast exactly.
//
// The paper's warped parallel projections (Li, Kaufman & Kreeger, §5-6) miss walls near the eye:
// a perspective ray of the eye's slab meets walls that the slab's parallel rays see edge-on or not
// at all, and warp meshes clipped by the near plane leave gaps. Nothing is drawn there, and the
// colon's background shows through. From inside a closed lumen every exact ray ends on a wall, so
// a pixel left nearly transparent after compositing is an error of the method; those few pixels
// (none on most frames, a few per cent where the eye nears a wall) are cast with the reference
// caster and take its value.
#pragma once

#include <vdbslab/render/Camera.h>
#include <vdbslab/render/ReferenceRenderer.h>

#include <cstddef>

namespace vdbslab::render_detail {

/// Casts every pixel of `frame` (the camera's size, premultiplied RGBA and depth) whose opacity
/// is below `alpha` with `caster` along the camera's ray and gives it the exact ray's RGBA and
/// depth: the reference's value. (Blending the ray under what the slabs drew there would count
/// twice whatever both saw: translucent walls, a partly covered rim.) Returns the pixels cast.
/// Deterministic.
/// With `second` (another frame of the same camera, e.g. the other slab set of a blended frame)
/// the holes of both are cast once and each frame's own holes are filled: the same bits as two
/// calls, without casting the pixels they share twice.
std::size_t fillHoles(const ReferenceRenderer& caster, const Camera& camera,
                      const ReferenceRenderOptions& options, float alpha, Image& frame,
                      Image* second = nullptr);

} // namespace vdbslab::render_detail
