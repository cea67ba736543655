// vdbslab (internal): the reference ray caster's tile renderer, a template on the instruction set
// (InstructionSet.h): ReferenceRenderer.cpp instantiates it for the baseline and, in GCC and Clang
// builds for x86-64, ReferenceTileAvx2.cpp for AVX2, which renderRays runs on CPUs that have it. The same
// source and the same IEEE operations (no FMA, no contraction in either), so the same bits.
#pragma once

#include <vdbslab/render/ReferenceRenderer.h>

#include "render/InstructionSet.h"
#include "render/LightingBatch.h"
#include "render/RayContext.h"
#include "render/RayPacket.h"
#include "render/SkipStructure.h"
#include "render/TileScratch.h"

#include <algorithm>
#include <new>
#include <type_traits>

namespace vdbslab {

template <class Isa>
void ReferenceRenderer::renderTile(const RaySource& rays, const ReferenceRenderOptions& opt,
                                   const SkipStructure* skip, int tx0, int ty0, int tx1, int ty1,
                                   Image& image, ReferenceRenderStats& stats, TileScratch& scratch) const
{
    TrilinearSampler sampler(mGrid->tree());
    const double step = opt.stepVoxels * mVoxelMm;
    const float stepRatio = float(opt.stepVoxels / mTf.referenceStepVoxels());
    const bool beams = skip && opt.beamSkipping;
    // One packet of 8 x 8 rays at a time (RayPacket.h): set up, given a common start by its
    // beams, then each ray marched on its own from its leaf's start.
    using RayPacket = render_detail::RayPacket<Isa>;
    using RayContext = ReferenceRenderer::RayContext<Isa>;
    static_assert(std::is_trivially_destructible_v<RayContext>, "contexts are reused undestroyed");
    // The packet, its ray contexts and its lighting batch, in the thread's scratch memory
    // (TileScratch.h says why not on the stack). Made anew for each tile: the packet keeps the
    // last ray origin's index-space image, which another renderer's transform must not see.
    struct Layout
    {
        alignas(RayPacket) unsigned char packet[sizeof(RayPacket)];
        alignas(RayContext) unsigned char contexts[RayPacket::kRays * sizeof(RayContext)];
        alignas(render_detail::LightingBatch<Isa>) unsigned char lighting[sizeof(
            render_detail::LightingBatch<Isa>)];
    };
    static_assert(sizeof(Layout) <= TileScratch::kBytes && alignof(Layout) <= TileScratch::kAlign,
                  "TileScratch holds a tile's working set");
    static_assert(std::is_trivially_destructible_v<RayPacket> &&
                      std::is_trivially_destructible_v<render_detail::LightingBatch<Isa>>,
                  "the working set is replaced undestroyed");
    Layout& memory = *new (scratch.memory()) Layout; // raw bytes: nothing initialized
    RayPacket& packet = *new (memory.packet) RayPacket;
    unsigned char* const contexts = memory.contexts;
    // Shaded samples are lit per packet, all rays together (LightingBatch.h).
    const bool deferred = opt.shading || opt.normals;
    render_detail::LightingBatch<Isa>& lighting = *new (memory.lighting) render_detail::LightingBatch<Isa>(
        mGradientToWorld, mShading, opt.shading, opt.normals);
    static_assert(render_detail::LightingBatch<Isa>::kRays == RayPacket::kRays,
                  "a batch holds one packet's rays");
    for (int py = ty0; py < ty1; py += RayPacket::kSide) {
        for (int px = tx0; px < tx1; px += RayPacket::kSide) {
            packet.setUp(rays, px, py, std::min(tx1, px + RayPacket::kSide),
                         std::min(ty1, py + RayPacket::kSide), mWorldToIndex, mIndexBounds, step);
            const int n = packet.count();
            if (beams) packet.startFromBeams(*skip);
            if (deferred) lighting.reset();
            // The march: rays in the arrays' order (k), two at a time where both are inside and
            // skipping (RayContext::marchSkippingPair); each ray's result is its own.
            auto context = [&](int k) {
                const typename RayPacket::Ray& r = packet.at(k);
                RayContext rc(*this, sampler, skip, r.o, r.d, r.tNear, step, r.ray.tMin, stepRatio,
                              opt.terminationAlpha);
                rc.lighting = deferred ? &lighting : nullptr, rc.lightingRay = k;
                return rc;
            };
            auto place = [&](RayContext& rc, int k) {
                const typename RayPacket::Ray& r = packet.at(k);
                if (deferred) lighting.direction(k, r.ray.direction);
                rc.tClip0 = r.t0;
                for (int a = 0; a < 3; ++a)
                    rc.a[a] = packet.la[a][k], rc.s[a] = packet.ls[a][k], rc.invS[a] = packet.li[a][k];
                rc.kBegin = r.kBegin;
                rc.kEnd = r.kEnd;
                // One sample before the beam's end as well: its rounding never skips one.
                if (r.tBeam > r.tFirst)
                    rc.kBegin =
                        std::max(rc.kBegin, render_detail::ceilToLong((r.tBeam - rc.tNear) / step) - 1);
            };
            auto pixel = [&](int k) {
                return image.index(px + packet.slot[k] % RayPacket::kSide,
                                   py + packet.slot[k] / RayPacket::kSide);
            };
            auto finish = [&](RayContext& rc, int k) {
                const std::size_t i = pixel(k);
                float* out = image.rgba.data() + 4 * i;
                out[0] = rc.rgb[0], out[1] = rc.rgb[1], out[2] = rc.rgb[2], out[3] = rc.alpha;
                image.depth[i] = rc.depth;
                ++stats.rays;
                stats.samples += rc.samples;
                stats.shadedSamples += rc.shaded;
                stats.terminatedRays += rc.terminated ? 1 : 0;
                stats.leaps += rc.leaps;
                stats.cellTests += rc.cellTests;
            };
            // Every ray's context lives until the packet is done: after all marches the hits are
            // refined, stage by stage over the rays (RayContext::refineBegin), and the pixels
            // written.
            RayContext* ctx[RayPacket::kRays]; // the objects placed in `contexts`
            int waiting = -1;                  // an inside ray waiting for a second one
            for (int k = 0; k < n; ++k) {
                RayContext& rc = *(ctx[k] = new (contexts + k * sizeof(RayContext)) RayContext(context(k)));
                if (!packet.at(k).inside) continue; // nothing to march: the empty pixel
                place(rc, k);
                if (!skip) {
                    rc.marchExhaustive();
                } else if (waiting < 0) {
                    waiting = k;
                } else {
                    RayContext::marchSkippingPair(*ctx[waiting], rc);
                    waiting = -1;
                }
            }
            if (waiting >= 0) ctx[waiting]->marchSkipping();
            for (int k = 0; k < n; ++k) ctx[k]->refineBegin();
            for (int k = 0; k < n; ++k) ctx[k]->refineSample();
            for (int k = 0; k < n; ++k) ctx[k]->refineEnd();
            for (int k = 0; k < n; ++k) finish(*ctx[k], k);
            if (deferred) { // the colours (rgb was 0) and normals of the packet's rays
                lighting.flush();
                for (int k = 0; k < n; ++k) {
                    const std::size_t i = pixel(k);
                    std::copy(lighting.rgb(k), lighting.rgb(k) + 3, image.rgba.data() + 4 * i);
                    if (opt.normals)
                        std::copy(lighting.normal(k), lighting.normal(k) + 3, image.normal.data() + 3 * i);
                }
            }
        }
    }
}

} // namespace vdbslab
