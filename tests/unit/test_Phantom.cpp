// Tests of the built-in CT colonography phantom (include/vdbslab/phantom/Phantom.h).
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <vector>

using namespace vdbslab;

namespace {

PhantomOptions opts(int n, std::uint32_t seed = 1)
{
    PhantomOptions o;
    o.dims = openvdb::Coord(n, n, n);
    o.seed = seed;
    return o;
}

PhantomOptions clean(int n, std::uint32_t seed = 1)
{
    PhantomOptions o = opts(n, seed);
    o.noiseSigmaHU = 0.0;
    return o;
}

bool sameBytes(const CtVolume& a, const CtVolume& b)
{
    return a.dims == b.dims && a.hu.size() == b.hu.size() &&
           std::memcmp(a.hu.data(), b.hu.data(), a.hu.size() * sizeof(float)) == 0;
}

openvdb::Vec3d worldToIndex(const CtVolume& v, const openvdb::Vec3d& w)
{
    return v.indexToWorld.inverse().transform(w);
}

/// Trilinear HU at a world point (clamped to the volume).
double sampleWorld(const CtVolume& v, const openvdb::Vec3d& w)
{
    const openvdb::Vec3d x = worldToIndex(v, w);
    int i0[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
        const double c = std::clamp(x[a], 0.0, double(v.dims[a] - 1));
        i0[a] = std::min(int(std::floor(c)), v.dims[a] - 2);
        f[a] = c - i0[a];
    }
    double acc = 0.0;
    for (int dz = 0; dz < 2; ++dz)
        for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx)
                acc += (dx ? f[0] : 1 - f[0]) * (dy ? f[1] : 1 - f[1]) * (dz ? f[2] : 1 - f[2]) *
                       v.at(i0[0] + dx, i0[1] + dy, i0[2] + dz);
    return acc;
}

double nearestWorld(const CtVolume& v, const openvdb::Vec3d& w)
{
    const openvdb::Vec3d x = worldToIndex(v, w);
    int c[3];
    for (int a = 0; a < 3; ++a) c[a] = std::clamp(int(std::lround(x[a])), 0, v.dims[a] - 1);
    return v.at(c[0], c[1], c[2]);
}

/// 6-connected components of air (HU < -800). Returns per-voxel labels (0 = not air) and, per
/// label, voxel count and whether it touches the volume border.
struct Components
{
    std::vector<int> label;
    std::vector<std::size_t> size{0};
    std::vector<bool> border{false};
};

Components airComponents(const CtVolume& v)
{
    Components c;
    c.label.assign(v.hu.size(), 0);
    const int nx = v.dims.x(), ny = v.dims.y(), nz = v.dims.z();
    std::vector<std::size_t> stack;
    for (std::size_t start = 0; start < v.hu.size(); ++start) {
        if (c.label[start] || !(v.hu[start] < -800.0f)) continue;
        const int id = int(c.size.size());
        c.size.push_back(0);
        c.border.push_back(false);
        c.label[start] = id;
        stack.push_back(start);
        while (!stack.empty()) {
            const std::size_t o = stack.back();
            stack.pop_back();
            ++c.size[std::size_t(id)];
            const int i = int(o % std::size_t(nx)), j = int((o / std::size_t(nx)) % std::size_t(ny)),
                      k = int(o / (std::size_t(nx) * std::size_t(ny)));
            if (i == 0 || j == 0 || k == 0 || i == nx - 1 || j == ny - 1 || k == nz - 1)
                c.border[std::size_t(id)] = true;
            const int nb[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
            for (const auto& d : nb) {
                const int a = i + d[0], b = j + d[1], e = k + d[2];
                if (a < 0 || b < 0 || e < 0 || a >= nx || b >= ny || e >= nz) continue;
                const std::size_t q = v.offset(a, b, e);
                if (!c.label[q] && v.hu[q] < -800.0f) {
                    c.label[q] = id;
                    stack.push_back(q);
                }
            }
        }
    }
    return c;
}

int labelAt(const Components& c, const CtVolume& v, const openvdb::Vec3d& w)
{
    const openvdb::Vec3d x = worldToIndex(v, w);
    int ijk[3];
    for (int a = 0; a < 3; ++a) ijk[a] = std::clamp(int(std::lround(x[a])), 0, v.dims[a] - 1);
    return c.label[v.offset(ijk[0], ijk[1], ijk[2])];
}

double voxelMl(const CtVolume& v)
{
    const openvdb::Vec3d s = v.spacing();
    return s.x() * s.y() * s.z() / 1000.0;
}

} // namespace

