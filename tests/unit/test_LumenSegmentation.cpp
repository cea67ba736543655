#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/segment/DistanceTransform.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include "SyntheticVolumes.h"
#include "TestSupport.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace vdbslab;

TEST(DistanceTransform, ExactOnAnisotropicBall)
{
    DenseMask m;
    m.box = openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(40, 40, 12));
    m.on.assign(m.box.volume(), 0);
    const openvdb::Vec3d sp(0.5, 0.5, 2.0), c(10, 10, 6); // centre at 10 mm, 10 mm, 12 mm
    for (int k = 0; k <= 12; ++k)
        for (int j = 0; j <= 40; ++j)
            for (int i = 0; i <= 40; ++i) {
                const openvdb::Vec3d p(i * sp[0] - c[0], j * sp[1] - c[1], k * sp[2] - 2 * c[2]);
                m.on[m.offset(openvdb::Coord(i, j, k))] = p.length() <= 8.0;
            }
    const std::vector<float> d = distanceToOff(m, sp);
    const float centre = d[m.offset(openvdb::Coord(20, 20, 6))];
    EXPECT_NEAR(centre, 8.0, 1.0); // the sampled ball's boundary is within a voxel of 8 mm
    // Brute force on a few voxels.
    for (const openvdb::Coord q :
         {openvdb::Coord(20, 20, 6), openvdb::Coord(15, 22, 5), openvdb::Coord(24, 18, 7)}) {
        double best = 1e9;
        for (int k = -1; k <= 13; ++k)
            for (int j = -1; j <= 41; ++j)
                for (int i = -1; i <= 41; ++i) {
                    const bool inside = i >= 0 && j >= 0 && k >= 0 && i <= 40 && j <= 40 && k <= 12 &&
                                        m.on[m.offset(openvdb::Coord(i, j, k))];
                    if (inside) continue;
                    const openvdb::Vec3d p((i - q.x()) * sp[0], (j - q.y()) * sp[1], (k - q.z()) * sp[2]);
                    best = std::min(best, p.length());
                }
        EXPECT_NEAR(d[m.offset(q)], best, 1e-4) << q;
    }
}

TEST(LumenSegmentation, KeepsTubeRejectsOutsideAirAndLung)
{
    const CtVolume v = test::bodyWithTube(96, 5.0, 18.0, {2.0, 2.0, 2.0});
    const LumenSegmentation seg = segmentLumen(v);
    ASSERT_EQ(seg.kept.size(), 1u);
    const SegmentInfo& colon = seg.kept[0];
    EXPECT_EQ(colon.id, 1);
    EXPECT_NEAR(colon.maxRadiusMm, 5.0 * 2.0, 2.5);
    EXPECT_GT(colon.elongation, 25.0);
    bool sawLung = false, sawOutside = false;
    for (const auto& r : seg.rejected) {
        sawLung |= r.role == SegmentInfo::Role::Lung;
        sawOutside |= r.role == SegmentInfo::Role::Outside;
    }
    EXPECT_TRUE(sawLung);
    EXPECT_TRUE(sawOutside);
    EXPECT_EQ(seg.lumen->activeVoxelCount(), colon.voxels);
    // The lumen grid keeps the volume's transform.
    EXPECT_EQ(seg.lumen->transform(), *v.transform());
    // Lumen voxels are the tube's air voxels.
    auto acc = seg.lumen->getConstAccessor();
    EXPECT_TRUE(acc.isValueOn(openvdb::Coord(int(47.5 - 96 * 0.18), 47, 48)));
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(int(47.5 + 96 * 0.18), 47, int(96 * 0.7)))); // lung centre
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(0, 0, 0)));                                  // outside
}

TEST(LumenSegmentation, NoisyLungWithPinholesIsStillALung)
{
    // Noise around the threshold leaves isolated non-air voxels inside lung parenchyma; they must
    // not make the lung look thin (and so tube-like).
    CtVolume v = test::bodyWithTube(96, 5.0, 18.0, {2.0, 2.0, 2.0});
    std::size_t holes = 0;
    std::uint32_t rng = 12345;
    for (std::size_t o = 0; o < v.hu.size(); ++o) {
        rng = rng * 1664525u + 1013904223u;           // scattered, not in planes that would cut the lung
        if (v.hu[o] == -870.0f && (rng >> 24) < 26) { // ~10 %
            v.hu[o] = -700.0f;
            ++holes;
        }
    }
    ASSERT_GT(holes, 1000u);
    const LumenSegmentation seg = segmentLumen(v);
    ASSERT_EQ(seg.kept.size(), 1u);
    bool sawLung = false;
    for (const auto& r : seg.rejected) sawLung |= r.role == SegmentInfo::Role::Lung;
    EXPECT_TRUE(sawLung);
}

