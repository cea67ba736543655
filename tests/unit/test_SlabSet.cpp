// Slab sets: the invariants of docs/slabs.md checked by brute force on lumen shapes built in code.
#include "SlabShapes.h"
#include "TestSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/slab/SlabSet.h>

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <map>
#include <queue>
#include <set>

using namespace vdbslab;
using openvdb::Coord;
using openvdb::CoordBBox;

namespace {

struct Init
{
    Init() { openvdb::initialize(); }
} gInit;

std::string canonical(SlabSet s)
{
    s.buildSeconds = 0;
    return encodeSlabSet(s);
}

std::vector<Coord> lumenVoxels(const openvdb::BoolGrid& g)
{
    std::vector<Coord> out;
    for (auto it = g.tree().cbeginValueOn(); it; ++it) {
        CoordBBox b;
        it.getBoundingBox(b);
        for (auto c = b.begin(); c; ++c) out.push_back(*c);
    }
    return out;
}

/// Every invariant of one set, by brute force.
void checkSet(const openvdb::BoolGrid& g, const SlabSet& set)
{
    const int aw = set.axis, au = slabAxisU(aw), av = slabAxisV(aw), d = set.thickness;
    const std::vector<Coord> vox = lumenVoxels(g);
    std::set<Coord> lumen(vox.begin(), vox.end());
    ASSERT_EQ(set.upBegin.size(), set.slabs.size() + 1);
    ASSERT_EQ(set.layerBegin.back(), set.slabs.size());

    // Each lumen voxel: in exactly one region of its layer (slabAt finds it; regions are disjoint,
    // checked below) and inside that slab's box; boxes are the tightest boxes of their regions.
    std::vector<CoordBBox> tight(set.slabs.size());
    std::vector<std::uint64_t> count(set.slabs.size(), 0);
    std::map<std::int32_t, std::set<std::pair<int, int>>> columns; // layer -> projected columns
    for (const Coord& c : vox) {
        const std::int64_t s = set.slabAt(c);
        ASSERT_GE(s, 0) << c;
        EXPECT_TRUE(set.slabs[std::size_t(s)].box.isInside(c)) << c;
        EXPECT_EQ(set.slabs[std::size_t(s)].layer, set.layerOf(c[aw]));
        tight[std::size_t(s)].expand(c);
        ++count[std::size_t(s)];
        columns[set.layerOf(c[aw])].insert({c[au], c[av]});
    }
    for (std::size_t s = 0; s < set.slabs.size(); ++s) {
        EXPECT_EQ(tight[s], set.slabs[s].box) << "slab " << s;
        EXPECT_EQ(count[s], set.slabs[s].voxels) << "slab " << s;
    }
    // Regions: disjoint, exactly the OR-compressed columns, each 4-connected and maximal.
    for (int l = 0; l < set.layerCount(); ++l) {
        std::map<std::pair<int, int>, std::uint32_t> owner;
        for (std::uint32_t s = set.layerBegin[std::size_t(l)]; s < set.layerBegin[std::size_t(l) + 1]; ++s) {
            EXPECT_EQ(set.slabs[s].layer, set.firstLayer + l);
            for (std::uint32_t r = 0; r < set.slabs[s].runCount; ++r) {
                const SlabRun& run = set.runs[set.slabs[s].firstRun + r];
                for (int u = run.u0; u <= run.u1; ++u) ASSERT_TRUE(owner.insert({{u, run.v}, s}).second);
            }
        }
        std::set<std::pair<int, int>> painted;
        for (auto& kv : owner) painted.insert(kv.first);
        EXPECT_EQ(painted, columns[set.firstLayer + l]) << "layer " << l;
        const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
        std::map<std::uint32_t, std::size_t> reached;
        std::set<std::pair<int, int>> visited;
        for (auto& kv : owner) {
            for (int k = 0; k < 4; ++k) {
                auto it = owner.find({kv.first.first + du[k], kv.first.second + dv[k]});
                EXPECT_TRUE(it == owner.end() || it->second == kv.second) << "adjacent regions not merged";
            }
            if (visited.count(kv.first)) continue;
            EXPECT_EQ(reached.count(kv.second), 0u) << "region " << kv.second << " is not connected";
            std::queue<std::pair<int, int>> q;
            q.push(kv.first);
            visited.insert(kv.first);
            std::size_t n = 0;
            while (!q.empty()) {
                auto p = q.front();
                q.pop();
                ++n;
                for (int k = 0; k < 4; ++k) {
                    std::pair<int, int> nb{p.first + du[k], p.second + dv[k]};
                    if (owner.count(nb) && !visited.count(nb)) visited.insert(nb), q.push(nb);
                }
            }
            reached[kv.second] = n;
        }
    }
    // Portals: every lumen voxel pair across a layer plane is covered by the portal of its two
    // slabs, and each portal's rectangle is exactly the bounding rectangle of its pairs.
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::size_t> byPair;
    for (std::size_t i = 0; i < set.portals.size(); ++i) {
        const Portal& p = set.portals[i];
        EXPECT_TRUE(byPair.insert({{p.lower, p.upper}, i}).second) << "duplicate portal";
        EXPECT_EQ(set.slabs[p.upper].layer, set.slabs[p.lower].layer + 1);
        EXPECT_EQ(p.plane, set.slabs[p.upper].layer * d);
    }
    std::vector<std::pair<int, int>> lo(set.portals.size(), {INT32_MAX, INT32_MAX}),
        hi(set.portals.size(), {INT32_MIN, INT32_MIN});
    std::vector<std::uint32_t> cols(set.portals.size(), 0);
    for (const Coord& c : vox) {
        Coord up = c;
        up[aw] += 1;
        if (set.layerOf(up[aw]) == set.layerOf(c[aw]) || !lumen.count(up)) continue;
        const auto key = std::make_pair(std::uint32_t(set.slabAt(c)), std::uint32_t(set.slabAt(up)));
        auto it = byPair.find(key);
        ASSERT_NE(it, byPair.end()) << "no portal for the pair at " << c;
        const Portal& p = set.portals[it->second];
        EXPECT_TRUE(c[au] >= p.u0 && c[au] <= p.u1 && c[av] >= p.v0 && c[av] <= p.v1) << c;
        auto& l = lo[it->second];
        auto& h = hi[it->second];
        l = {std::min(l.first, c[au]), std::min(l.second, c[av])};
        h = {std::max(h.first, c[au]), std::max(h.second, c[av])};
        ++cols[it->second];
    }
    for (std::size_t i = 0; i < set.portals.size(); ++i) {
        const Portal& p = set.portals[i];
        EXPECT_EQ(lo[i], std::make_pair(p.u0, p.v0)) << "portal " << i << " not tight";
        EXPECT_EQ(hi[i], std::make_pair(p.u1, p.v1)) << "portal " << i << " not tight";
        EXPECT_EQ(cols[i], p.columns);
    }
    // Graph: each portal listed once up from its lower slab and once down from its upper slab.
    for (std::uint32_t s = 0; s < set.slabs.size(); ++s) {
        for (std::uint32_t k = set.upBegin[s]; k < set.upBegin[s + 1]; ++k)
            EXPECT_EQ(set.portals[set.upPortals[k]].lower, s);
        for (std::uint32_t k = set.downBegin[s]; k < set.downBegin[s + 1]; ++k)
            EXPECT_EQ(set.portals[set.downPortals[k]].upper, s);
    }
}

void checkAll(const openvdb::BoolGrid& g, int thickness)
{
    SlabOptions o;
    o.thickness = thickness;
    const SlabSets sets = buildSlabSets(g, o);
    EXPECT_EQ(sets.lumenVoxels, g.activeVoxelCount());
    for (int a = 0; a < 3; ++a) {
        SCOPED_TRACE("axis " + std::to_string(a) + " thickness " + std::to_string(thickness));
        EXPECT_EQ(sets[a].axis, a);
        checkSet(g, sets[a]);
    }
}

} // namespace