TEST(Phantom, DeterministicPerSeed)
{
    const Phantom a = makePhantom(opts(64, 7));
    const Phantom b = makePhantom(opts(64, 7));
    const Phantom c = makePhantom(opts(64, 8));
    EXPECT_TRUE(sameBytes(a.volume, b.volume));
    EXPECT_FALSE(sameBytes(a.volume, c.volume));
    EXPECT_EQ(phantomTruthToJson(a), phantomTruthToJson(b));
    EXPECT_NE(phantomTruthToJson(a), phantomTruthToJson(c));
    EXPECT_EQ(a.truth.seed, 7u);
}

TEST(Phantom, IndependentOfThreadCount)
{
    PhantomOptions o = opts(64, 3);
    o.dims = openvdb::Coord(64, 72, 80);
    o.taggedFluid = true;
    const Phantom threaded = makePhantom(o);
    Phantom single;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        single = makePhantom(o);
    }
    o.threaded = false;
    const Phantom serial = makePhantom(o);
    EXPECT_TRUE(sameBytes(threaded.volume, single.volume));
    EXPECT_TRUE(sameBytes(threaded.volume, serial.volume));
}

TEST(Phantom, AnatomyIsTheSameAtEveryResolution)
{
    const Phantom lo = makePhantom(opts(16, 5));
    const Phantom hi = makePhantom(opts(96, 5));
    ASSERT_EQ(lo.truth.centerlineWorld.size(), hi.truth.centerlineWorld.size());
    for (std::size_t i = 0; i < lo.truth.centerlineWorld.size(); ++i)
        ASSERT_LT((lo.truth.centerlineWorld[i] - hi.truth.centerlineWorld[i]).length(), 1e-6);
    ASSERT_EQ(lo.truth.polyps.size(), hi.truth.polyps.size());
}

