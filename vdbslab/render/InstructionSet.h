// vdbslab (internal): tags naming the instruction set a copy of the reference ray caster's march
// is built for. The march (RayContext, RayPacket, ReferenceTile.h) is templated on the tag so
// that each copy has symbols of its own: ReferenceRenderer.cpp instantiates BaselineIsa, and
// ReferenceTileAvx2.cpp instantiates Avx2Isa with the templates defined under an AVX2 target
// pragma. Without distinct names the linker may keep one copy of an inline function for every
// caller, an AVX2 one for baseline callers too.
#pragma once

namespace vdbslab::render_detail {

struct BaselineIsa
{
}; ///< the compiler's default target (x86-64 baseline on Debian amd64)
struct Avx2Isa
{
}; ///< AVX2 without FMA (the same roundings), ReferenceTileAvx2.cpp

} // namespace vdbslab::render_detail
