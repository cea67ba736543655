// Slab creation (Li, Kaufman, Kreeger 2001, section 4): per layer, OR-compress the lumen to a 2D
// bitmap, 2D region grow, bounding rectangle per region extruded to a box; then portals between
// adjacent layers (section 3). Linear in lumen voxels plus the layers' bitmap areas.
//
// The compression reads the lumen's active topology directly: each leaf's 8x8x8 value mask is cut
// into its w slices (64-bit column masks), each active tile fills a rectangle. Per pixel we keep
// the min/max w and the voxel count, which give the boxes' tight w extent, the portals' crossing
// columns (w at the layer's first / last slice) and the per-slab voxel counts.
#include <vdbslab/slab/SlabSet.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>

namespace vdbslab {

namespace {

using Leaf = openvdb::BoolTree::LeafNodeType;

struct Source
{
    std::vector<const Leaf*> leaves;
    std::vector<openvdb::CoordBBox> tiles; // active tiles above leaf level
    openvdb::CoordBBox bbox;
};

Source collect(const openvdb::BoolGrid& lumen)
{
    Source src;
    lumen.tree().getNodes(src.leaves);
    // Only values above leaf level (tiles); leaf voxels are read from the masks.
    auto it = lumen.tree().cbeginValueOn();
    it.setMaxDepth(openvdb::BoolTree::ValueOnCIter::LEAF_DEPTH - 1);
    for (; it; ++it) {
        openvdb::CoordBBox b;
        it.getBoundingBox(b);
        src.tiles.push_back(b);
    }
    src.bbox = lumen.evalActiveVoxelBoundingBox();
    return src;
}

// The w slice `lw` (0..7) of a leaf mask as a 64-bit column mask; bit b is pixel
// (b & 7, b >> 3) for axes 1 and 2 and (b >> 3, b & 7) for axis 0 (see pixelOf).
inline std::uint64_t sliceMask(const Leaf::NodeMaskType& m, int axis, int lw)
{
    if (axis == 0) return m.getWord<std::uint64_t>(openvdb::Index(lw)); // bits y*8+z
    std::uint64_t out = 0;
    for (int x = 0; x < 8; ++x) {
        const std::uint64_t word = m.getWord<std::uint64_t>(openvdb::Index(x));
        if (axis == 1)
            out |= ((word >> (8 * lw)) & 0xFFu) << (8 * x); // bits x*8+z: (u=z, v=x)
        else
            out |= ((word >> lw) & 0x0101010101010101ull) << x; // bits y*8+x: (u=x, v=y)
    }
    return out;
}

inline void pixelOf(int axis, int b, int& lu, int& lv)
{
    if (axis == 0)
        lu = b >> 3, lv = b & 7;
    else
        lu = b & 7, lv = b >> 3;
}

struct CrossPixel
{
    std::int32_t v, u;
    std::uint32_t region; // local to the layer
};

struct LayerResult
{
    std::vector<Slab> slabs; // firstRun relative to `runs`
    std::vector<SlabRun> runs;
    std::vector<CrossPixel> first; // columns with lumen in the first slice, (v, u) order
    std::vector<CrossPixel> last;  // ... in the last slice
};

std::uint32_t findRoot(std::vector<std::uint32_t>& parent, std::uint32_t i)
{
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
}

LayerResult buildLayer(const Source& src, const std::vector<std::uint32_t>& leafIds,
                       const std::vector<std::uint32_t>& tileIds, int axis, std::int32_t layer, int d)
{
    const int au = slabAxisU(axis), av = slabAxisV(axis);
    const std::int32_t w0 = layer * d, w1 = std::int32_t(std::int64_t(layer) * d + d - 1);
    // The layer's 2D footprint.
    openvdb::CoordBBox fp;
    for (std::uint32_t i : leafIds) fp.expand(src.leaves[i]->getNodeBoundingBox());
    for (std::uint32_t i : tileIds) fp.expand(src.tiles[i]);
    fp.intersect(src.bbox);
    LayerResult res;
    if (fp.empty()) return res;
    const std::int32_t ou = fp.min()[au], ov = fp.min()[av];
    const std::int64_t nu = fp.max()[au] - ou + 1, nv = fp.max()[av] - ov + 1;
    std::vector<std::int32_t> minW(std::size_t(nu * nv), std::numeric_limits<std::int32_t>::max());
    std::vector<std::int32_t> maxW(std::size_t(nu * nv), std::numeric_limits<std::int32_t>::min());
    std::vector<std::uint32_t> count(std::size_t(nu * nv), 0);

    for (std::uint32_t i : leafIds) {
        const Leaf& leaf = *src.leaves[i];
        const openvdb::Coord o = leaf.origin();
        const int lw0 = std::max(w0, o[axis]) - o[axis], lw1 = std::min(w1, o[axis] + 7) - o[axis];
        for (int lw = lw0; lw <= lw1; ++lw) {
            std::uint64_t bits = sliceMask(leaf.getValueMask(), axis, lw);
            const std::int32_t w = o[axis] + lw;
            while (bits) {
                const int b = __builtin_ctzll(bits);
                bits &= bits - 1;
                int lu, lv;
                pixelOf(axis, b, lu, lv);
                const std::size_t p = std::size_t((o[av] + lv - ov) * nu + (o[au] + lu - ou));
                minW[p] = std::min(minW[p], w);
                maxW[p] = std::max(maxW[p], w);
                ++count[p];
            }
        }
    }
    for (std::uint32_t i : tileIds) {
        openvdb::CoordBBox t = src.tiles[i];
        t.intersect(fp);
        const std::int32_t tw0 = std::max(w0, t.min()[axis]), tw1 = std::min(w1, t.max()[axis]);
        if (t.empty() || tw0 > tw1) continue;
        for (std::int32_t v = t.min()[av]; v <= t.max()[av]; ++v)
            for (std::int32_t u = t.min()[au]; u <= t.max()[au]; ++u) {
                const std::size_t p = std::size_t((v - ov) * nu + (u - ou));
                minW[p] = std::min(minW[p], tw0);
                maxW[p] = std::max(maxW[p], tw1);
                count[p] += std::uint32_t(tw1 - tw0 + 1);
            }
    }

    // Runs per row, then union-find over runs overlapping in the previous row (4-connectivity:
    // a 6-connected lumen component inside the layer projects to a 4-connected pixel set).
    std::vector<SlabRun> runs;
    std::vector<std::uint32_t> rowBegin(std::size_t(nv) + 1, 0);
    for (std::int64_t y = 0; y < nv; ++y) {
        rowBegin[std::size_t(y)] = std::uint32_t(runs.size());
        const std::int32_t* row = minW.data() + y * nu;
        for (std::int64_t x = 0; x < nu;) {
            if (row[x] == std::numeric_limits<std::int32_t>::max()) {
                ++x;
                continue;
            }
            std::int64_t e = x;
            while (e + 1 < nu && row[e + 1] != std::numeric_limits<std::int32_t>::max()) ++e;
            runs.push_back({std::int32_t(ov + y), std::int32_t(ou + x), std::int32_t(ou + e)});
            x = e + 1;
        }
    }
    rowBegin[std::size_t(nv)] = std::uint32_t(runs.size());
    std::vector<std::uint32_t> parent(runs.size());
    std::iota(parent.begin(), parent.end(), 0u);
    for (std::int64_t y = 1; y < nv; ++y) {
        std::uint32_t a = rowBegin[std::size_t(y - 1)], aEnd = rowBegin[std::size_t(y)];
        std::uint32_t b = aEnd, bEnd = rowBegin[std::size_t(y + 1)];
        while (a < aEnd && b < bEnd) {
            if (runs[a].u0 <= runs[b].u1 && runs[b].u0 <= runs[a].u1) {
                const std::uint32_t ra = findRoot(parent, a), rb = findRoot(parent, b);
                if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb); // root = first run
            }
            if (runs[a].u1 < runs[b].u1)
                ++a;
            else
                ++b;
        }
    }
    // Regions numbered by their first run in (v, u) scan order: deterministic.
    std::vector<std::uint32_t> regionOfRun(runs.size());
    std::vector<std::uint32_t> regionOfRoot(runs.size(), std::numeric_limits<std::uint32_t>::max());
    std::uint32_t regions = 0;
    for (std::uint32_t r = 0; r < runs.size(); ++r) {
        const std::uint32_t root = findRoot(parent, r);
        if (regionOfRoot[root] == std::numeric_limits<std::uint32_t>::max()) regionOfRoot[root] = regions++;
        regionOfRun[r] = regionOfRoot[root];
    }
    res.slabs.resize(regions);
    std::vector<std::uint32_t> runsPerRegion(regions, 0);
    for (std::uint32_t g : regionOfRun) ++runsPerRegion[g];
    std::uint32_t acc = 0;
    for (std::uint32_t g = 0; g < regions; ++g) {
        Slab& s = res.slabs[g];
        s.layer = layer;
        s.firstRun = acc;
        s.runCount = 0;
        s.box = openvdb::CoordBBox(); // empty
        acc += runsPerRegion[g];
    }
    res.runs.resize(runs.size());
    for (std::uint32_t r = 0; r < runs.size(); ++r) {
        Slab& s = res.slabs[regionOfRun[r]];
        const SlabRun& run = runs[r];
        res.runs[s.firstRun + s.runCount++] = run;
        openvdb::Coord lo, hi;
        lo[au] = run.u0, hi[au] = run.u1, lo[av] = hi[av] = run.v;
        lo[axis] = std::numeric_limits<std::int32_t>::max();
        hi[axis] = std::numeric_limits<std::int32_t>::min();
        const std::size_t rowOff = std::size_t((run.v - ov) * nu);
        for (std::int32_t u = run.u0; u <= run.u1; ++u) {
            const std::size_t p = rowOff + std::size_t(u - ou);
            lo[axis] = std::min(lo[axis], minW[p]);
            hi[axis] = std::max(hi[axis], maxW[p]);
            s.voxels += count[p];
            if (minW[p] == w0) res.first.push_back({run.v, u, regionOfRun[r]});
            if (maxW[p] == w1) res.last.push_back({run.v, u, regionOfRun[r]});
        }
        s.box.expand(openvdb::CoordBBox(lo, hi));
    }
    return res;
}

template <typename Body> void forRange(std::size_t n, bool threaded, const Body& body)
{
    if (threaded && n > 1)
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                              for (std::size_t i = r.begin(); i != r.end(); ++i) body(i);
                          });
    else
        for (std::size_t i = 0; i < n; ++i) body(i);
}