TEST(Phantom, ColonPathIsPlausibleAndDoesNotTouchItself)
{
    for (std::uint32_t seed = 1; seed <= 12; ++seed) {
        const PhantomTruth t = makePhantom(opts(16, seed)).truth; // truth does not depend on dims
        SCOPED_TRACE("seed " + std::to_string(seed));
        ASSERT_GT(t.centerlineWorld.size(), 100u);
        ASSERT_EQ(t.radiusMm.size(), t.centerlineWorld.size());
        ASSERT_EQ(t.arcLengthMm.size(), t.centerlineWorld.size());
        EXPECT_NEAR(t.anatomyScale, 1.0, 1e-12);
        EXPECT_GT(t.lengthMm, 1050.0);
        EXPECT_LT(t.lengthMm, 1600.0);
        EXPECT_DOUBLE_EQ(t.arcLengthMm.back(), t.lengthMm);
        for (std::size_t i = 1; i < t.centerlineWorld.size(); ++i) {
            const double step = (t.centerlineWorld[i] - t.centerlineWorld[i - 1]).length();
            ASSERT_GT(step, 0.2);
            ASSERT_LT(step, 1.5); // about every millimetre
            ASSERT_GT(t.arcLengthMm[i], t.arcLengthMm[i - 1]);
        }
        const double* rmax = &*std::max_element(t.radiusMm.begin(), t.radiusMm.end());
        const double* rmin = &*std::min_element(t.radiusMm.begin(), t.radiusMm.end());
        EXPECT_LE(*rmax, 26.0);
        EXPECT_GE(*rmin, 5.0); // folds constrict, never close (no collapse requested)
        // rectum low, posterior and midline; caecum low right; flexures high
        const openvdb::Vec3d rectum = t.centerlineWorld.front(), caecum = t.centerlineWorld.back();
        EXPECT_LT(rectum.z(), 60.0);
        EXPECT_LT(std::abs(rectum.x()), 15.0);
        EXPECT_LT(rectum.y(), -10.0);
        EXPECT_GT(caecum.x(), 60.0);
        EXPECT_LT(caecum.z(), 120.0);
        ASSERT_EQ(t.segments.size(), 6u);
        const char* names[] = {"rectum", "sigmoid", "descending", "transverse", "ascending", "caecum"};
        for (std::size_t s = 0; s < 6; ++s) {
            EXPECT_EQ(t.segments[s].name, names[s]);
            EXPECT_LT(t.segments[s].beginMm, t.segments[s].endMm);
            if (s) {
                EXPECT_DOUBLE_EQ(t.segments[s].beginMm, t.segments[s - 1].endMm);
            }
        }
        // descending colon on the patient's left (-x), ascending on the right (+x)
        auto at = [&](double s) {
            const std::size_t i =
                std::lower_bound(t.arcLengthMm.begin(), t.arcLengthMm.end(), s) - t.arcLengthMm.begin();
            return t.centerlineWorld[std::min(i, t.centerlineWorld.size() - 1)];
        };
        EXPECT_LT(at(0.5 * (t.segments[2].beginMm + t.segments[2].endMm)).x(), -70.0);
        EXPECT_GT(at(0.5 * (t.segments[4].beginMm + t.segments[4].endMm)).x(), 70.0);
        // self clearance: outer walls of non-neighbouring parts keep a few mm of fat between them
        const double wall = t.wallThicknessMm;
        double minGap = std::numeric_limits<double>::infinity();
        for (std::size_t a = 0; a < t.centerlineWorld.size(); a += 2)
            for (std::size_t b = a + 2; b < t.centerlineWorld.size(); b += 2) {
                const double reach = t.radiusMm[a] + t.radiusMm[b] + 2.0 * wall;
                if (t.arcLengthMm[b] - t.arcLengthMm[a] < 2.0 * reach + 10.0) continue;
                minGap = std::min(minGap, (t.centerlineWorld[a] - t.centerlineWorld[b]).length() - reach);
            }
        EXPECT_GE(minGap, 4.0);
        // polyps: 4-6, radius 3-8 mm, sitting on the lumen wall
        EXPECT_GE(t.polyps.size(), 4u);
        EXPECT_LE(t.polyps.size(), 6u);
        for (const PhantomPolyp& p : t.polyps) {
            EXPECT_GE(p.radiusMm, 3.0);
            EXPECT_LE(p.radiusMm, 8.0);
            const openvdb::Vec3d c = at(p.arcLengthMm);
            const std::size_t i =
                std::lower_bound(t.arcLengthMm.begin(), t.arcLengthMm.end(), p.arcLengthMm) -
                t.arcLengthMm.begin();
            const double fromAxis = (p.centerWorld - c).length();
            EXPECT_LT(fromAxis, t.radiusMm[i]);
            EXPECT_GT(fromAxis + p.radiusMm, t.radiusMm[i]); // attached to the wall
            EXPECT_LT(fromAxis - p.radiusMm, t.radiusMm[i]);
        }
        ASSERT_EQ(t.openIntervalsMm.size(), 1u);
        EXPECT_DOUBLE_EQ(t.openIntervalsMm[0].first, 0.0);
        EXPECT_DOUBLE_EQ(t.openIntervalsMm[0].second, t.lengthMm);
    }
}

