// vdbslab (internal): the reference caster's per-thread working memory for its tile renderer
// (ReferenceTile.h): an 8x8 ray packet, its 64 ray contexts and the lighting batch, about 120 KB.
// On the stack it would overflow small-stack threads (musl's default is 128 KB) that call render
// unthreaded, so each render call gives every thread it runs on one block from the heap, reused
// by that thread's tiles. Raw memory: the tile renderer places its objects in it (one layout per
// instruction set, each checked against kBytes there). Not thread_local: dynamic TLS in a shared
// library is what LeakSanitizer's tracer misreads (docs/reliability.md), and the memory is given
// back with the call.
#pragma once

#include <vdbslab/render/ReferenceRenderer.h>

#include <cstddef>
#include <new>

namespace vdbslab {

struct ReferenceRenderer::TileScratch
{
    static constexpr std::size_t kBytes = 160 * 1024, kAlign = 64;

    TileScratch() : mMemory(static_cast<unsigned char*>(::operator new(kBytes, std::align_val_t(kAlign)))) {}
    ~TileScratch() { ::operator delete(mMemory, std::align_val_t(kAlign)); }
    TileScratch(const TileScratch&) = delete;
    TileScratch& operator=(const TileScratch&) = delete;

    unsigned char* memory() { return mMemory; }

private:
    unsigned char* mMemory;
};

} // namespace vdbslab
