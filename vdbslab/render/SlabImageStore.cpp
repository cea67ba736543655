// vdbslab: the on-disk slab image database, the slab renderer's L3 cache (see SlabImageStore.h).
#include "render/SlabImageStore.h"

#include <vdbslab/util/AtomicFile.h>
#include <vdbslab/util/Error.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace vdbslab::render_detail {

namespace {

namespace fs = std::filesystem;

constexpr char kMagic[8] = {'v', 'd', 'b', 's', 'l', 'a', 'b', 'I'};
constexpr std::uint32_t kVersion = 1;
constexpr std::uint32_t kByteOrder = 0x01020304u; // native order; another machine's files are rejected

/// Streaming 64-bit hash: xxHash64's rounds (four lanes over long runs), splitmix64's finaliser. Written here
/// because no dependency offers a stable 64-bit hash (std::hash is neither specified nor stable
/// across builds); a collision would serve one wrong cached image, with probability ~2^-64.
class Hasher
{
public:
    void word(std::uint64_t w)
    {
        mH ^= rotl(w * kP2, 31) * kP1;
        mH = rotl(mH, 27) * kP1 + kP4;
        ++mWords;
    }
    void bytes(const void* data, std::size_t n)
    {
        Run run(*this, n);
        run.feed(data, n);
        run.finish();
    }
    /// After the stripes: 8-byte words, then the tail tagged by its length.
    void bytesShort(const unsigned char* p, std::size_t n)
    {
        for (; n >= 8; p += 8, n -= 8) {
            std::uint64_t w;
            std::memcpy(&w, p, 8);
            word(w);
        }
        std::uint64_t tail = n; // the length tags a short tail: "a" and "a\0" differ
        std::memcpy(&tail, p, n);
        word(tail ^ (std::uint64_t(n) << 56));
    }
    /// A run of `total` bytes hashed as it is handed over in pieces (feed them in order, then
    /// finish): the value depends only on the concatenation (bytes() is a run of one piece), so a
    /// file's header and pixels are hashed where they were read to.
    class Run
    {
    public:
        Run(Hasher& h, std::size_t total)
            : mHasher(h), mLong(total >= 32), mLane{h.mH + kP1 + kP2, h.mH + kP2, h.mH, h.mH - kP1}
        {
        }
        void feed(const void* data, std::size_t n)
        {
            if (n == 0) return; // data may then be null, which memcpy must not get
            const auto* p = static_cast<const unsigned char*>(data);
            if (mPending > 0) { // complete the stripe begun by the last piece
                const std::size_t k = std::min(n, std::size_t(32) - mPending);
                std::memcpy(mStripe + mPending, p, k);
                mPending += k, p += k, n -= k;
                if (mPending < 32) return;
                stripe(mStripe), mPending = 0;
            }
            for (; n >= 32; p += 32, n -= 32) stripe(p);
            std::memcpy(mStripe, p, n);
            mPending = n;
        }
        void finish()
        {
            if (mLong)
                mHasher.word(rotl(mLane[0], 1) + rotl(mLane[1], 7) + rotl(mLane[2], 12) + rotl(mLane[3], 18));
            const std::size_t n = mPending;
            mPending = 0;
            mHasher.bytesShort(mStripe, n);
        }

