// Tests for vdbslab/render/RayPacket.h (internal): the packet's vectorized set-up must give each
// ray exactly (bit for bit) what setting it up alone gives: the index-space line by
// Mat4d::transform and transform3x3, the clip to the bounds by std::max / std::min of the slab
// entries and exits, the lattice range by std::ceil, and a = o + tNear d, s = step d, 1 / s.
#include <vdbslab/render/ReferenceRenderer.h>

#include "../../vdbslab/render/InstructionSet.h" // internal
#include "../../vdbslab/render/RayPacket.h"      // internal

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

using namespace vdbslab;
using openvdb::math::Vec3d;
using RayPacket = render_detail::RayPacket<render_detail::BaselineIsa>;

namespace {

/// Rays of a list: pixel (x, y) is rays[y * width + x].
class ListRays final : public ReferenceRenderer::RaySource
{
public:
    ListRays(std::vector<CameraRay> rays, int width) : mRays(std::move(rays)), mWidth(width) {}
    CameraRay ray(int x, int y) const override { return mRays[std::size_t(y) * mWidth + x]; }

private:
    std::vector<CameraRay> mRays;
    int mWidth;
};

std::uint64_t bits(double v)
{
    std::uint64_t u;
    std::memcpy(&u, &v, sizeof(u));
    return u;
}

/// The one-ray set-up, written as the scalar operations the packet's loops must reproduce.
struct OneRay
{
    Vec3d o, d;
    double t0, t1, tNear;
    bool inside;
    long kBegin = 0, kEnd = 0;
    double a[3], s[3], invS[3];
    OneRay(const CameraRay& r, const openvdb::math::Mat4d& worldToIndex, const openvdb::BBoxd& bounds,
           double step)
        : o(worldToIndex.transform(r.origin)), d(worldToIndex.transform3x3(r.direction)), t0(r.tMin),
          t1(r.tMax), tNear(std::isnan(r.tLattice) ? r.tMin : r.tLattice)
    {
        bool miss = false;
        for (int k = 0; k < 3; ++k) {
            const double lo = bounds.min()[k], hi = bounds.max()[k];
            if (d[k] == 0.0) {
                miss = miss || o[k] < lo || o[k] > hi;
                continue;
            }
            const double ta = (lo - o[k]) / d[k], tb = (hi - o[k]) / d[k];
            t0 = std::max(t0, std::min(ta, tb)), t1 = std::min(t1, std::max(ta, tb));
        }
        inside = !miss && t0 < t1;
        if (inside) {
            kBegin = long(std::ceil((t0 - tNear) / step));
            kEnd = std::max(kBegin, long(std::ceil((t1 - tNear) / step)));
        }
        for (int k = 0; k < 3; ++k) {
            a[k] = o[k] + tNear * d[k], s[k] = step * d[k];
            invS[k] = s[k] != 0.0 ? 1.0 / s[k] : 0.0;
        }
    }
};

} // namespace