TEST(SlabSet, StraightTubesAlongEachAxis)
{
    for (int a = 0; a < 3; ++a) {
        const auto s = test::straightTube(a, 50, 6);
        for (int d : {1, 3, 8, 16, 200}) checkAll(*s.lumen, d);
        SlabOptions o;
        o.thickness = 10;
        const SlabSet set = buildSlabSet(*s.lumen, a, o);
        // A straight tube along the axis: one slab per layer, one portal per plane.
        EXPECT_EQ(set.slabs.size(), std::size_t(set.layerCount()));
        EXPECT_EQ(set.portals.size(), set.slabs.size() - 1);
    }
}

TEST(SlabSet, TorusUBendHelix)
{
    const auto t = test::torus({40, 40, 20}, 20, 5);
    const auto u = test::uBend();
    const auto h = test::helix();
    for (int d : {1, 5, 16, 1000}) {
        checkAll(*t.lumen, d);
        checkAll(*u.lumen, d);
        checkAll(*h.lumen, d);
    }
    // The U-bend seen along z: two legs (two slabs) per layer below the bend, joined at the top.
    SlabOptions o;
    o.thickness = 8;
    const SlabSet z = buildSlabSet(*u.lumen, 2, o);
    EXPECT_EQ(z.layerBegin[1] - z.layerBegin[0], 2u);
    EXPECT_EQ(z.layerBegin.back() - z.layerBegin[std::size_t(z.layerCount() - 1)], 1u);
}