    private:
        void stripe(const unsigned char* p) // four independent lanes hide the multiply latency (xxHash64)
        {
            for (int i = 0; i < 4; ++i) {
                std::uint64_t w;
                std::memcpy(&w, p + 8 * i, 8);
                mLane[i] = rotl(mLane[i] + w * kP2, 31) * kP1;
            }
        }
        Hasher& mHasher;
        bool mLong;
        std::uint64_t mLane[4];
        unsigned char mStripe[32];
        std::size_t mPending = 0;
    };
    template <class T> void value(T v) { bytes(&v, sizeof(v)); } ///< arithmetic types only
    std::uint64_t digest() const
    {
        std::uint64_t z = mH ^ mWords;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }

private:
    static std::uint64_t rotl(std::uint64_t x, int r) { return (x << r) | (x >> (64 - r)); }
    static constexpr std::uint64_t kP1 = 0x9E3779B185EBCA87ull, kP2 = 0xC2B2AE3D27D4EB4Full,
                                   kP4 = 0x85EBCA77C2B2AE63ull;
    std::uint64_t mH = 0x27D4EB2F165667C5ull, mWords = 0;
};

/// True when `name` is 16 hex digits followed by `suffix` (a key or digest name); its value.
bool parseHexName(const std::string& name, const char* suffix, std::uint64_t& value)
{
    const std::size_t n = std::strlen(suffix);
    if (name.size() != 16 + n || name.compare(16, n, suffix) != 0) return false;
    value = 0;
    for (std::size_t i = 0; i < 16; ++i) {
        const char c = name[i];
        const int d = c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
        if (d < 0) return false; // hex16 writes lower case only
        value = value << 4 | std::uint64_t(d);
    }
    return true;
}

std::string hex16(std::uint64_t v)
{
    char s[17];
    std::snprintf(s, sizeof(s), "%016llx", static_cast<unsigned long long>(v));
    return s;
}

/// The projection's fields in file order (ints, then doubles).
void putProjection(std::string& out, const SlabProjection& p)
{
    auto put = [&out](const auto& v) { out.append(reinterpret_cast<const char*>(&v), sizeof(v)); };
    for (std::int32_t i : {p.axis, p.u, p.v, p.sigma, p.width, p.height}) put(i);
    for (double d : {p.wFront, p.thickness, p.qu, p.qv, p.u0, p.v0, p.h, p.clip.min()[0], p.clip.min()[1],
                     p.clip.min()[2], p.clip.max()[0], p.clip.max()[1], p.clip.max()[2]})
        put(d);
}

std::uint64_t checksum(const char* data, std::size_t n)
{
    Hasher h;
    h.bytes(data, n);
    return h.digest();
}

} // namespace

std::uint64_t slabImageDigest(const openvdb::FloatGrid& density, const SlabSets& sets,
                              const TransferFunction& tf, const ShadingParameters& shading,
                              const SlabRenderOptions& o)
{
    Hasher h;
    h.value(kVersion);
    const openvdb::math::Mat4d m = density.transform().baseMap()->getAffineMap()->getMat4();
    h.bytes(m.asPointer(), 16 * sizeof(double));
    const openvdb::FloatTree& tree = density.tree();
    h.value(tree.background());
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
        const openvdb::Coord c = leaf->origin();
        h.value(c.x()), h.value(c.y()), h.value(c.z());
        h.bytes(leaf->buffer().data(), openvdb::FloatTree::LeafNodeType::SIZE * sizeof(float));
    }
    auto tile = tree.cbeginValueAll();
    tile.setMaxDepth(openvdb::FloatTree::RootNodeType::LEVEL - 1); // tiles, not voxels
    for (; tile; ++tile)
        if (!tile.isVoxelValue()) {
            const openvdb::Coord c = tile.getCoord();
            h.value(c.x()), h.value(c.y()), h.value(c.z()), h.value(tile.getLevel()), h.value(*tile);
        }
    h.value(sets.thickness);
    for (int a = 0; a < 3; ++a) { // what the images depend on: regions, boxes, portals
        const SlabSet& set = sets[a];
        h.value(set.axis), h.value(set.thickness), h.value(set.firstLayer);
        for (const std::uint32_t b : set.layerBegin) h.value(b);
        for (const Slab& sl : set.slabs) {
            for (int k = 0; k < 3; ++k) h.value(sl.box.min()[k]), h.value(sl.box.max()[k]);
            h.value(sl.layer), h.value(sl.firstRun), h.value(sl.runCount);
        }
        for (const SlabRun& r : set.runs) h.value(r.v), h.value(r.u0), h.value(r.u1);
        for (const Portal& p : set.portals)
            h.value(p.lower), h.value(p.upper), h.value(p.plane), h.value(p.u0), h.value(p.v0), h.value(p.u1),
                h.value(p.v1);
    }
    h.value(tf.referenceStepVoxels());
    for (const TransferPoint& p : tf.points())
        h.value(p.hu), h.value(p.r), h.value(p.g), h.value(p.b), h.value(p.a);
    h.value(shading.ambient), h.value(shading.diffuse), h.value(shading.specular), h.value(shading.shininess);
    h.value(o.stepVoxels), h.value(o.pixelSpacingVoxels), h.value(o.marginVoxels), h.value(o.toleranceDeg);
    h.value(o.perSlabDirection), h.value(o.terminationAlpha), h.value(o.shading);
    h.value(o.shading && o.deferredShading);
    return h.digest();
}