TEST(RayPacket, SetUpIsEachRaySetUpAloneBitForBit)
{
    // A sheared, scaled index transform; rays from a shared pinhole and from scattered origins,
    // directions along and off the axes (zero components), starts inside, outside and behind
    // the bounds, lattice origins before the clip, and a partial packet at the image's edge.
    openvdb::math::Mat4d indexToWorld = openvdb::math::Mat4d::identity();
    indexToWorld.setToScale(Vec3d(0.7, 0.9, 2.5));
    indexToWorld(1, 0) = 0.05;
    // Rotated off every axis: each index coordinate a sum of three non-zero terms, whose order
    // then shows in the bits.
    indexToWorld =
        indexToWorld * openvdb::math::rotation<openvdb::math::Mat4d>(Vec3d(1.0, 2.0, 3.0).unit(), 0.7);
    indexToWorld.setTranslation(Vec3d(1e5, -30.0, 12.5));
    const openvdb::math::Mat4d worldToIndex = indexToWorld.inverse();
    const openvdb::BBoxd bounds(Vec3d(-1.0, 3.0, -1.0), Vec3d(60.0, 41.0, 17.0));
    const double step = 0.37;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const Vec3d eye = indexToWorld.transform(Vec3d(20.0, 20.0, 8.0));
    for (int trial = 0; trial < 20; ++trial) {
        const int width = 8 + trial % 5, height = 8 + trial % 3; // 8..12 x 8..10: partial packets
        std::vector<CameraRay> rays;
        for (int p = 0; p < width * height; ++p) {
            CameraRay r;
            r.origin = trial % 2
                           ? eye
                           : indexToWorld.transform(Vec3d(40 * u(rng) + 20, 40 * u(rng) + 20, 30 * u(rng)));
            Vec3d dir(u(rng), u(rng), u(rng));
            if (p % 7 == 0) dir[p % 3] = 0.0;                           // parallel to a face
            if (p % 11 == 0) dir = Vec3d(0.0, p % 2 ? 1.0 : -1.0, 0.0); // along an axis
            r.direction = dir.unit();
            r.tMin = p % 5 == 0 ? 3.0 : 0.0;
            r.tMax = p % 9 == 0 ? 40.0 : INFINITY;
            if (p % 13 == 0) r.tMax = r.tMin; // an empty range: misses wherever it starts
            if (p % 4 == 0) r.tLattice = -1.25;
            rays.push_back(r);
        }
        const ListRays source(rays, width);
        RayPacket packet;
        int checked = 0, inside = 0;
        for (int py = 0; py < height; py += RayPacket::kSide)
            for (int px = 0; px < width; px += RayPacket::kSide) {
                packet.setUp(source, px, py, std::min(width, px + RayPacket::kSide),
                             std::min(height, py + RayPacket::kSide), worldToIndex, bounds, step);
                ASSERT_EQ(packet.count(), (std::min(width, px + RayPacket::kSide) - px) *
                                              (std::min(height, py + RayPacket::kSide) - py));
                for (int k = 0; k < packet.count(); ++k) {
                    const RayPacket::Ray& r = packet.at(k);
                    const int x = px + packet.slot[k] % RayPacket::kSide,
                              y = py + packet.slot[k] / RayPacket::kSide;
                    const OneRay one(rays[std::size_t(y) * width + x], worldToIndex, bounds, step);
                    for (int a = 0; a < 3; ++a) {
                        EXPECT_EQ(bits(r.o[a]), bits(one.o[a])) << trial << " " << k;
                        EXPECT_EQ(bits(r.d[a]), bits(one.d[a])) << trial << " " << k;
                        EXPECT_EQ(bits(packet.la[a][k]), bits(one.a[a])) << trial << " " << k;
                        EXPECT_EQ(bits(packet.ls[a][k]), bits(one.s[a])) << trial << " " << k;
                        EXPECT_EQ(bits(packet.li[a][k]), bits(one.invS[a])) << trial << " " << k;
                    }
                    EXPECT_EQ(r.inside, one.inside) << trial << " " << k;
                    EXPECT_EQ(bits(r.tNear), bits(one.tNear));
                    if (one.inside) {
                        ++inside;
                        EXPECT_EQ(bits(r.t0), bits(one.t0)) << trial << " " << k;
                        EXPECT_EQ(bits(r.t1), bits(one.t1)) << trial << " " << k;
                        EXPECT_EQ(r.kBegin, one.kBegin) << trial << " " << k;
                        EXPECT_EQ(r.kEnd, one.kEnd) << trial << " " << k;
                        EXPECT_EQ(bits(r.tFirst), bits(r.tNear + double(r.kBegin) * step));
                    }
                    EXPECT_EQ(r.tBeam, -INFINITY) << "no beam yet";
                    ++checked;
                }
            }
        EXPECT_EQ(checked, width * height);
        EXPECT_GT(inside, 0) << trial;
        EXPECT_LT(inside, checked) << trial << ": some rays must miss";
    }
}
