// Slab set queries and their storage in the asset (format: docs/slabs.md, "Format").
//
// The tables are small (a few hundred bytes per slab), so they go into the file's metadata rather
// than side grids: one string per axis holding zlib-compressed little-endian int32 tables,
// base64-encoded so that every reader of OpenVDB string metadata (pyopenvdb included) sees text.
#include <vdbslab/asset/Asset.h>
#include <vdbslab/slab/SlabSet.h>

#include <nlohmann/json.hpp>
#include <zlib.h>

#include <algorithm>
#include <cstring>

namespace vdbslab {

std::int64_t SlabSet::slabAt(const openvdb::Coord& ijk) const
{
    const std::int64_t l = std::int64_t(layerOf(ijk[axis])) - firstLayer;
    if (l < 0 || l >= layerCount()) return -1;
    const std::int32_t u = ijk[slabAxisU(axis)], v = ijk[slabAxisV(axis)];
    for (std::uint32_t s = layerBegin[std::size_t(l)]; s < layerBegin[std::size_t(l) + 1]; ++s)
        if (regionContains(s, u, v)) return s;
    return -1;
}

bool SlabSet::regionContains(std::uint32_t s, std::int32_t u, std::int32_t v) const
{
    const Slab& slab = slabs[s];
    const int au = slabAxisU(axis), av = slabAxisV(axis);
    if (u < slab.box.min()[au] || u > slab.box.max()[au] || v < slab.box.min()[av] || v > slab.box.max()[av])
        return false;
    const SlabRun* b = runs.data() + slab.firstRun;
    const SlabRun* e = b + slab.runCount;
    // First run of row v with u1 >= u (runs sorted by v, then u0; runs of a row are disjoint).
    const SlabRun* it = std::lower_bound(b, e, SlabRun{v, 0, u}, [](const SlabRun& a, const SlabRun& key) {
        return a.v != key.v ? a.v < key.v : a.u1 < key.u1;
    });
    return it != e && it->v == v && it->u0 <= u;
}

std::uint64_t SlabSet::boxVoxels() const
{
    std::uint64_t n = 0;
    for (const Slab& s : slabs) n += s.box.volume();
    return n;
}

std::size_t SlabSet::memoryBytes() const
{
    return sizeof(*this) + slabs.capacity() * sizeof(Slab) + layerBegin.capacity() * 4 +
           runs.capacity() * sizeof(SlabRun) + portals.capacity() * sizeof(Portal) +
           (upBegin.capacity() + upPortals.capacity() + downBegin.capacity() + downPortals.capacity()) * 4;
}

void SlabSet::buildGraph()
{
    const std::size_t n = slabs.size();
    upBegin.assign(n + 1, 0);
    downBegin.assign(n + 1, 0);
    for (const Portal& p : portals) ++upBegin[p.lower + 1], ++downBegin[p.upper + 1];
    for (std::size_t i = 0; i < n; ++i) upBegin[i + 1] += upBegin[i], downBegin[i + 1] += downBegin[i];
    upPortals.assign(portals.size(), 0);
    downPortals.assign(portals.size(), 0);
    std::vector<std::uint32_t> fu(upBegin.begin(), upBegin.end() - 1),
        fd(downBegin.begin(), downBegin.end() - 1);
    for (std::uint32_t i = 0; i < portals.size(); ++i) {
        upPortals[fu[portals[i].lower]++] = i;
        downPortals[fd[portals[i].upper]++] = i;
    }
}

std::size_t SlabSets::memoryBytes() const
{
    std::size_t n = sizeof(*this);
    for (const SlabSet& s : sets) n += s.memoryBytes() - sizeof(SlabSet);
    return n;
}

namespace {

constexpr std::uint32_t kMagic = 0x424c5356; // "VSLB" little-endian
constexpr std::int32_t kBlobVersion = 1;

const char* kB64 = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

std::string base64(const std::string& in)
{
    std::string out;
    out.reserve((in.size() + 2) / 3 * 4);
    for (std::size_t i = 0; i < in.size(); i += 3) {
        std::uint32_t n = std::uint32_t(std::uint8_t(in[i])) << 16;
        if (i + 1 < in.size()) n |= std::uint32_t(std::uint8_t(in[i + 1])) << 8;
        if (i + 2 < in.size()) n |= std::uint32_t(std::uint8_t(in[i + 2]));
        out += kB64[(n >> 18) & 63];
        out += kB64[(n >> 12) & 63];
        out += i + 1 < in.size() ? kB64[(n >> 6) & 63] : '=';
        out += i + 2 < in.size() ? kB64[n & 63] : '=';
    }
    return out;
}

std::string unbase64(const std::string& in)
{
    if (in.size() % 4) throw Error("slab tables: bad base64 length");
    std::string out;
    std::uint32_t n = 0;
    int bits = 0;
    for (char c : in) {
        if (c == '=') break;
        const char* p = std::strchr(kB64, c);
        if (!p || !c) throw Error("slab tables: bad base64 character");
        n = (n << 6) | std::uint32_t(p - kB64);
        bits += 6;
        if (bits >= 8) {
            bits -= 8;
            out += char((n >> bits) & 0xFF);
        }
    }
    return out;
}

struct Writer
{
    std::string bytes;
    void i32(std::int64_t v)
    {
        const std::uint32_t u = std::uint32_t(std::int32_t(v));
        for (int k = 0; k < 4; ++k) bytes += char((u >> (8 * k)) & 0xFF);
    }
};

struct Reader
{
    const std::string& bytes;
    std::size_t pos = 0;
    std::int32_t i32()
    {
        if (pos + 4 > bytes.size()) throw Error("slab tables: truncated");
        std::uint32_t u = 0;
        for (int k = 0; k < 4; ++k) u |= std::uint32_t(std::uint8_t(bytes[pos + std::size_t(k)])) << (8 * k);
        pos += 4;
        return std::int32_t(u);
    }
    std::uint32_t count(std::size_t elemBytes)
    {
        const std::int32_t n = i32();
        if (n < 0 || std::size_t(n) * elemBytes > bytes.size() - pos) throw Error("slab tables: bad count");
        return std::uint32_t(n);
    }
};

} // namespace

std::string encodeSlabSet(const SlabSet& set)
{
    Writer w;
    w.i32(std::int32_t(kMagic));
    w.i32(kBlobVersion);
    w.i32(set.axis);
    w.i32(set.thickness);
    w.i32(set.firstLayer);
    w.i32(set.layerCount());
    for (std::size_t l = 0; l + 1 < set.layerBegin.size(); ++l)
        w.i32(set.layerBegin[l + 1] - set.layerBegin[l]);
    w.i32(std::int64_t(set.slabs.size()));
    for (const Slab& s : set.slabs) {
        for (int k = 0; k < 3; ++k) w.i32(s.box.min()[k]);
        for (int k = 0; k < 3; ++k) w.i32(s.box.max()[k]);
        w.i32(s.runCount);
        w.i32(std::int64_t(s.voxels & 0xFFFFFFFFu));
        w.i32(std::int64_t(s.voxels >> 32));
    }
    w.i32(std::int64_t(set.runs.size()));
    for (const SlabRun& r : set.runs) w.i32(r.v), w.i32(r.u0), w.i32(r.u1);
    w.i32(std::int64_t(set.portals.size()));
    for (const Portal& p : set.portals)
        w.i32(p.lower), w.i32(p.upper), w.i32(p.plane), w.i32(p.u0), w.i32(p.v0), w.i32(p.u1), w.i32(p.v1),
            w.i32(p.columns);
    w.i32(std::int64_t(set.buildSeconds * 1e6));

    uLongf zlen = compressBound(uLong(w.bytes.size()));
    std::string z(std::size_t(zlen) + 4, '\0');
    const std::uint32_t raw = std::uint32_t(w.bytes.size());
    for (int k = 0; k < 4; ++k) z[std::size_t(k)] = char((raw >> (8 * k)) & 0xFF);
    if (compress2(reinterpret_cast<Bytef*>(&z[4]), &zlen, reinterpret_cast<const Bytef*>(w.bytes.data()),
                  uLong(w.bytes.size()), 6) != Z_OK)
        throw Error("slab tables: compression failed");
    z.resize(std::size_t(zlen) + 4);
    return base64(z);
}

SlabSet decodeSlabSet(const std::string& text)
{
    const std::string z = unbase64(text);
    if (z.size() < 4) throw Error("slab tables: truncated");
    std::uint32_t raw = 0;
    for (int k = 0; k < 4; ++k) raw |= std::uint32_t(std::uint8_t(z[std::size_t(k)])) << (8 * k);
    if (raw > (1u << 30)) throw Error("slab tables: implausible size");
    std::string bytes(raw, '\0');
    uLongf len = raw;
    if (uncompress(reinterpret_cast<Bytef*>(bytes.data()), &len, reinterpret_cast<const Bytef*>(z.data() + 4),
                   uLong(z.size() - 4)) != Z_OK ||
        len != raw)
        throw Error("slab tables: corrupt compressed data");
    Reader r{bytes};
    if (std::uint32_t(r.i32()) != kMagic) throw Error("slab tables: bad magic");
    if (r.i32() != kBlobVersion) throw Error("slab tables: unsupported version");
    SlabSet set;
    set.axis = r.i32();
    set.thickness = r.i32();
    set.firstLayer = r.i32();
    if (set.axis < 0 || set.axis > 2 || set.thickness < 1) throw Error("slab tables: bad header");
    const std::uint32_t nLayers = r.count(4);
    set.layerBegin.assign(nLayers + 1, 0);
    for (std::uint32_t l = 0; l < nLayers; ++l) {
        const std::int32_t n = r.i32();
        if (n < 0) throw Error("slab tables: bad layer");
        set.layerBegin[l + 1] = set.layerBegin[l] + std::uint32_t(n);
    }
    const std::uint32_t nSlabs = r.count(36);
    if (nSlabs != set.layerBegin.back()) throw Error("slab tables: layer/slab mismatch");
    set.slabs.resize(nSlabs);
    std::uint64_t runTotal = 0;
    for (std::uint32_t l = 0; l < nLayers; ++l)
        for (std::uint32_t i = set.layerBegin[l]; i < set.layerBegin[l + 1]; ++i) {
            Slab& s = set.slabs[i];
            openvdb::Coord lo, hi;
            for (int k = 0; k < 3; ++k) lo[k] = r.i32();
            for (int k = 0; k < 3; ++k) hi[k] = r.i32();
            s.box = openvdb::CoordBBox(lo, hi);
            s.layer = set.firstLayer + std::int32_t(l);
            s.firstRun = std::uint32_t(runTotal);
            s.runCount = std::uint32_t(r.i32());
            s.voxels = std::uint32_t(r.i32());
            s.voxels |= std::uint64_t(std::uint32_t(r.i32())) << 32;
            runTotal += s.runCount;
            if (s.box.empty() || set.layerOf(lo[set.axis]) != s.layer || set.layerOf(hi[set.axis]) != s.layer)
                throw Error("slab tables: bad slab box");
        }
    const std::uint32_t nRuns = r.count(12);
    if (nRuns != runTotal) throw Error("slab tables: run count mismatch");
    set.runs.resize(nRuns);
    for (SlabRun& run : set.runs) run.v = r.i32(), run.u0 = r.i32(), run.u1 = r.i32();
    const std::uint32_t nPortals = r.count(32);
    set.portals.resize(nPortals);
    for (Portal& p : set.portals) {
        p.lower = std::uint32_t(r.i32()), p.upper = std::uint32_t(r.i32()), p.plane = r.i32();
        p.u0 = r.i32(), p.v0 = r.i32(), p.u1 = r.i32(), p.v1 = r.i32(), p.columns = std::uint32_t(r.i32());
        if (p.lower >= nSlabs || p.upper >= nSlabs ||
            set.slabs[p.upper].layer != set.slabs[p.lower].layer + 1 ||
            p.plane != set.slabs[p.upper].layer * set.thickness || p.u0 > p.u1 || p.v0 > p.v1)
            throw Error("slab tables: bad portal");
    }
    set.buildSeconds = r.i32() * 1e-6;
    set.buildGraph();
    return set;
}

void storeSlabSets(Asset& asset, const SlabSets& sets)
{
    static const char* names[3] = {"x", "y", "z"};
    nlohmann::json j;
    j["thickness"] = sets.thickness;
    j["lumen_voxels"] = sets.lumenVoxels;
    const auto& b = sets.lumenBBox;
    j["lumen_bbox"] = {b.min().x(), b.min().y(), b.min().z(), b.max().x(), b.max().y(), b.max().z()};
    j["build_seconds"] = sets.buildSeconds;
    for (int a = 0; a < 3; ++a) {
        const SlabSet& s = sets[a];
        j["axes"][names[a]] = {
            {"slabs", s.slabs.size()}, {"portals", s.portals.size()}, {"runs", s.runs.size()}};
        asset.extraMetadata.removeMeta(std::string(kSlabsKeyPrefix) + names[a]);
        asset.extraMetadata.insertMeta(std::string(kSlabsKeyPrefix) + names[a],
                                       openvdb::StringMetadata(encodeSlabSet(s)));
    }
    asset.extraMetadata.removeMeta(kSlabsSummaryKey);
    asset.extraMetadata.insertMeta(kSlabsSummaryKey, openvdb::StringMetadata(j.dump()));
}

std::optional<SlabSets> loadSlabSets(const Asset& asset)
{
    static const char* names[3] = {"x", "y", "z"};
    const auto summary = asset.extraMetadata.getMetadata<openvdb::StringMetadata>(kSlabsSummaryKey);
    if (!summary) return std::nullopt;
    SlabSets out;
    try {
        const nlohmann::json j = nlohmann::json::parse(summary->value());
        out.thickness = j.at("thickness").get<int>();
        out.lumenVoxels = j.at("lumen_voxels").get<std::uint64_t>();
        const auto bb = j.at("lumen_bbox").get<std::vector<int>>();
        if (bb.size() != 6) throw Error("slab tables: bad bbox");
        out.lumenBBox = openvdb::CoordBBox(bb[0], bb[1], bb[2], bb[3], bb[4], bb[5]);
        out.buildSeconds = j.value("build_seconds", 0.0);
        for (int a = 0; a < 3; ++a) {
            const auto m = asset.extraMetadata.getMetadata<openvdb::StringMetadata>(
                std::string(kSlabsKeyPrefix) + names[a]);
            if (!m) throw Error(std::string("slab tables: missing ") + kSlabsKeyPrefix + names[a]);
            out.sets[std::size_t(a)] = decodeSlabSet(m->value());
            if (out.sets[std::size_t(a)].axis != a || out.sets[std::size_t(a)].thickness != out.thickness)
                throw Error("slab tables: axis or thickness mismatch");
        }
    } catch (const InputError&) {
        throw;
    } catch (const std::exception& e) {
        throw InputError(asset.source.empty() ? "asset" : asset.source, e.what());
    }
    // Stale tables (the lumen changed since): the caller rebuilds.
    if (asset.lumen && (asset.lumen->activeVoxelCount() != out.lumenVoxels ||
                        (out.lumenVoxels > 0 && asset.lumen->evalActiveVoxelBoundingBox() != out.lumenBBox)))
        return std::nullopt;
    return out;
}

SlabSets slabSetsOf(const Asset& asset, int thickness, Interrupter* interrupter)
{
    if (!asset.lumen) throw Error("slab sets: the asset has no lumen grid");
    if (std::optional<SlabSets> stored = loadSlabSets(asset);
        stored && (thickness == 0 || stored->thickness == thickness))
        return std::move(*stored);
    SlabOptions o;
    o.thickness = thickness; // 0: the lumen's default
    o.interrupter = interrupter;
    return buildSlabSets(*asset.lumen, o);
}

} // namespace vdbslab
