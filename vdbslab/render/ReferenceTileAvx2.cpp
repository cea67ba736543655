// vdbslab: the reference ray caster's march built for AVX2 (render/ReferenceTile.h,
// render/InstructionSet.h). CMake compiles this file for x86-64 with GCC or Clang.
//
// Everything the march uses that is not templated on the instruction set is included first, for
// the baseline target; only the march's templates (RayContext, RayPacket, renderTile) are then
// defined under the AVX2 target and instantiated for Avx2Isa, so every AVX2 function has an
// Avx2Isa name of its own. The baseline helpers they inline (BlockStore::sample, the transfer
// function, floor and ceil) become AVX2 code where inlined; their out-of-line copies stay
// baseline code, so whichever copy the linker keeps, no baseline caller runs an AVX2 instruction
// (the test avx2_march_isolated checks the built library). No FMA: the same roundings, the same
// bits as the baseline march; renderRays runs this copy only where the CPU reports AVX2.
#include <vdbslab/render/ReferenceRenderer.h>

#include "render/BlockStore.h"
#include "render/FastRounding.h"
#include "render/InstructionSet.h"
#include "render/RayBeam.h"
#include "render/SkipStructure.h"
#include "render/SpecularPower.h"
#include "render/TileScratch.h"
#include "render/TrilinearSampler.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>

// The templates below, and every function declared in their headers, for AVX2: GCC's target
// pragma, or Clang's attribute pragma (which Clang applies to each function declared inside).
#if defined(__clang__)
#pragma clang attribute push(__attribute__((target("avx2"))), apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target("avx2")
#endif
#include "render/ReferenceTile.h"

namespace vdbslab {

template void ReferenceRenderer::renderTile<render_detail::Avx2Isa>(const RaySource&,
                                                                    const ReferenceRenderOptions&,
                                                                    const SkipStructure*, int, int, int, int,
                                                                    Image&, ReferenceRenderStats&,
                                                                    TileScratch&) const;

} // namespace vdbslab
#if defined(__clang__)
#pragma clang attribute pop
#else
#pragma GCC pop_options
#endif