TEST(Phantom, CenterlineInAirPolypsTissueOutsideAir)
{
    const Phantom ph = makePhantom(clean(128));
    const CtVolume& v = ph.volume;
    double worst = -2000.0;
    for (const auto& p : ph.truth.centerlineWorld) worst = std::max(worst, sampleWorld(v, p));
    EXPECT_LT(worst, -800.0) << "a centerline point is not in air";
    EXPECT_LT(v.at(0, 0, 0), -990.0);
    EXPECT_LT(v.at(v.dims.x() - 1, v.dims.y() - 1, v.dims.z() - 1), -990.0);
    EXPECT_GT(v.at(v.dims.x() / 2, v.dims.y() / 2, v.dims.z() / 2), -300.0); // inside the body
    // bone posterior of the centre (spine)
    double bone = -2000.0;
    for (int j = 0; j < v.dims.y() / 2; ++j)
        bone = std::max(bone, double(v.at(v.dims.x() / 2, j, v.dims.z() / 2)));
    EXPECT_GT(bone, 500.0);
    const double lumenFraction = double(ph.truth.lumenAirVoxels) / double(v.voxelCount());
    EXPECT_GT(lumenFraction, 0.005);
    EXPECT_LT(lumenFraction, 0.05);

    PhantomOptions sharp = clean(128);
    sharp.blurSigmaVoxels = 0.0;
    const Phantom s = makePhantom(sharp);
    ASSERT_FALSE(s.truth.polyps.empty());
    for (const PhantomPolyp& p : s.truth.polyps) EXPECT_GT(nearestWorld(s.volume, p.centerWorld), 0.0);
    for (const PhantomPolyp& p : ph.truth.polyps) EXPECT_GT(sampleWorld(v, p.centerWorld), -500.0);
}

TEST(Phantom, AirComponentsAreOutsideTwoLungsAndOneColon)
{
    const Phantom ph = makePhantom(clean(96, 2));
    const CtVolume& v = ph.volume;
    const Components c = airComponents(v);
    const int colon = labelAt(c, v, ph.truth.centerlineWorld[ph.truth.centerlineWorld.size() / 2]);
    ASSERT_GT(colon, 0);
    EXPECT_FALSE(c.border[std::size_t(colon)]);
    for (const auto& p : ph.truth.centerlineWorld) ASSERT_EQ(labelAt(c, v, p), colon);
    ASSERT_EQ(ph.truth.lungCentersWorld.size(), 2u);
    std::map<int, int> inner; // non-border components of at least 2 ml
    for (std::size_t id = 1; id < c.size.size(); ++id)
        if (!c.border[id] && double(c.size[id]) * voxelMl(v) >= 2.0) inner[int(id)] = 1;
    EXPECT_EQ(inner.size(), 3u); // colon + two lungs
    for (const auto& lc : ph.truth.lungCentersWorld) {
        const int lung = labelAt(c, v, lc);
        ASSERT_GT(lung, 0);
        EXPECT_NE(lung, colon);
        EXPECT_FALSE(c.border[std::size_t(lung)]);
        EXPECT_GE(double(c.size[std::size_t(lung)]) * voxelMl(v), 300.0);
        EXPECT_GT(lc.z(), 250.0); // superior
        double far = std::numeric_limits<double>::infinity();
        for (const auto& p : ph.truth.centerlineWorld) far = std::min(far, (p - lc).length());
        EXPECT_GT(far, 40.0);
    }
    // outside air is one component touching the border
    EXPECT_TRUE(c.border[std::size_t(c.label[0])]);
}