SlabImageStore::SlabImageStore(const std::string& root, std::uint64_t digest, std::uint64_t budgetBytes,
                               bool normals)
    : mFolder((fs::path(root) / hex16(digest)).string()), mBudget(budgetBytes), mNormals(normals)
{
    if (root.empty()) throw OutputError("(empty path)", "no slab image database folder given");
    std::error_code ec;
    fs::create_directories(mFolder, ec);
    if (!fs::is_directory(mFolder, ec))
        throw OutputError(mFolder, "cannot create the slab image database folder" +
                                       (ec ? " (" + ec.message() + ")" : std::string()));
    // The images of earlier runs, this input's and other inputs', oldest first: they are the
    // first to go over budget.
    struct Found
    {
        fs::file_time_type time;
        std::uint64_t key, size;
        std::string path;
    };
    auto scan = [](const fs::path& folder, std::vector<Found>& found) {
        std::error_code ec;
        for (const fs::directory_entry& e : fs::directory_iterator(folder, ec)) {
            std::uint64_t key;
            if (!parseHexName(e.path().filename().string(), ".slab", key)) continue;
            std::error_code fe;
            const std::uint64_t size = e.file_size(fe);
            const fs::file_time_type time = e.last_write_time(fe);
            if (!fe) found.push_back({time, key, size, e.path().string()});
        }
    };
    auto byAge = [](const Found& a, const Found& b) {
        return a.time != b.time ? a.time < b.time : a.path < b.path;
    };
    std::vector<Found> own, others;
    scan(mFolder, own);
    for (const fs::directory_entry& e : fs::directory_iterator(root, ec)) {
        std::uint64_t other;
        std::error_code de;
        if (parseHexName(e.path().filename().string(), "", other) && other != digest && e.is_directory(de))
            scan(e.path(), others);
    }
    std::sort(own.begin(), own.end(), byAge);
    std::sort(others.begin(), others.end(), byAge);
    for (const Found& f : own) touch(f.key, f.size, f.time);
    for (const Found& f : others) mOthers.push_back({f.time, f.path, f.size}), mOtherBytes += f.size;
    evictOverBudget(); // a smaller budget than the last run's, or other inputs' images
}

void SlabImageStore::evictOverBudget()
{
    while (mBytes + mOtherBytes > mBudget && !(mOrder.empty() && mOthers.empty())) {
        std::error_code ec;
        if (!mOthers.empty() && (mOrder.empty() || mOthers.front().time <= mFiles[mOrder.front()].time)) {
            const OtherFile old = mOthers.front();
            mOthers.pop_front();
            mOtherBytes -= old.size;
            fs::remove(old.path, ec);
            fs::remove(fs::path(old.path).parent_path(), ec); // only when it is left empty
        } else {
            const std::uint64_t old = mOrder.front();
            fs::remove(path(old), ec);
            forget(old);
        }
        ++evictions;
    }
}

void SlabImageStore::touch(std::uint64_t key, std::uint64_t size, Time time)
{
    forget(key);
    mOrder.push_back(key);
    mFiles[key] = {std::prev(mOrder.end()), size, time};
    mBytes += size;
}

void SlabImageStore::forget(std::uint64_t key)
{
    const auto it = mFiles.find(key);
    if (it == mFiles.end()) return;
    mBytes -= it->second.size;
    mOrder.erase(it->second.order);
    mFiles.erase(it);
}

std::string SlabImageStore::path(std::uint64_t key) const
{
    return (fs::path(mFolder) / (hex16(key) + ".slab")).string();
}