SlabSet buildFromSource(const Source& src, int axis, const SlabOptions& options)
{
    const auto start = std::chrono::steady_clock::now();
    const int d = options.thickness;
    SlabSet set;
    set.axis = axis;
    set.thickness = d;
    if (src.bbox.empty()) {
        set.buildGraph();
        return set;
    }
    set.firstLayer = floorDiv(src.bbox.min()[axis], d);
    const std::int32_t lastLayer = floorDiv(src.bbox.max()[axis], d);
    const std::size_t nLayers = std::size_t(lastLayer - set.firstLayer + 1);

    // Bucket leaves and tiles by the layers they touch (in tree order: deterministic).
    std::vector<std::vector<std::uint32_t>> leafIds(nLayers), tileIds(nLayers);
    auto bucket = [&](const openvdb::CoordBBox& b, std::uint32_t id, auto& buckets) {
        const std::int32_t l0 = std::max(floorDiv(b.min()[axis], d), set.firstLayer);
        const std::int32_t l1 = std::min(floorDiv(b.max()[axis], d), lastLayer);
        for (std::int32_t l = l0; l <= l1; ++l) buckets[std::size_t(l - set.firstLayer)].push_back(id);
    };
    for (std::uint32_t i = 0; i < src.leaves.size(); ++i)
        bucket(src.leaves[i]->getNodeBoundingBox(), i, leafIds);
    for (std::uint32_t i = 0; i < src.tiles.size(); ++i) bucket(src.tiles[i], i, tileIds);

    // Layers are independent; the interrupter is only asked between chunks, on this thread.
    std::vector<LayerResult> layers(nLayers);
    const std::size_t chunk = 64;
    for (std::size_t c = 0; c < nLayers; c += chunk) {
        checkInterrupt(options.interrupter, int(100 * c / nLayers));
        const std::size_t n = std::min(chunk, nLayers - c);
        forRange(n, options.threaded, [&](std::size_t i) {
            const std::size_t l = c + i;
            layers[l] = buildLayer(src, leafIds[l], tileIds[l], axis, set.firstLayer + std::int32_t(l), d);
        });
    }

    // Concatenate: global slab ids in layer order.
    set.layerBegin.assign(nLayers + 1, 0);
    for (std::size_t l = 0; l < nLayers; ++l)
        set.layerBegin[l + 1] = set.layerBegin[l] + std::uint32_t(layers[l].slabs.size());
    set.slabs.reserve(set.layerBegin.back());
    for (std::size_t l = 0; l < nLayers; ++l) {
        const std::uint32_t runBase = std::uint32_t(set.runs.size());
        for (Slab s : layers[l].slabs) {
            s.firstRun += runBase;
            set.slabs.push_back(s);
        }
        set.runs.insert(set.runs.end(), layers[l].runs.begin(), layers[l].runs.end());
    }

    // Portals per plane: merge the last-slice columns of layer l with the first-slice columns of
    // layer l + 1 (both in (v, u) order); each matching column is one crossing voxel pair.
    std::vector<std::vector<Portal>> planePortals(nLayers);
    forRange(nLayers > 0 ? nLayers - 1 : 0, options.threaded, [&](std::size_t l) {
        const auto& A = layers[l].last;
        const auto& B = layers[l + 1].first;
        std::map<std::pair<std::uint32_t, std::uint32_t>, Portal> found;
        std::size_t i = 0, j = 0;
        while (i < A.size() && j < B.size()) {
            if (A[i].v != B[j].v ? A[i].v < B[j].v : A[i].u < B[j].u)
                ++i;
            else if (A[i].v != B[j].v || A[i].u != B[j].u)
                ++j;
            else {
                const std::uint32_t lo = set.layerBegin[l] + A[i].region;
                const std::uint32_t up = set.layerBegin[l + 1] + B[j].region;
                auto [it, fresh] = found.try_emplace({lo, up});
                Portal& p = it->second;
                if (fresh) {
                    p.lower = lo, p.upper = up;
                    p.plane = (set.firstLayer + std::int32_t(l) + 1) * d;
                    p.u0 = p.u1 = A[i].u, p.v0 = p.v1 = A[i].v;
                }
                p.u0 = std::min(p.u0, A[i].u), p.u1 = std::max(p.u1, A[i].u);
                p.v0 = std::min(p.v0, A[i].v), p.v1 = std::max(p.v1, A[i].v);
                ++p.columns;
                ++i, ++j;
            }
        }
        for (auto& kv : found) planePortals[l].push_back(kv.second);
    });
    for (auto& pp : planePortals) set.portals.insert(set.portals.end(), pp.begin(), pp.end());
    set.buildGraph();
    set.buildSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return set;
}

