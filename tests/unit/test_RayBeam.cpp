// Tests for vdbslab/render/RayBeam.h (internal): the common start of a packet of rays. Every
// point that the beam declares transparent must classify zero on every ray of the packet, by
// brute force; the renderer's images and sample counts must not change with beams on.
#include <vdbslab/render/ReferenceRenderer.h>

#include "../../vdbslab/render/RayBeam.h"          // internal
#include "../../vdbslab/render/SkipStructure.h"    // internal
#include "../../vdbslab/render/TrilinearSampler.h" // internal

#include "ReferenceScenes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <vector>

using namespace vdbslab;
using namespace vdbslab::test_scenes;
using openvdb::math::Vec3d;
using render_detail::RayBeam;

namespace {

struct Packet
{
    std::vector<Vec3d> o, d; ///< index space; d is the image of a unit world direction
};

/// n x n rays around `dirWorld` from `eyeWorld` (spread: radians between neighbours), or
/// parallel rays from a grid of origins `spacingMm` apart when `parallel`.
Packet makePacket(const openvdb::FloatGrid& grid, const Vec3d& eyeWorld, const Vec3d& dirWorld, int n,
                  double spread, bool parallel, double spacingMm)
{
    const Vec3d f = dirWorld.unit();
    const Vec3d helper = std::abs(f.z()) < 0.9 ? Vec3d(0, 0, 1) : Vec3d(1, 0, 0);
    const Vec3d right = f.cross(helper).unit(), up = right.cross(f);
    const openvdb::math::Transform& xf = grid.transform();
    Packet p;
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            const double u = i - 0.5 * (n - 1), v = j - 0.5 * (n - 1);
            Vec3d origin = eyeWorld, dir = f;
            if (parallel)
                origin += spacingMm * (u * right + v * up);
            else
                dir = (f + spread * (u * right + v * up)).unit();
            const Vec3d o = xf.worldToIndex(origin);
            p.o.push_back(o);
            p.d.push_back(xf.worldToIndex(origin + dir) - o);
        }
    return p;
}

/// Samples every ray of the packet every `dt` over [t0, t1) from the tree: true when all are
/// transparent.
bool allTransparent(render_detail::TrilinearSampler& sampler, const TransferFunction& tf, const Packet& p,
                    double t0, double t1, double dt, double* firstOpaque)
{
    for (std::size_t r = 0; r < p.o.size(); ++r)
        for (double t = t0; t < t1; t += dt) {
            const Vec3d q = p.o[r] + t * p.d[r];
            if (tf.opacity(sampler.sample(q[0], q[1], q[2])) > 0.0f) {
                *firstOpaque = t;
                return false;
            }
        }
    return true;
}

} // namespace

TEST(RayBeam, NothingBeforeTheBeamsEndIsOpaqueOnAnyRay)
{
    // Anisotropic tube with noise (cell- and block-level cubes) and a speckled volume (many
    // partly occupied blocks), perspective and parallel packets, narrow and wide.
    const TubeScene tube = makeTube(Vec3d(0.8, 0.8, 1.1), 25.0);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-1100.0f, 300.0f);
    std::bernoulli_distribution sparse(0.002);
    auto speckle = makeGrid(openvdb::Coord(64, 64, 64), openvdb::math::Transform::createLinearTransform(0.9),
                            -1000.0f, [&](const Vec3d&) { return sparse(rng) ? u(rng) : -1000.0f; });
    std::uniform_real_distribution<double> unit(-1.0, 1.0), angle(0.0, 2.0 * M_PI);
    struct Scene
    {
        openvdb::FloatGrid::Ptr grid;
        std::function<Vec3d()> eye;
    };
    const std::vector<Scene> scenes = {
        {tube.grid,
         [&] {
             const double r = 7.0 * std::abs(unit(rng)), a = angle(rng);
             return Vec3d(r * std::cos(a), r * std::sin(a), 25.0 * unit(rng));
         }},
        {speckle,
         [&] { return Vec3d(28.8 + 25.0 * unit(rng), 28.8 + 25.0 * unit(rng), 28.8 + 25.0 * unit(rng)); }}};
    for (const Scene& scene : scenes) {
        const TransferFunction tf = TransferFunction::preset("ctc");
        const ReferenceRenderer renderer(scene.grid, tf);
        const ReferenceRenderer::SkipStructure& skip = renderer.skipStructure();
        render_detail::TrilinearSampler sampler(scene.grid->tree());
        int packets = 0, farther = 0;
        for (int k = 0; k < 120; ++k) {
            const Vec3d eye = scene.eye(), dir(unit(rng), unit(rng), unit(rng));
            if (dir.length() < 0.1) continue;
            const bool parallel = k % 3 == 0;
            const int n = k % 2 ? 8 : 4;
            const double spread = k % 4 == 1 ? 0.02 : 0.002;
            const Packet p = makePacket(*scene.grid, eye, dir, n, spread, parallel, 0.1);
            const RayBeam beam = RayBeam::around(p.o.data(), p.d.data(), int(p.o.size()));
            const double t = beam.transparentUntil(skip, 0.0, 200.0);
            ++packets;
            if (t > 2.0) ++farther;
            double opaque = NAN;
            EXPECT_TRUE(allTransparent(sampler, tf, p, 0.0, t, 0.01, &opaque))
                << "beam ends at " << t << ", a ray meets opacity at " << opaque << " (packet " << k << ")";
        }
        EXPECT_GT(farther * 2, packets) << "most beams should get somewhere";
    }
}

TEST(RayBeam, TooWideABeamStopsAtOnce)
{
    // The corners cover the box only while it is narrower than one cell.
    const TubeScene tube = makeTube(Vec3d(1.0, 1.0, 1.0), 0.0);
    const ReferenceRenderer renderer(tube.grid, TransferFunction::preset("ctc"));
    RayBeam beam;
    const Vec3d o = tube.grid->transform().worldToIndex(Vec3d(0, 0, 0));
    for (int a = 0; a < 3; ++a) beam.o[a] = o[a];
    beam.d[2] = 1.0;
    EXPECT_GT(beam.transparentUntil(renderer.skipStructure(), 0.0, 50.0), 5.0);
    beam.alpha[0] = 0.5;
    EXPECT_EQ(beam.transparentUntil(renderer.skipStructure(), 0.0, 50.0), 0.0);
    beam.alpha[0] = 0.0, beam.delta[1] = 0.1; // reaches half a cell at t = 5
    const double t = beam.transparentUntil(renderer.skipStructure(), 0.0, 50.0);
    EXPECT_GT(t, 1.0);
    EXPECT_LT(t, 5.0);
}