TEST(LumenSegmentation, CollapsedColonGivesTwoSegmentsAndSeedPicksOne)
{
    const CtVolume v = test::bodyWithTube(96, 6.0, 0.0, {2.0, 2.0, 2.0}, 44, 52);
    const LumenSegmentation seg = segmentLumen(v);
    ASSERT_EQ(seg.kept.size(), 2u);
    EXPECT_GE(seg.kept[0].voxels, seg.kept[1].voxels);

    SegmentOptions seeded;
    seeded.seed = openvdb::Vec3d(47.5 - 96 * 0.18, 47, 80);
    const LumenSegmentation one = segmentLumen(v, seeded);
    ASSERT_EQ(one.kept.size(), 1u);
    EXPECT_GT(one.kept[0].bbox.min().z(), 50);

    SegmentOptions badSeed;
    badSeed.seed = openvdb::Vec3d(47, 47, 48); // tissue
    EXPECT_THROW(segmentLumen(v, badSeed), EmptyResultError);
    // Outside the volume, also where rounding to int would wrap (4294967301 is 5 mod 2^32) or be
    // undefined (NaN, 1e300), in index or world coordinates.
    for (const double x : {-0.6, 95.6, 4294967301.0, 1e300, double(NAN)}) {
        badSeed.seed = openvdb::Vec3d(x, 47, 80);
        EXPECT_THROW(segmentLumen(v, badSeed), EmptyResultError) << x;
        if (std::abs(x) < 1e3) continue; // inside the volume's world extent
        badSeed.seedIsWorld = true;
        EXPECT_THROW(segmentLumen(v, badSeed), EmptyResultError) << x << " mm";
        badSeed.seedIsWorld = false;
    }
}

TEST(LumenSegmentation, EmptyLumenIsAClearError)
{
    CtVolume v = test::bodyWithTube(48, 0.0, 0.0);
    try {
        segmentLumen(v);
        FAIL();
    } catch (const EmptyResultError& e) {
        EXPECT_NE(std::string(e.what()).find("no colon lumen"), std::string::npos);
    }
}

TEST(LumenSegmentation, CleansingAddsTaggedFluidAndBridgesTheLevel)
{
    CtVolume v = test::bodyWithTube(96, 8.0, 0.0, {2.0, 2.0, 2.0});
    // Fill the dependent (low j) part of the tube with +500 HU fluid, with a one-voxel
    // partial-volume layer (-250 HU) at the level.
    const double ci = 47.5 - 96 * 0.18, cj = 47.5;
    for (int k = 0; k < 96; ++k)
        for (int j = 0; j < 96; ++j)
            for (int i = 0; i < 96; ++i) {
                float& h = v.hu[v.offset(i, j, k)];
                if (h > -900.0f || (i - ci) * (i - ci) + (j - cj) * (j - cj) > 64.0 || k < 12 || k > 83)
                    continue;
                if (j < 44)
                    h = 500.0f;
                else if (j == 44)
                    h = -250.0f;
            }
    const LumenSegmentation plain = segmentLumen(v);
    SegmentOptions so;
    so.cleanseFluid = true;
    const LumenSegmentation cleansed = segmentLumen(v, so);
    ASSERT_EQ(cleansed.kept.size(), 1u);
    EXPECT_GT(cleansed.fluidVoxels, 0u);
    EXPECT_GT(cleansed.lumen->activeVoxelCount(), plain.lumen->activeVoxelCount() + cleansed.fluidVoxels / 2);
    auto acc = cleansed.lumen->getConstAccessor();
    EXPECT_TRUE(acc.isValueOn(openvdb::Coord(int(ci), 40, 48))); // fluid
    EXPECT_TRUE(acc.isValueOn(openvdb::Coord(int(ci), 44, 48))); // the partial-volume level
    EXPECT_TRUE(std::isfinite(cleansed.cleansedAboveHU));
}

