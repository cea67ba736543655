// MetaImage reader (see MetaImageReader.h). The format is MetaIO's (Kitware, "MetaIO" in the ITK
// documentation): a text header of `Key = Value` lines, ElementDataFile last, then the voxels,
// x fastest. Keys are matched without case, as are True/False values; unknown keys are ignored
// (MetaIO ignores them too).
#include "io/MetaImageReader.h"
#include "io/PathText.h"

#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <vector>

namespace fs = std::filesystem;

namespace vdbslab {

namespace {

constexpr std::size_t kMaxHeaderBytes = 1 << 20;
constexpr std::size_t kChunkBytes = 1 << 20;

using io_detail::lowerCase;

std::string trim(const std::string& s)
{
    const auto b = s.find_first_not_of(" \t\r");
    if (b == std::string::npos) return {};
    return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

/// MET_ element types (MetaIO's metaTypes.h: MET_LONG and MET_ULONG are 4 bytes in the file).
struct ElementType
{
    const char* name;
    int bytes;
    bool isSigned, isFloat;
};
constexpr ElementType kElementTypes[] = {
    {"met_char", 1, true, false},        {"met_uchar", 1, false, false}, {"met_short", 2, true, false},
    {"met_ushort", 2, false, false},     {"met_int", 4, true, false},    {"met_uint", 4, false, false},
    {"met_long", 4, true, false},        {"met_ulong", 4, false, false}, {"met_long_long", 8, true, false},
    {"met_ulong_long", 8, false, false}, {"met_float", 4, true, true},   {"met_double", 8, true, true}};

class Header
{
public:
    Header(const std::string& path) : mPath(path) {}

    void set(const std::string& key, const std::string& value, int line)
    {
        if (!mValues.emplace(lowerCase(key), std::make_pair(key, value)).second)
            fail("line " + std::to_string(line) + ": " + key + " is given twice");
    }
    bool has(const std::string& key) const { return mValues.count(lowerCase(key)) != 0; }
    /// The value of the first of `keys` present (MetaIO's synonyms), or "".
    std::string get(std::initializer_list<const char*> keys, std::string* which = nullptr) const
    {
        for (const char* k : keys)
            if (auto it = mValues.find(lowerCase(k)); it != mValues.end()) {
                if (which) *which = it->second.first; // as the file spells it, for messages
                return it->second.second;
            }
        return {};
    }
    std::vector<double> numbers(std::initializer_list<const char*> keys, std::size_t count) const
    {
        std::string key;
        const std::string text = get(keys, &key);
        if (key.empty()) fail(std::string("no ") + *keys.begin() + " line");
        std::vector<double> out;
        const char* p = text.c_str();
        while (true) {
            while (std::isspace(static_cast<unsigned char>(*p))) ++p;
            if (!*p) break;
            char* end = nullptr;
            errno = 0;
            const double v = std::strtod(p, &end);
            if (end == p || errno == ERANGE || !std::isfinite(v) || std::abs(v) > 1e12)
                fail(key + " holds '" + text.substr(0, 40) + "', not " + std::to_string(count) +
                     " finite numbers");
            out.push_back(v);
            p = end;
        }
        if (out.size() != count)
            fail(key + " holds " + std::to_string(out.size()) + " numbers where it needs " +
                 std::to_string(count));
        return out;
    }
    bool flag(std::initializer_list<const char*> keys, bool fallback) const
    {
        std::string key;
        const std::string v = lowerCase(get(keys, &key));
        if (v.empty()) return fallback;
        if (v == "true" || v == "1" || v == "yes") return true;
        if (v == "false" || v == "0" || v == "no") return false;
        fail(key + " is '" + v.substr(0, 40) + "', not True or False");
    }
    [[noreturn]] void fail(const std::string& why) const
    {
        throw InputError(mPath, "bad MetaImage header: " + why);
    }

private:
    std::string mPath;
    std::map<std::string, std::pair<std::string, std::string>> mValues; // lower-case key -> key, value
};

/// Reads the header lines of `path`; returns the byte offset where the LOCAL data would start.
std::uint64_t readHeader(const std::string& path, Header& h)
{
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "cannot open");
    std::string head(kMaxHeaderBytes, '\0');
    in.read(&head[0], std::streamsize(head.size()));
    head.resize(std::size_t(in.gcount()));
    std::size_t pos = 0;
    for (int line = 1; pos < head.size(); ++line) {
        std::size_t end = head.find('\n', pos);
        const bool last = end == std::string::npos;
        if (last) end = head.size();
        const std::string text = trim(head.substr(pos, end - pos));
        pos = last ? end : end + 1;
        if (text.empty()) continue;
        const auto eq = text.find('=');
        const std::string key = eq == std::string::npos ? std::string() : trim(text.substr(0, eq));
        if (key.empty() ||
            std::any_of(key.begin(), key.end(), [](unsigned char c) { return !std::isgraph(c); }))
            h.fail("line " + std::to_string(line) + " is not 'Key = Value'");
        h.set(key, trim(text.substr(eq + 1)), line);
        if (lowerCase(key) == "elementdatafile") return pos;
    }
    h.fail(head.size() == kMaxHeaderBytes ? "no ElementDataFile line in the first 1 MiB"
                                          : "no ElementDataFile line (the header's last line)");
}

template <class T> void convertAs(const unsigned char* src, std::size_t count, bool swap, float* dst)
{
    unsigned char e[sizeof(T)];
    for (std::size_t i = 0; i < count; ++i, src += sizeof(T)) {
        for (std::size_t b = 0; b < sizeof(T); ++b) e[b] = swap ? src[sizeof(T) - 1 - b] : src[b];
        T x;
        std::memcpy(&x, e, sizeof(T));
        dst[i] = float(x);
    }
}

/// Converts `count` stored elements of type `t` (byte order `msb`) to float HU.
void convert(const unsigned char* src, std::size_t count, const ElementType& t, bool msb, float* dst)
{
    const std::uint16_t one = 1;
    unsigned char low;
    std::memcpy(&low, &one, 1);
    const bool swap = msb != (low == 0); // stored order differs from this machine's
    switch (t.bytes * 4 + t.isSigned * 2 + t.isFloat) {
    case 4:
        return convertAs<std::uint8_t>(src, count, swap, dst);
    case 6:
        return convertAs<std::int8_t>(src, count, swap, dst);
    case 8:
        return convertAs<std::uint16_t>(src, count, swap, dst);
    case 10:
        return convertAs<std::int16_t>(src, count, swap, dst);
    case 16:
        return convertAs<std::uint32_t>(src, count, swap, dst);
    case 18:
        return convertAs<std::int32_t>(src, count, swap, dst);
    case 19:
        return convertAs<float>(src, count, swap, dst);
    case 32:
        return convertAs<std::uint64_t>(src, count, swap, dst);
    case 34:
        return convertAs<std::int64_t>(src, count, swap, dst);
    default:
        return convertAs<double>(src, count, swap, dst);
    }
}

} // namespace

CtVolume readMetaImage(const std::string& path, const ReadOptions& options)
{
    Header h(path);
    const std::uint64_t localStart = readHeader(path, h);
    if (h.has("ObjectType") && lowerCase(h.get({"ObjectType"})) != "image")
        h.fail("ObjectType is '" + h.get({"ObjectType"}).substr(0, 40) + "', not Image");
    const std::vector<double> nd = h.numbers({"NDims"}, 1);
    if (nd[0] != std::floor(nd[0]) || nd[0] < 2 || nd[0] > 4)
        h.fail("NDims is " + h.get({"NDims"}) + "; expected a 3-D image (NDims 2 to 4)");
    const std::size_t n = std::size_t(nd[0]);
    const std::vector<double> size = h.numbers({"DimSize"}, n);
    std::uint64_t dims[3] = {1, 1, 1};
    for (std::size_t a = 0; a < n; ++a) {
        if (size[a] != std::floor(size[a]) || size[a] < 1 || size[a] > (1u << 20))
            throw InputError(path, "invalid image size in header");
        if (a < 3) dims[a] = std::uint64_t(size[a]);
    }
    if (n == 4 && size[3] > 1)
        throw InputError(path, "4-D image with " + std::to_string(std::uint64_t(size[3])) +
                                   " time points; expected one volume");
    const std::uint64_t voxels = dims[0] * dims[1] * dims[2];
    if (voxels > (std::uint64_t(1) << 31))
        throw InputError(path, "header claims " + std::to_string(voxels) +
                                   " voxels (over 2^31): refusing an absurd size");
    checkMemoryBudget(voxels, options, path);
    const std::string typeName = lowerCase(h.get({"ElementType"}));
    if (typeName.empty()) h.fail("no ElementType");
    const auto type = std::find_if(std::begin(kElementTypes), std::end(kElementTypes),
                                   [&](const ElementType& t) { return typeName == t.name; });
    if (type == std::end(kElementTypes))
        throw InputError(path, "unknown or unsupported voxel type in the MetaImage header ('" +
                                   typeName.substr(0, 40) + "')");
    if (h.has("ElementNumberOfChannels") && h.numbers({"ElementNumberOfChannels"}, 1)[0] != 1)
        throw InputError(path, "expected a scalar image, found " + h.get({"ElementNumberOfChannels"}) +
                                   " components per voxel");

    // Geometry, padded to 3-D for NDims 2 and cut to 3-D for NDims 4.
    double spacing[3] = {1, 1, 1}, origin[3] = {0, 0, 0};
    openvdb::Vec3d axes[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    const std::size_t m = std::min<std::size_t>(n, 3);
    if (h.has("ElementSpacing") || h.has("ElementSize")) {
        const std::vector<double> s = h.numbers({"ElementSpacing", "ElementSize"}, n);
        for (std::size_t a = 0; a < m; ++a) spacing[a] = s[a];
    }
    if (h.has("Offset") || h.has("Position") || h.has("Origin")) {
        const std::vector<double> o = h.numbers({"Offset", "Position", "Origin"}, n);
        for (std::size_t a = 0; a < m; ++a) origin[a] = o[a];
    }
    if (h.has("TransformMatrix") || h.has("Rotation") || h.has("Orientation")) {
        const std::vector<double> t = h.numbers({"TransformMatrix", "Rotation", "Orientation"}, n * n);
        for (std::size_t a = 0; a < m; ++a) {
            openvdb::Vec3d axis(0.0);
            for (std::size_t c = 0; c < m; ++c) axis[c] = t[a * n + c];
            if (!(axis.length() > 1e-6)) h.fail("TransformMatrix row " + std::to_string(a) + " is zero");
            axes[a] = axis / axis.length();
        }
    }
    for (unsigned a = 0; a < 3; ++a)
        if (!(spacing[a] > 0.0))
            throw InputError(path, "invalid voxel spacing " + std::to_string(spacing[a]) + " mm along axis " +
                                       std::to_string(a));

    // Where the voxels are.
    const bool compressed = h.flag({"CompressedData"}, false);
    const bool binary = h.flag({"BinaryData"}, compressed); // MetaIO's default is ASCII
    const bool msb = h.flag({"BinaryDataByteOrderMSB", "ElementByteOrderMSB"}, false);
    const std::string dataFile = h.get({"ElementDataFile"});
    std::string dataPath = path;
    std::uint64_t start = localStart;
    if (lowerCase(dataFile) != "local") {
        if (lowerCase(dataFile).rfind("list", 0) == 0 || dataFile.find('%') != std::string::npos)
            throw InputError(path, "per-slice data files (ElementDataFile " + dataFile.substr(0, 40) +
                                       ") are not supported: save the image as one .mha");
        const fs::path data(dataFile);
        dataPath = (data.is_absolute() ? data : fs::path(path).parent_path() / data).string();
        std::error_code ec;
        if (!fs::is_regular_file(dataPath, ec))
            throw InputError(path, "its voxel data file " + dataPath + " is missing");
        start = 0;
    }
    const std::uint64_t elementBytes = std::uint64_t(type->bytes), dataBytes = voxels * elementBytes;
    std::error_code ec;
    const std::uint64_t fileBytes = fs::file_size(dataPath, ec);
    if (ec) throw InputError(dataPath, "cannot read its size");
    if (h.has("HeaderSize") && dataPath != path) {
        const double skip = h.numbers({"HeaderSize"}, 1)[0];
        if (skip != std::floor(skip) || skip < -1) h.fail("HeaderSize is " + h.get({"HeaderSize"}));
        start = skip >= 0 ? std::uint64_t(skip) : (fileBytes >= dataBytes ? fileBytes - dataBytes : 0);
    }
    if (start > fileBytes) throw InputError(dataPath, "no voxel data after the header");
    std::uint64_t available = fileBytes - start;
    if (compressed && h.has("CompressedDataSize")) {
        const double c = h.numbers({"CompressedDataSize"}, 1)[0];
        if (c != std::floor(c) || c < 1) h.fail("CompressedDataSize is " + h.get({"CompressedDataSize"}));
        available = std::min<std::uint64_t>(available, std::uint64_t(c));
    }
    if (binary && !compressed && available < dataBytes)
        throw InputError(dataPath, "truncated voxel data: " + std::to_string(available) +
                                       " bytes where the header needs " + std::to_string(dataBytes));
    checkInterrupt(options.interrupter, 20);

    CtVolume v;
    v.source = path;
    v.dims = openvdb::Coord(int(dims[0]), int(dims[1]), int(dims[2]));
    try {
        v.hu.resize(voxels);
    } catch (const std::bad_alloc&) {
        throw ResourceError(path + ": out of memory for " + std::to_string(voxels) + " voxels");
    }
    std::ifstream in(dataPath, std::ios::binary);
    in.seekg(std::streamoff(start));
    if (!in) throw InputError(dataPath, "cannot seek to the voxel data");
    auto progress = [&](std::uint64_t done) {
        checkInterrupt(options.interrupter, 20 + int(60 * done / voxels));
    };
    std::vector<unsigned char> chunk(kChunkBytes);
    if (!binary) {
        // ASCII voxels: whitespace-separated numbers.
        std::uint64_t i = 0;
        for (double x; i < voxels && in >> x; ++i) {
            v.hu[i] = float(x);
            if ((i & 0xFFFFF) == 0) progress(i);
        }
        if (i < voxels)
            throw InputError(dataPath, "ASCII voxel data ends after " + std::to_string(i) + " of " +
                                           std::to_string(voxels) + " values (or holds a non-number)");
    } else if (!compressed) {
        const std::uint64_t perChunk = kChunkBytes / elementBytes;
        for (std::uint64_t i = 0; i < voxels; i += perChunk) {
            const std::uint64_t count = std::min(perChunk, voxels - i);
            in.read(reinterpret_cast<char*>(chunk.data()), std::streamsize(count * elementBytes));
            if (std::uint64_t(in.gcount()) != count * elementBytes)
                throw InputError(dataPath, "cannot read the voxel data (truncated?)");
            convert(chunk.data(), count, *type, msb, &v.hu[i]);
            progress(i);
        }
    } else {
        // zlib or gzip stream (MetaIO writes zlib; inflate's 32 flag detects either).
        z_stream zs{};
        if (inflateInit2(&zs, 15 + 32) != Z_OK) throw ResourceError(path + ": zlib init failed");
        std::unique_ptr<z_stream, int (*)(z_stream*)> closer(&zs, inflateEnd);
        std::vector<unsigned char> out(kChunkBytes - kChunkBytes % elementBytes);
        std::uint64_t produced = 0, consumed = 0;
        std::size_t pending = 0; // bytes of `out` holding part of an element
        int rc = Z_OK;
        while (produced < dataBytes && rc != Z_STREAM_END) {
            if (zs.avail_in == 0) {
                const std::uint64_t want = std::min<std::uint64_t>(chunk.size(), available - consumed);
                if (want == 0) break;
                in.read(reinterpret_cast<char*>(chunk.data()), std::streamsize(want));
                if (in.gcount() <= 0) break;
                consumed += std::uint64_t(in.gcount());
                zs.next_in = chunk.data();
                zs.avail_in = uInt(in.gcount());
            }
            const std::uint64_t room =
                std::min<std::uint64_t>(out.size() - pending, dataBytes - produced - pending);
            zs.next_out = out.data() + pending;
            zs.avail_out = uInt(room);
            rc = inflate(&zs, Z_NO_FLUSH);
            if (rc != Z_OK && rc != Z_STREAM_END && rc != Z_BUF_ERROR)
                throw InputError(dataPath, std::string("corrupt compressed voxel data (zlib: ") +
                                               (zs.msg ? zs.msg : "error " + std::to_string(rc)) + ")");
            const std::size_t have = pending + std::size_t(room - zs.avail_out);
            const std::size_t whole = have / std::size_t(elementBytes);
            convert(out.data(), whole, *type, msb, v.hu.data() + produced / elementBytes);
            produced += whole * elementBytes;
            pending = have - whole * std::size_t(elementBytes);
            std::memmove(out.data(), out.data() + whole * elementBytes, pending);
            if (rc == Z_BUF_ERROR && zs.avail_in != 0 && room == zs.avail_out) break; // no progress
            progress(produced / elementBytes);
        }
        if (produced < dataBytes)
            throw InputError(dataPath, "compressed voxel data ends after " + std::to_string(produced) +
                                           " of " + std::to_string(dataBytes) +
                                           " bytes (truncated or corrupt)");
    }
    checkInterrupt(options.interrupter, 80);
    // LPS -> RAS, as for every ITK-convention format (ItkVolumeIO.cpp).
    for (auto& axis : axes) axis = openvdb::Vec3d(-axis[0], -axis[1], axis[2]);
    v.indexToWorld =
        makeIndexToWorld(openvdb::Vec3d(spacing[0], spacing[1], spacing[2]),
                         openvdb::Vec3d(-origin[0], -origin[1], origin[2]), axes[0], axes[1], axes[2]);
    validateVolume(v, path);
    return v;
}

} // namespace vdbslab