std::shared_ptr<const SlabImage> SlabImageStore::read(std::uint64_t key, const SlabProjection& expected)
{
    std::ifstream in(path(key), std::ios::binary | std::ios::ate);
    if (!in) {
        ++misses;
        return nullptr;
    }
    std::string head(kMagic, sizeof(kMagic));
    auto put = [&head](const auto& v) { head.append(reinterpret_cast<const char*>(&v), sizeof(v)); };
    put(kVersion), put(kByteOrder), put(key);
    putProjection(head, expected);
    const std::size_t n =
        std::size_t(std::max(0, expected.width)) * std::size_t(std::max(0, expected.height));
    const std::size_t size = head.size() + 8 + n * (mNormals ? 12 : 8) + 8;
    // The header must be exactly the one this image would get: same key, the same projection bit
    // for bit (anything else is another image), and the file exactly its size (checked before
    // the pixels are allocated).
    const std::streamoff length = in.tellg();
    std::string fileHead(head.size(), '\0');
    in.seekg(0);
    in.read(fileHead.data(), std::streamsize(fileHead.size()));
    if (!in || length != std::streamoff(size) || fileHead != head) {
        ++rejected;
        return nullptr;
    }
    // The pixels are read in bulk (an istreambuf_iterator copy runs at about 200 MB/s, and a
    // whole-file buffer cost two more passes over it) and hashed there.
    auto img = std::make_shared<SlabImage>();
    img->proj = expected;
    std::vector<std::uint32_t> rgba(n), normal(mNormals ? n : 0);
    img->depth.resize(n);
    std::uint64_t sum = 0;
    in.read(reinterpret_cast<char*>(&img->samples), 8);
    in.read(reinterpret_cast<char*>(rgba.data()), std::streamsize(n * 4));
    if (mNormals) in.read(reinterpret_cast<char*>(normal.data()), std::streamsize(n * 4));
    in.read(reinterpret_cast<char*>(img->depth.data()), std::streamsize(n * 4));
    in.read(reinterpret_cast<char*>(&sum), 8);
    Hasher h;
    Hasher::Run run(h, size - 8);
    run.feed(head.data(), head.size());
    run.feed(&img->samples, 8);
    run.feed(rgba.data(), n * 4);
    if (mNormals) run.feed(normal.data(), n * 4);
    run.feed(img->depth.data(), n * 4);
    run.finish();
    if (!in || sum != h.digest()) {
        ++rejected;
        return nullptr;
    }
    img->rgba = BorderedTexels(expected.width, expected.height, rgba.data());
    if (mNormals) img->normal = BorderedTexels(expected.width, expected.height, normal.data());
    ++hits;
    touch(key, size);
    // A later run orders the files by modification time: a read makes the file recent there too,
    // or an image read in every run but written long ago would be the first to go. Best effort:
    // a folder that cannot be written keeps its order.
    std::error_code ec;
    fs::last_write_time(path(key), fs::file_time_type::clock::now(), ec);
    return img;
}

void SlabImageStore::write(std::uint64_t key, const SlabImage& image)
{
    if (mNormals != (image.normal.width() > 0)) return; // not this database's kind of image
    std::string data(kMagic, sizeof(kMagic));
    auto put = [&data](const auto& v) { data.append(reinterpret_cast<const char*>(&v), sizeof(v)); };
    put(kVersion), put(kByteOrder), put(key);
    putProjection(data, image.proj);
    put(image.samples);
    for (int y = 0; y < image.rgba.height(); ++y) // the texels without their border
        data.append(reinterpret_cast<const char*>(image.rgba.at(0, y)), std::size_t(image.rgba.width()) * 4);
    for (int y = 0; y < image.normal.height(); ++y)
        data.append(reinterpret_cast<const char*>(image.normal.at(0, y)),
                    std::size_t(image.normal.width()) * 4);
    data.append(reinterpret_cast<const char*>(image.depth.data()), image.depth.size() * 4);
    put(checksum(data.data(), data.size()));
    if (data.size() > mBudget) return; // would not stay
    try {
        writeAtomically(path(key), [&](const std::string& temp) {
            std::ofstream out(temp, std::ios::binary | std::ios::trunc);
            out.write(data.data(), std::streamsize(data.size()));
            out.close();
            if (!out) throw OutputError(temp, "write failed");
        });
        ++writes;
        touch(key, data.size());
    } catch (const Error&) {
        ++writeErrors;
        return;
    }
    evictOverBudget();
}

} // namespace vdbslab::render_detail