TEST(Phantom, CollapsedSegmentSplitsTheLumenInTwo)
{
    PhantomOptions o = clean(96, 4);
    o.collapsedSegment = true;
    const Phantom ph = makePhantom(o);
    const PhantomTruth& t = ph.truth;
    ASSERT_EQ(t.openIntervalsMm.size(), 2u);
    const double gapBegin = t.openIntervalsMm[0].second, gapEnd = t.openIntervalsMm[1].first;
    EXPECT_GE(gapEnd - gapBegin, 30.0);
    EXPECT_LE(gapEnd - gapBegin, 40.0);
    EXPECT_GT(gapBegin, t.segments[2].beginMm); // in the descending colon
    EXPECT_LT(gapEnd, t.segments[2].endMm);
    std::size_t mid = 0;
    while (t.arcLengthMm[mid] < 0.5 * (gapBegin + gapEnd)) ++mid;
    EXPECT_EQ(t.radiusMm[mid], 0.0);
    EXPECT_GT(sampleWorld(ph.volume, t.centerlineWorld[mid]), -200.0) << "collapsed midpoint is not tissue";
    const Components c = airComponents(ph.volume);
    const int first = labelAt(c, ph.volume, t.centerlineWorld[0]);
    const int second = labelAt(c, ph.volume, t.centerlineWorld.back());
    ASSERT_GT(first, 0);
    ASSERT_GT(second, 0);
    EXPECT_NE(first, second);
    for (std::size_t i = 0; i < t.centerlineWorld.size(); ++i) {
        const double s = t.arcLengthMm[i];
        if (s < gapBegin - 15.0) {
            ASSERT_EQ(labelAt(c, ph.volume, t.centerlineWorld[i]), first) << s;
        }
        if (s > gapEnd + 15.0) {
            ASSERT_EQ(labelAt(c, ph.volume, t.centerlineWorld[i]), second) << s;
        }
    }
}

TEST(Phantom, RefusesWhatTheMemoryBudgetCannotHold)
{
    PhantomOptions o = opts(64);
    o.memoryBudgetBytes = std::uint64_t(64) * 64 * 64 * (4 + o.workBytesPerVoxel) - 1;
    EXPECT_THROW(makePhantom(o), ResourceError);
    o.memoryBudgetBytes += 1;
    EXPECT_EQ(makePhantom(o).volume.dims, openvdb::Coord(64));
}

TEST(Phantom, RectalTubeJoinsTheColonToTheOutsideAir)
{
    PhantomOptions o = clean(192, 1);
    const Phantom plain = makePhantom(o);
    o.rectalTube = true;
    const Phantom ph = makePhantom(o);
    const PhantomTruth& t = ph.truth;
    ASSERT_TRUE(t.rectalTubeWorld.has_value());
    EXPECT_FALSE(plain.truth.rectalTubeWorld.has_value());
    EXPECT_DOUBLE_EQ(t.rectalTubeInnerRadiusMm, 3.5 * t.anatomyScale);
    EXPECT_GT(t.rectalTubeAirVoxels, 100u);
    EXPECT_EQ(t.lumenAirVoxels, plain.truth.lumenAirVoxels); // the colon is painted as before
    const Components c = airComponents(ph.volume);
    const int colon = labelAt(c, ph.volume, t.centerlineWorld[t.centerlineWorld.size() / 2]);
    ASSERT_GT(colon, 0);
    EXPECT_TRUE(c.border[std::size_t(colon)]); // the tube's air reaches the outside air
    EXPECT_EQ(labelAt(c, ph.volume, t.rectalTubeWorld->second), colon);
    EXPECT_LT(sampleWorld(ph.volume, 0.5 * (t.rectalTubeWorld->first + t.rectalTubeWorld->second)), -800.0);
    // Without the tube the colon is its own component.
    const Components p = airComponents(plain.volume);
    EXPECT_FALSE(
        p.border[std::size_t(labelAt(p, plain.volume, t.centerlineWorld[t.centerlineWorld.size() / 2]))]);
    const nlohmann::json j = nlohmann::json::parse(phantomTruthToJson(ph));
    ASSERT_TRUE(j.contains("rectal_tube"));
    EXPECT_EQ(j["rectal_tube"]["air_voxels"].get<std::uint64_t>(), t.rectalTubeAirVoxels);
    EXPECT_FALSE(nlohmann::json::parse(phantomTruthToJson(plain)).contains("rectal_tube"));
}

