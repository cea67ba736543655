// Hand-written on purpose (see the header): OpenVDB has no validating reader, and this reads only
// lengths, offsets and metadata names, never values. Layout: openvdb/io/Archive.cc (readHeader,
// readGridCompression), io/GridDescriptor.cc (read), MetaMap::readMeta and Metadata::read.
#include "asset/VdbStreamCheck.h"

#include <vdbslab/util/Error.h>

#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace vdbslab::asset_detail {

namespace {

class Cursor
{
public:
    Cursor(const std::vector<char>& bytes, const std::string& path) : mBytes(bytes), mPath(path) {}
    std::size_t size() const { return mBytes.size(); }
    std::size_t pos() const { return mPos; }
    void seek(std::uint64_t to, const char* what)
    {
        if (to > mBytes.size()) fail(what, to);
        mPos = std::size_t(to);
    }
    void skip(std::uint64_t n, const char* what)
    {
        if (n > mBytes.size() - mPos) fail(what, n);
        mPos += std::size_t(n);
    }
    template <class T> T read(const char* what)
    {
        T v;
        if (sizeof v > mBytes.size() - mPos) fail(what, sizeof v);
        std::memcpy(&v, mBytes.data() + mPos, sizeof v);
        mPos += sizeof v;
        return v;
    }
    std::string string(const char* what)
    {
        const std::uint32_t n = read<std::uint32_t>(what);
        skip(n, what);
        return std::string(mBytes.data() + mPos - n, n);
    }
    /// MetaMap::readMeta: count, then (name, type name, byte count + value) per entry; records
    /// where each value lies in `values` when given.
    void metaMap(const char* where, std::map<std::string, std::pair<std::uint64_t, std::uint32_t>>* values)
    {
        const std::uint32_t count = read<std::uint32_t>(where);
        if (count > size()) fail(where, count); // each entry takes at least 12 bytes
        for (std::uint32_t i = 0; i < count; ++i) {
            const std::string name = string(where);
            string(where);
            const std::uint32_t n = read<std::uint32_t>(where);
            if (values) (*values)[name] = {mPos, n};
            skip(n, where);
        }
    }
    [[noreturn]] void fail(const char* what, std::uint64_t n) const
    {
        throw InputError(mPath, std::string("corrupt .vdb: ") + what + " declares " + std::to_string(n) +
                                    " bytes at offset " + std::to_string(mPos) + " of " +
                                    std::to_string(mBytes.size()));
    }

private:
    const std::vector<char>& mBytes;
    const std::string& mPath;
    std::size_t mPos = 0;
};

} // namespace

std::vector<char> readFileBytes(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "cannot open");
    return std::vector<char>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

VdbLayout checkVdbStream(const std::vector<char>& bytes, const std::string& path)
{
    VdbLayout layout;
    Cursor c(bytes, path);
    constexpr std::int64_t kMagic = 0x56444220; // "VDB "
    if (c.size() < 8 || c.read<std::int64_t>("header") != kMagic)
        throw InputError(path, "not an OpenVDB file (no VDB magic number)");
    const std::uint32_t version = c.read<std::uint32_t>("header");
    // OpenVDB 10 writes file version 224; older layouts hold no asset of ours, and their parsing
    // (in OpenVDB) is not walked here.
    if (version < 222)
        throw InputError(path, "OpenVDB file version " + std::to_string(version) +
                                   " is older than any vdbslab asset (222 and later)");
    c.skip(8, "header"); // library major, minor
    bool hasGridOffsets = true;
    if (version >= 212) hasGridOffsets = c.read<char>("header") != 0;
    if (version < 222) c.skip(1, "header");   // isCompressed
    if (version >= 213) c.skip(36, "header"); // uuid
    c.metaMap("file metadata", &layout.fileMetadata);
    layout.gridsBegin = c.pos();
    // Without grid offsets OpenVDB parses every grid to find the next, before anything could be
    // checked (fuzz_asset found that path); vdbslab always writes offsets.
    if (!hasGridOffsets) throw InputError(path, "OpenVDB file without grid offsets: not a vdbslab asset");
    const std::uint32_t grids = c.read<std::uint32_t>("grid count");
    if (grids > c.size()) c.fail("grid count", grids);
    std::vector<std::int64_t> gridPos;
    for (std::uint32_t g = 0; g < grids; ++g) {
        c.string("grid name");
        c.string("grid type");
        if (version >= 221) c.string("grid instance parent"); // OPENVDB_FILE_VERSION_GRID_INSTANCING
        const std::int64_t pos = c.read<std::int64_t>("grid offsets");
        const std::int64_t block = c.read<std::int64_t>("grid offsets");
        const std::int64_t end = c.read<std::int64_t>("grid offsets");
        for (std::int64_t p : {pos, block, end})
            if (p < 0 || std::uint64_t(p) > c.size()) c.fail("grid offset", std::uint64_t(p));
        gridPos.push_back(pos);
        c.seek(std::uint64_t(end), "grid end"); // the next descriptor follows the grid
    }
    for (std::int64_t pos : gridPos) {
        c.seek(std::uint64_t(pos), "grid offset");
        if (version >= 222) c.skip(4, "grid compression");
        c.metaMap("grid metadata", nullptr);
    }
    return layout;
}

std::uint32_t fileChecksum(const std::vector<char>& b, std::uint64_t skipAt)
{
    uLong crc = crc32(0L, Z_NULL, 0);
    auto add = [&](std::uint64_t from, std::uint64_t to) {
        for (std::uint64_t at = from; at < to;) {
            const uInt n = uInt(std::min<std::uint64_t>(to - at, 1u << 30));
            crc = crc32(crc, reinterpret_cast<const Bytef*>(b.data()) + at, n);
            at += n;
        }
    };
    const std::uint64_t size = b.size(), skip = std::min<std::uint64_t>(skipAt, size);
    add(0, skip);
    add(std::min<std::uint64_t>(skip + 8, size), size);
    return std::uint32_t(crc);
}

} // namespace vdbslab::asset_detail