TEST(SlabSet, OneVoxelAndEmptyLumen)
{
    auto g = openvdb::BoolGrid::create(false);
    g->tree().setValueOn(Coord(5, -3, 7), true);
    for (int d : {1, 4, 100000}) {
        SlabOptions o;
        o.thickness = d;
        const SlabSets sets = buildSlabSets(*g, o);
        for (int a = 0; a < 3; ++a) {
            ASSERT_EQ(sets[a].slabs.size(), 1u);
            EXPECT_EQ(sets[a].slabs[0].box, CoordBBox(Coord(5, -3, 7), Coord(5, -3, 7)));
            EXPECT_EQ(sets[a].portals.size(), 0u);
            EXPECT_EQ(sets[a].slabAt(Coord(5, -3, 7)), 0);
            EXPECT_EQ(sets[a].slabAt(Coord(6, -2, 8)), -1); // another column in every set
            checkSet(*g, sets[a]);
        }
    }
    auto empty = openvdb::BoolGrid::create(false);
    const SlabSets e = buildSlabSets(*empty);
    for (int a = 0; a < 3; ++a) {
        EXPECT_TRUE(e[a].slabs.empty());
        EXPECT_TRUE(e[a].portals.empty());
        EXPECT_EQ(e[a].layerCount(), 0);
        EXPECT_EQ(e[a].slabAt(Coord(0)), -1);
        EXPECT_EQ(e[a].boxVoxels(), 0u);
    }
    SlabOptions bad;
    bad.thickness = -1;
    EXPECT_THROW(buildSlabSets(*g, bad), Error);
}

TEST(SlabSet, DefaultThicknessIsALength)
{
    // About 12 mm over the smallest spacing, whatever the voxel size (docs/slabs.md).
    EXPECT_EQ(defaultSlabThickness(openvdb::Vec3d(0.742)), 16);
    EXPECT_EQ(defaultSlabThickness(openvdb::Vec3d(1.5)), 8);
    EXPECT_EQ(defaultSlabThickness(openvdb::Vec3d(2.97)), 4);
    EXPECT_EQ(defaultSlabThickness(openvdb::Vec3d(0.6, 0.6, 2.5)), 20); // the finest axis decides
    EXPECT_EQ(defaultSlabThickness(openvdb::Vec3d(100.0)), 2);          // clamped to [2, 64]
    EXPECT_EQ(defaultSlabThickness(openvdb::Vec3d(1e-3)), 64);
    for (const double bad : {0.0, -1.0, double(NAN), double(INFINITY)})
        EXPECT_THROW(defaultSlabThickness(openvdb::Vec3d(1.0, bad, 1.0)), Error) << bad;

    // Thickness 0 builds with the lumen's default; the same sets as asking for it.
    auto g = test::randomVoxels(5, 400, 40);
    g->setTransform(openvdb::math::Transform::createLinearTransform(3.0));
    const SlabSets byDefault = buildSlabSets(*g);
    EXPECT_EQ(byDefault.thickness, 4);
    SlabOptions four;
    four.thickness = 4;
    const SlabSets asked = buildSlabSets(*g, four);
    for (int a = 0; a < 3; ++a) {
        EXPECT_EQ(byDefault[a].thickness, 4);
        EXPECT_EQ(canonical(byDefault[a]), canonical(asked[a]));
    }
}

TEST(SlabSet, RandomVoxelsNegativeCoordinates)
{
    for (std::uint32_t seed : {1u, 2u, 3u}) {
        const auto g = test::randomVoxels(seed, 400, 40);
        for (int d : {1, 2, 7, 8, 9}) checkAll(*g, d);
    }
}

TEST(SlabSet, ActiveTilesMatchTheirVoxels)
{
    // fill() makes tiles (8^3 and 128^3) where whole nodes are covered; the result must equal the
    // build on the same lumen with its tiles voxelized.
    auto g = openvdb::BoolGrid::create(false);
    g->tree().fill(CoordBBox(Coord(0), Coord(127)), true, true);
    g->tree().fill(CoordBBox(Coord(130, 3, 5), Coord(170, 40, 60)), true, true);
    g->tree().setValueOn(Coord(-1, 64, 64), true);
    ASSERT_GT(g->tree().activeTileCount(), 0u);
    auto v = g->deepCopy();
    v->tree().voxelizeActiveTiles();
    ASSERT_EQ(v->tree().activeTileCount(), 0u);
    for (int d : {5, 16, 300}) {
        SlabOptions o;
        o.thickness = d;
        const SlabSets a = buildSlabSets(*g, o), b = buildSlabSets(*v, o);
        for (int k = 0; k < 3; ++k) EXPECT_EQ(canonical(a[k]), canonical(b[k]));
    }
}