/// The options with thickness 0 resolved to the lumen's default.
SlabOptions resolved(const openvdb::BoolGrid& lumen, SlabOptions options)
{
    if (options.thickness < 0) throw Error("slab thickness must be at least 1 voxel (0: the default)");
    if (options.thickness == 0) options.thickness = defaultSlabThickness(lumen);
    return options;
}

} // namespace

int slabThicknessForLength(double lengthMm, const openvdb::Vec3d& spacingMm)
{
    const double h = std::min({spacingMm[0], spacingMm[1], spacingMm[2]});
    if (!(h > 0.0) || !std::isfinite(spacingMm[0] + spacingMm[1] + spacingMm[2]))
        throw Error("slab thickness: voxel spacing must be finite and positive");
    if (!(lengthMm > 0.0) || !std::isfinite(lengthMm))
        throw Error("slab thickness: the length must be finite and positive");
    return int(std::clamp(std::round(lengthMm / h), 2.0, 64.0));
}

int defaultSlabThickness(const openvdb::Vec3d& spacingMm)
{
    return slabThicknessForLength(kDefaultSlabThicknessMm, spacingMm);
}

int defaultSlabThickness(const openvdb::GridBase& grid)
{
    return defaultSlabThickness(grid.voxelSize());
}

SlabSet buildSlabSet(const openvdb::BoolGrid& lumen, int axis, const SlabOptions& requested)
{
    const SlabOptions options = resolved(lumen, requested);
    if (axis < 0 || axis > 2) throw Error("slab axis must be 0, 1 or 2");
    const auto start = std::chrono::steady_clock::now();
    SlabSet set = buildFromSource(collect(lumen), axis, options);
    set.buildSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return set;
}

SlabSets buildSlabSets(const openvdb::BoolGrid& lumen, const SlabOptions& requested)
{
    const SlabOptions options = resolved(lumen, requested);
    const auto start = std::chrono::steady_clock::now();
    const Source src = collect(lumen);
    const double collectSeconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    SlabSets out;
    out.thickness = options.thickness;
    out.lumenBBox = src.bbox;
    out.lumenVoxels = lumen.activeVoxelCount();
    for (int a = 0; a < 3; ++a) {
        out.sets[std::size_t(a)] = buildFromSource(src, a, options);
        out.sets[std::size_t(a)].buildSeconds += collectSeconds / 3.0; // shared leaf collection
    }
    checkInterrupt(options.interrupter, 100);
    out.buildSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return out;
}

} // namespace vdbslab