TEST(Phantom, TaggedFluidPoolsInDependentLumen)
{
    PhantomOptions o = clean(128, 6);
    o.taggedFluid = true;
    const Phantom ph = makePhantom(o);
    const PhantomTruth& t = ph.truth;
    ASSERT_FALSE(t.fluidIntervalsMm.empty());
    EXPECT_GT(t.fluidVoxels, 0u);
    int wet = 0;
    for (const auto& p : t.centerlineWorld) wet += sampleWorld(ph.volume, p) > 200.0;
    EXPECT_GT(wet, 5);
    for (const auto& pool : t.fluidIntervalsMm) {
        std::size_t i = 0;
        while (t.arcLengthMm[i] < 0.5 * (pool.first + pool.second)) ++i;
        const openvdb::Vec3d c = t.centerlineWorld[i];
        const double r = t.radiusMm[i];
        EXPECT_GT(sampleWorld(ph.volume, c - openvdb::Vec3d(0, 0.6 * r, 0)), 300.0) << "no fluid below";
        EXPECT_LT(sampleWorld(ph.volume, c + openvdb::Vec3d(0, 0.6 * r, 0)), -800.0) << "no air above";
    }
    // no fluid without the option
    const Phantom dry = makePhantom(clean(64, 6));
    EXPECT_EQ(dry.truth.fluidVoxels, 0u);
    EXPECT_TRUE(dry.truth.fluidIntervalsMm.empty());
}

TEST(Phantom, DimsAndSpacingHonoured)
{
    PhantomOptions o = opts(64);
    o.dims = openvdb::Coord(64, 80, 96);
    const Phantom a = makePhantom(o);
    EXPECT_EQ(a.volume.dims, o.dims);
    EXPECT_EQ(a.volume.hu.size(), std::size_t(64) * 80 * 96);
    EXPECT_NO_THROW(validateVolume(a.volume, "phantom"));
    const openvdb::Vec3d sp = a.volume.spacing();
    EXPECT_NEAR(sp.x(), 380.0 / 64, 1e-9);
    EXPECT_NEAR(sp.y(), 380.0 / 80, 1e-9);
    EXPECT_NEAR(sp.z(), 380.0 / 96, 1e-9);
    // x, y centred on 0, z from 0 up
    const openvdb::Vec3d lo = a.volume.indexToWorldPoint({0, 0, 0});
    const openvdb::Vec3d hi = a.volume.indexToWorldPoint({63, 79, 95});
    EXPECT_NEAR(lo.x() + hi.x(), 0.0, 1e-9);
    EXPECT_NEAR(lo.y() + hi.y(), 0.0, 1e-9);
    EXPECT_NEAR(lo.z() - 0.5 * sp.z(), 0.0, 1e-9);
    EXPECT_EQ(a.volume.source, "phantom");

    o.dims = openvdb::Coord(100, 90, 80);
    o.spacingMm = openvdb::Vec3d(2.5, 3.0, 3.5);
    const Phantom b = makePhantom(o);
    EXPECT_NEAR((b.volume.spacing() - o.spacingMm).length(), 0.0, 1e-9);
    EXPECT_NEAR(b.truth.anatomyScale, 100 * 2.5 / 380.0, 1e-9); // smallest extent
    for (const auto& p : b.truth.centerlineWorld) {
        const openvdb::Vec3d x = worldToIndex(b.volume, p);
        for (int ax = 0; ax < 3; ++ax) {
            ASSERT_GT(x[ax], 2.0);
            ASSERT_LT(x[ax], o.dims[ax] - 3.0);
        }
    }
}