TEST(LumenSegmentation, CleansingKeepsPoolsAndFilledStretchesButNotBoneBesideThem)
{
    // Tube along k (axis i = 30.2, j = 47.5, radius 5 voxels, k 12..83), 2 mm voxels: a pool in
    // its dependent half over k 20..35, the whole cross-section filled over k 56..63 (16 mm long,
    // radius 10 mm), and a bone (+900 HU) beside the pool, 2 voxels of wall from the tube's air
    // (i <= 35 at j = 47): within the bridge's reach of 4 voxels, so it joined the lumen before.
    CtVolume v = test::bodyWithTube(96, 5.0, 0.0, {2.0, 2.0, 2.0});
    const double ci = 47.5 - 96 * 0.18, cj = 47.5;
    for (int k = 20; k < 64; ++k)
        for (int j = 40; j <= 55; ++j)
            for (int i = 22; i <= 39; ++i) {
                float& h = v.hu[v.offset(i, j, k)];
                if (h > -900.0f || (i - ci) * (i - ci) + (j - cj) * (j - cj) > 25.0) continue;
                if (k >= 56 || (k < 36 && j < 47)) h = 500.0f;
            }
    for (int k = 20; k < 36; ++k)
        for (int j = 40; j <= 55; ++j)
            for (int i = 38; i <= 44; ++i) v.hu[v.offset(i, j, k)] = 900.0f;
    ASSERT_LT(v.hu[v.offset(35, 47, 30)], -900.0f);
    ASSERT_GT(v.hu[v.offset(36, 47, 30)], -900.0f);
    SegmentOptions so;
    so.cleanseFluid = true;
    const LumenSegmentation seg = segmentLumen(v, so);
    ASSERT_EQ(seg.kept.size(), 1u); // the filled stretch joins the tube's two air parts
    auto acc = seg.lumen->getConstAccessor();
    EXPECT_TRUE(acc.isValueOn(openvdb::Coord(30, 44, 30)));  // the pool
    EXPECT_TRUE(acc.isValueOn(openvdb::Coord(30, 47, 60)));  // the filled stretch
    EXPECT_TRUE(acc.isValueOn(openvdb::Coord(30, 47, 75)));  // the air beyond it
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(41, 47, 30))); // the bone
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(38, 47, 30)));
}

TEST(LumenSegmentation, CleansingAPhantomWithoutFluidAddsNoBone)
{
    // At 2.97 mm voxels the bridge reached the spine and pelvis through the wall: 21613 voxels of
    // bone joined a 38358-voxel lumen until 2026-12-24. With fluid, the pools are kept.
    PhantomOptions o;
    o.dims = openvdb::Coord(128);
    SegmentOptions so;
    so.cleanseFluid = true;
    const CtVolume dry = makePhantom(o).volume;
    const LumenSegmentation plain = segmentLumen(dry), cleansed = segmentLumen(dry, so);
    EXPECT_EQ(cleansed.lumen->activeVoxelCount(), plain.lumen->activeVoxelCount());
    EXPECT_EQ(cleansed.fluidVoxels, 0u);
    o.taggedFluid = true;
    const Phantom wet = makePhantom(o);
    const LumenSegmentation pools = segmentLumen(wet.volume, so);
    // The pools, their level and partial-volume rim: 1.37 times the truth's fluid at this size.
    EXPECT_GE(pools.fluidVoxels, wet.truth.fluidVoxels);
    EXPECT_LE(pools.fluidVoxels, wet.truth.fluidVoxels * 3 / 2);
}

TEST(LumenSegmentation, CleansingDoesNotJoinTheColonToTheOutsideThroughBone)
{
    // A bone (+900 HU, above the fluid threshold) 2 voxels from the skin and 2 from the colon air:
    // the fluid candidates' bridges reach both. Outside air is found on the air alone, before the
    // fluid joins, so the colon is not rejected with it (the 96-192^3 phantoms without fluid were).
    CtVolume v = test::bodyWithTube(96, 5.0, 0.0, {2.0, 2.0, 2.0});
    for (int k = 40; k <= 56; ++k)
        for (int j = 44; j <= 51; ++j)
            for (int i = 7; i <= 23; ++i) v.hu[v.offset(i, j, k)] = 900.0f;
    ASSERT_LT(v.hu[v.offset(4, 47, 48)], -900.0f);  // the skin is 2 voxels from the bone
    ASSERT_LT(v.hu[v.offset(26, 47, 48)], -900.0f); // so is the colon
    SegmentOptions so;
    so.cleanseFluid = true;
    const LumenSegmentation seg = segmentLumen(v, so);
    ASSERT_EQ(seg.kept.size(), 1u);
    auto acc = seg.lumen->getConstAccessor();
    EXPECT_TRUE(acc.isValueOn(openvdb::Coord(30, 47, 48))); // the tube
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(0, 0, 48)));  // outside
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(2, 47, 48))); // outside, beside the bone
    bool sawOutside = false;
    for (const auto& r : seg.rejected) sawOutside |= r.role == SegmentInfo::Role::Outside;
    EXPECT_TRUE(sawOutside);
    // Nor is the bone lumen: it has no level (segment/FluidLevels.h). Before 2026-12-24 it was.
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(20, 47, 48)));
    EXPECT_EQ(seg.fluidVoxels, 0u);
    // The same with a seed in the tube, and without cleansing (no fluid candidates to bridge).
    so.seed = openvdb::Vec3d(30, 47, 48);
    EXPECT_EQ(segmentLumen(v, so).kept.size(), 1u);
    EXPECT_EQ(segmentLumen(v).kept.size(), 1u);
}