TEST(SlabSet, DeterministicAndThreadCountIndependent)
{
    const auto h = test::helix();
    const auto r = test::randomVoxels(7, 2000, 80);
    for (const auto* g : {h.lumen.get(), r.get()}) {
        SlabOptions serial;
        serial.thickness = 6;
        serial.threaded = false;
        const SlabSets ref = buildSlabSets(*g, serial);
        for (int threads : {1, 2, 4}) {
            tbb::global_control c(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
            SlabOptions o = serial;
            o.threaded = true;
            for (int rep = 0; rep < 2; ++rep) {
                const SlabSets got = buildSlabSets(*g, o);
                for (int a = 0; a < 3; ++a) EXPECT_EQ(canonical(got[a]), canonical(ref[a]));
            }
        }
    }
}

TEST(SlabSet, StoreAndLoadThroughTheAsset)
{
    const auto h = test::helix();
    SlabOptions o;
    o.thickness = 12;
    const SlabSets sets = buildSlabSets(*h.lumen, o);
    Asset asset;
    asset.lumen = h.lumen;
    asset.density = openvdb::FloatGrid::create(0.0f);
    asset.density->setName("density");
    asset.lumen->setName("lumen");
    asset.density->setTransform(asset.lumen->transform().copy());
    asset.dims = Coord(100, 100, 100);
    storeSlabSets(asset, sets);
    auto check = [&](const Asset& a) {
        const auto back = loadSlabSets(a);
        ASSERT_TRUE(back.has_value());
        EXPECT_EQ(back->thickness, 12);
        EXPECT_EQ(back->lumenVoxels, sets.lumenVoxels);
        for (int k = 0; k < 3; ++k) EXPECT_EQ(canonical(back->sets[std::size_t(k)]), canonical(sets[k]));
    };
    check(asset);
    const std::string path = test::outputPath("slabs_roundtrip.vdb");
    writeAsset(asset, path);
    check(readAsset(path));

    // Stale tables (the lumen changed) are not returned; an asset without tables gives nullopt.
    Asset changed = asset;
    changed.lumen = h.lumen->deepCopy();
    changed.lumen->tree().setValueOn(Coord(500, 500, 500), true);
    EXPECT_FALSE(loadSlabSets(changed).has_value());
    Asset none;
    none.lumen = h.lumen;
    EXPECT_FALSE(loadSlabSets(none).has_value());
    // Corrupt tables throw InputError.
    Asset corrupt = asset;
    corrupt.extraMetadata.removeMeta(std::string(kSlabsKeyPrefix) + "y");
    corrupt.extraMetadata.insertMeta(std::string(kSlabsKeyPrefix) + "y", openvdb::StringMetadata("QUJD"));
    EXPECT_THROW(loadSlabSets(corrupt), InputError);
    EXPECT_THROW(decodeSlabSet("not base64!"), Error);
    std::string text = encodeSlabSet(sets[0]);
    text[text.size() / 2] = text[text.size() / 2] == 'A' ? 'B' : 'A';
    EXPECT_THROW(decodeSlabSet(text), Error);
}

TEST(SlabSet, PhantomAndRealColon)
{
    PhantomOptions po;
    po.dims = Coord(96, 96, 96);
    const Phantom ph = makePhantom(po);
    const LumenSegmentation seg = segmentLumen(ph.volume);
    ASSERT_GT(seg.lumen->activeVoxelCount(), 0u);
    checkAll(*seg.lumen, defaultSlabThickness(*seg.lumen));

    const std::string nii = test::sharedData("colon-gca60/colon-gca60.nii.gz");
    if (nii.empty() || !test::fileExists(nii)) GTEST_SKIP() << "real colon data not available";
    const LumenSegmentation real = segmentLumen(readVolume(nii));
    const SlabSets sets = buildSlabSets(*real.lumen);
    checkSet(*real.lumen, sets[2]); // one set by brute force keeps the test short
    for (int a = 0; a < 3; ++a) {
        EXPECT_GT(sets[a].slabs.size(), 5u);
        // The paper: far fewer voxels in the slabs than in the volume.
        EXPECT_LT(double(sets[a].boxVoxels()), 0.2 * 186.0 * 224.0 * 229.0);
    }
}