TEST(Phantom, InvalidOptionsThrow)
{
    auto bad = [](auto edit) {
        PhantomOptions o = opts(32);
        edit(o);
        return o;
    };
    EXPECT_THROW(makePhantom(bad([](PhantomOptions& o) { o.dims = openvdb::Coord(15, 64, 64); })),
                 InputError);
    EXPECT_THROW(makePhantom(bad([](PhantomOptions& o) { o.dims = openvdb::Coord(64, 64, -1); })),
                 InputError);
    EXPECT_THROW(makePhantom(bad([](PhantomOptions& o) { o.dims = openvdb::Coord(2048, 2048, 1024); })),
                 InputError);
    EXPECT_THROW(makePhantom(bad([](PhantomOptions& o) { o.spacingMm = {1.0, -1.0, 1.0}; })), InputError);
    EXPECT_THROW(makePhantom(bad([](PhantomOptions& o) {
                     o.spacingMm = {std::nan(""), 1.0, 1.0};
                 })),
                 InputError);
    EXPECT_THROW(makePhantom(bad([](PhantomOptions& o) {
                     o.spacingMm = {1.0, std::numeric_limits<double>::infinity(), 1.0};
                 })),
                 InputError);
    EXPECT_THROW(makePhantom(bad([](PhantomOptions& o) { o.noiseSigmaHU = -1.0; })), InputError);
    EXPECT_THROW(makePhantom(bad([](PhantomOptions& o) { o.blurSigmaVoxels = std::nan(""); })), InputError);
    try {
        makePhantom(bad([](PhantomOptions& o) { o.dims = openvdb::Coord(8, 8, 8); }));
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("phantom"), std::string::npos);
    }
}

TEST(Phantom, NoiseHasTheRequestedSigma)
{
    PhantomOptions a = clean(64, 9), b = opts(64, 9);
    b.noiseSigmaHU = 20.0;
    const Phantom pa = makePhantom(a), pb = makePhantom(b);
    double sum = 0.0, sum2 = 0.0;
    for (std::size_t i = 0; i < pa.volume.hu.size(); ++i) {
        const double d = double(pb.volume.hu[i]) - double(pa.volume.hu[i]);
        sum += d;
        sum2 += d * d;
    }
    const double n = double(pa.volume.hu.size());
    EXPECT_NEAR(sum / n, 0.0, 0.2);
    EXPECT_NEAR(std::sqrt(sum2 / n), 20.0, 0.2);
}

TEST(Phantom, Interruptible)
{
    struct Stop : Interrupter
    {
        bool wasInterrupted(int = -1) override { return true; }
    } stop;
    PhantomOptions o = opts(64);
    o.interrupter = &stop;
    EXPECT_THROW(makePhantom(o), InterruptedError);
}

TEST(Phantom, TruthJson)
{
    PhantomOptions o = opts(48, 11);
    o.collapsedSegment = true;
    const Phantom ph = makePhantom(o);
    const nlohmann::json j = nlohmann::json::parse(phantomTruthToJson(ph));
    EXPECT_EQ(j.at("dims"), nlohmann::json({48, 48, 48}));
    EXPECT_NEAR(j.at("spacing_mm")[0].get<double>(), 380.0 / 48, 1e-9);
    EXPECT_EQ(j.at("seed").get<std::uint32_t>(), 11u);
    const std::size_t n = ph.truth.centerlineWorld.size();
    ASSERT_EQ(j.at("centerline_world_mm").size(), n);
    EXPECT_EQ(j.at("centerline_world_mm")[0].size(), 3u);
    EXPECT_NEAR(j.at("centerline_world_mm")[5][2].get<double>(), ph.truth.centerlineWorld[5].z(), 1e-3);
    EXPECT_EQ(j.at("radius_mm").size(), n);
    EXPECT_EQ(j.at("arc_length_mm").size(), n);
    EXPECT_EQ(j.at("polyps").size(), ph.truth.polyps.size());
    EXPECT_TRUE(j.at("polyps")[0].contains("center_world_mm"));
    EXPECT_TRUE(j.at("polyps")[0].contains("radius_mm"));
    EXPECT_TRUE(j.at("polyps")[0].contains("arc_length_mm"));
    EXPECT_EQ(j.at("open_intervals_mm").size(), 2u);
    EXPECT_EQ(j.at("segments").size(), 6u);
    EXPECT_EQ(j.at("hu").at("lumen_air").get<double>(), -1000.0);
    EXPECT_EQ(j.at("total_voxels").get<std::uint64_t>(), ph.volume.voxelCount());
    EXPECT_LT(j.at("centerline_inside_fraction").get<double>(), 1.0);
}