namespace {
/// bodyWithTube's colon (axis i = 30.2, j = 47.5; radius 5 voxels) joined to the outside air by a
/// channel of air along i at j, k in [j0, j0 + w) x [k0, k0 + h), from the skin (i < 5) to it.
CtVolume colonJoinedToOutside(int j0, int w, int k0, int h)
{
    CtVolume v = test::bodyWithTube(96, 5.0, 18.0, {2.0, 2.0, 2.0});
    for (int k = k0; k < k0 + h; ++k)
        for (int j = j0; j < j0 + w; ++j)
            for (int i = 0; i <= 27; ++i) v.hu[v.offset(i, j, k)] = -1000.0f;
    return v;
}
} // namespace

TEST(LumenSegmentation, RectalCatheterNeckIsCutOffTheOutsideAir)
{
    // A 4 x 4 mm channel (the catheter's lumen) makes the colon one component with the outside.
    const CtVolume v = colonJoinedToOutside(47, 2, 60, 2);
    SegmentOptions keep;
    keep.outsideNeckMm = 0.0;
    EXPECT_THROW(segmentLumen(v, keep), EmptyResultError);
    const LumenSegmentation plain = segmentLumen(test::bodyWithTube(96, 5.0, 18.0, {2.0, 2.0, 2.0}));
    for (const bool cleanse : {false, true}) {
        SegmentOptions so;
        so.cleanseFluid = cleanse;
        const LumenSegmentation seg = segmentLumen(v, so);
        ASSERT_EQ(seg.kept.size(), 1u) << cleanse;
        // The colon, and of the channel at most its inner half: the cut lies where the grows from
        // the colon's and the outside's eroded cores meet.
        const double extra = double(seg.kept[0].voxels) - double(plain.kept[0].voxels);
        EXPECT_GE(extra, 0.0) << cleanse;
        EXPECT_LE(extra, 4.0 * 16) << cleanse;
        auto acc = seg.lumen->getConstAccessor();
        EXPECT_TRUE(acc.isValueOn(openvdb::Coord(30, 47, 48)));
        EXPECT_FALSE(acc.isValueOn(openvdb::Coord(3, 47, 60)));  // the channel outside the body
        EXPECT_FALSE(acc.isValueOn(openvdb::Coord(10, 47, 60))); // its outer half
        ASSERT_FALSE(seg.rejected.empty());
        EXPECT_EQ(seg.rejected[0].role, SegmentInfo::Role::Outside);
        EXPECT_GT(seg.rejected[0].voxels, 96u * 96u * 96u / 10u);
    }
    // A seed in the colon finds it too; one in the outside air is still refused.
    SegmentOptions seeded;
    seeded.seed = openvdb::Vec3d(30, 47, 48);
    EXPECT_EQ(segmentLumen(v, seeded).kept.size(), 1u);
    seeded.seed = openvdb::Vec3d(1, 1, 48);
    EXPECT_THROW(segmentLumen(v, seeded), EmptyResultError);
    // Deterministic across thread counts.
    SegmentOptions serial;
    serial.threaded = false;
    EXPECT_EQ(segmentLumen(v, serial).lumen->activeVoxelCount(), segmentLumen(v).lumen->activeVoxelCount());
}

TEST(LumenSegmentation, AirJoinedToTheOutsideOverAWideSlitStaysOutside)
{
    // A slit 2 mm thin but 128 mm long (air pressed between an arm and the body) is narrow like a
    // catheter but meets the outside over far more than a catheter's cross-section.
    const CtVolume v = colonJoinedToOutside(47, 1, 16, 64);
    EXPECT_THROW(segmentLumen(v), EmptyResultError);
    SegmentOptions bad;
    bad.outsideNeckMm = std::nan("");
    EXPECT_THROW(segmentLumen(v, bad), InputError);
}

TEST(LumenSegmentation, PhantomWithRectalTubeKeepsTheColonWithoutTheTube)
{
    PhantomOptions o;
    o.dims = openvdb::Coord(192);
    const LumenSegmentation plain = segmentLumen(makePhantom(o).volume);
    o.rectalTube = true;
    const Phantom ph = makePhantom(o);
    SegmentOptions keep;
    keep.outsideNeckMm = 0.0;
    EXPECT_THROW(segmentLumen(ph.volume, keep), EmptyResultError); // the colon is outside air
    const LumenSegmentation seg = segmentLumen(ph.volume);
    ASSERT_EQ(seg.kept.size(), 1u);
    // The colon's voxels and at most the tube's inner part.
    EXPECT_GE(seg.kept[0].voxels, plain.kept[0].voxels);
    EXPECT_LE(seg.kept[0].voxels, plain.kept[0].voxels + ph.truth.rectalTubeAirVoxels * 3 / 4);
    const openvdb::Vec3d outer = seg.lumen->transform().worldToIndex(ph.truth.rectalTubeWorld->second);
    EXPECT_FALSE(seg.lumen->tree().isValueOn(openvdb::Coord::round(outer)));
}

TEST(LumenSegmentation, RealColonIsOneSegmentNotTheOutsideAir)
{
    const std::string path = test::sharedData("colon-gca60/colon-gca60.nii.gz");
    if (path.empty()) GTEST_SKIP() << "shared data missing";
    const CtVolume v = readVolume(path);
    const LumenSegmentation seg = segmentLumen(v);
    ASSERT_EQ(seg.kept.size(), 1u);
    // The atlas JSON reports 417384 lumen voxels; partial-volume blur moves the -800 HU level a little.
    const double voxels = double(seg.kept[0].voxels);
    EXPECT_GT(voxels, 0.7 * 417384);
    EXPECT_LT(voxels, 1.3 * 417384);
    ASSERT_FALSE(seg.rejected.empty());
    EXPECT_EQ(seg.rejected[0].role, SegmentInfo::Role::Outside);
}

TEST(LumenSegmentation, GivenMaskReplacesThresholding)
{
    const CtVolume v = test::bodyWithTube(64, 4.0, 0.0, {2.0, 2.0, 2.0});
    const LumenSegmentation byThreshold = segmentLumen(v);
    // A mask holding only the tube (as a user's own segmentation would), written as NIfTI.
    CtVolume mask = v;
    auto acc = byThreshold.lumen->getConstAccessor();
    for (int k = 0; k < 64; ++k)
        for (int j = 0; j < 64; ++j)
            for (int i = 0; i < 64; ++i)
                mask.hu[v.offset(i, j, k)] = acc.isValueOn(openvdb::Coord(i, j, k)) ? 1.0f : 0.0f;
    const std::string path = test::outputPath("mask.nii.gz");
    writeVolume(mask, path);
    SegmentOptions so;
    so.maskPath = path;
    so.airThresholdHU = -2000.0f; // would find nothing: the mask must be what counts
    const LumenSegmentation byMask = segmentLumen(v, so);
    ASSERT_EQ(byMask.kept.size(), 1u);
    EXPECT_EQ(byMask.lumen->activeVoxelCount(), byThreshold.lumen->activeVoxelCount());

    CtVolume small = test::bodyWithTube(32, 4.0, 0.0);
    const std::string smallPath = test::outputPath("small-mask.nii.gz");
    writeVolume(small, smallPath);
    so.maskPath = smallPath;
    EXPECT_THROW(segmentLumen(v, so), InputError);

    // As many voxels, other voxels: shifted by half a voxel, or flipped along x.
    for (int variant = 0; variant < 2; ++variant) {
        CtVolume moved = mask;
        if (variant == 0) {
            moved.indexToWorld.setTranslation(moved.indexToWorld.getTranslation() +
                                              openvdb::Vec3d(1.0, 0, 0));
        } else {
            openvdb::math::Mat4d flip = openvdb::math::Mat4d::identity();
            flip(0, 0) = -1.0;
            flip(3, 0) = 63.0; // index i -> 63 - i
            moved.indexToWorld = flip * moved.indexToWorld;
        }
        const std::string movedPath = test::outputPath("moved-mask.nii.gz");
        writeVolume(moved, movedPath);
        so.maskPath = movedPath;
        EXPECT_THROW(segmentLumen(v, so), InputError) << variant;
    }
}
