#include "io/FileChecks.h"

#include <vdbslab/util/Error.h>

#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <istream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace vdbslab {

void checkGzipComplete(const std::string& path, std::uint64_t minBytes)
{
    gzFile gz = gzopen(path.c_str(), "rb");
    if (!gz) throw InputError(path, "cannot open");
    std::unique_ptr<gzFile_s, int (*)(gzFile)> closer(gz, gzclose);
    gzbuffer(gz, 1 << 20);
    std::vector<char> buffer(1 << 20);
    std::uint64_t total = 0;
    for (;;) {
        const int n = gzread(gz, buffer.data(), unsigned(buffer.size()));
        if (n < 0) break;
        total += std::uint64_t(n);
        if (n == 0) break;
    }
    int code = Z_OK;
    const char* message = gzerror(gz, &code);
    if (code != Z_OK && code != Z_STREAM_END)
        throw InputError(path, std::string("truncated or corrupt gzip data (") +
                                   (message ? message : "zlib error") + ")");
    if (total < minBytes)
        throw InputError(path, "truncated: " + std::to_string(total) +
                                   " bytes of data where the header needs " + std::to_string(minBytes));
}

void checkNiftiHeaderNumbers(const std::string& path)
{
    gzFile gz = gzopen(path.c_str(), "rb"); // reads uncompressed files as they are
    if (!gz) throw InputError(path, "cannot open");
    std::unique_ptr<gzFile_s, int (*)(gzFile)> closer(gz, gzclose);
    unsigned char h[540] = {};
    const int n = gzread(gz, h, sizeof h);
    if (n < 348) return; // too short: ITK says so
    // The layout is decided by sizeof_hdr (either byte order) and must carry its own magic.
    // niftilib also reads headers with other sizes or magics ("n+5", Analyze 7.5 without one)
    // through other paths, where our field offsets would not hold: fuzz_nifti found NaN
    // orientations reaching ITK's SVD (a vnl abort or a hang) that way. A .nii without a valid
    // NIfTI-1 or NIfTI-2 header is not a NIfTI file.
    std::uint32_t sizeofHdr;
    std::memcpy(&sizeofHdr, h, 4);
    if (sizeofHdr != 348 && sizeofHdr != 540) sizeofHdr = __builtin_bswap32(sizeofHdr);
    if (sizeofHdr != 348 && sizeofHdr != 540)
        throw InputError(path, "not a NIfTI file: header size field is not 348 (NIfTI-1) or 540 (NIfTI-2)");
    const bool nifti2 = sizeofHdr == 540;
    auto magicIs = [&](int at, char version) {
        return h[at] == 'n' && (h[at + 1] == '+' || h[at + 1] == 'i') && h[at + 2] == version &&
               h[at + 3] == 0;
    };
    if (nifti2 ? !magicIs(4, '2') : !magicIs(344, '1'))
        throw InputError(path, std::string("not a NIfTI file: no NIfTI-") + (nifti2 ? "2" : "1") +
                                   " magic (n+" + (nifti2 ? "2" : "1") + ") in its header");
    if (nifti2 && n < 540) throw InputError(path, "truncated NIfTI-2 header");
    // Byte order from dim[0] in 1..7, as niftilib decides it.
    std::uint16_t dim0;
    std::memcpy(&dim0, h + (nifti2 ? 16 : 40), 2);
    const bool swap = !(dim0 >= 1 && dim0 <= 7);
    auto value = [&](int at, bool isDouble) {
        if (isDouble) {
            std::uint64_t u;
            std::memcpy(&u, h + at, 8);
            if (swap) u = __builtin_bswap64(u);
            double d;
            std::memcpy(&d, &u, 8);
            return d;
        }
        std::uint32_t u;
        std::memcpy(&u, h + at, 4);
        if (swap) u = __builtin_bswap32(u);
        float f;
        std::memcpy(&f, &u, 4);
        return double(f);
    };
    auto check = [&](const char* field, int at, int count, bool isDouble) {
        for (int k = 0; k < count; ++k) {
            const double v = value(at + k * (isDouble ? 8 : 4), isDouble);
            if (!std::isfinite(v) || std::abs(v) > 1e12)
                throw InputError(path, std::string("NIfTI header field ") + field + " holds " +
                                           std::to_string(v) + ", not a usable number");
        }
    };
    // ITK normalises the direction matrix's columns: a zero spacing (qform) or a zero sform column
    // becomes NaN there, and vnl aborts the process on it.
    auto checkNonZero = [&](const char* what, int at, int stride, bool isDouble) {
        for (int c = 0; c < 3; ++c) {
            double len2 = 0.0;
            for (int r = 0; r < 3; ++r) {
                const double v = value(at + (r * stride + c) * (isDouble ? 8 : 4), isDouble);
                len2 += v * v;
            }
            if (!(len2 >= 1e-12))
                throw InputError(path, std::string("NIfTI header: ") + what + " axis " + std::to_string(c) +
                                           " has zero length (degenerate voxel geometry)");
        }
    };
    const int pixdimAt = nifti2 ? 104 : 76;
    const bool isDouble = nifti2;
    check("pixdim", pixdimAt, 4, isDouble); // qfac and the three spacings
    // ITK divides by the spacings in float: a denormal one overflows to infinity there.
    for (int a = 1; a <= 3; ++a)
        if (!(std::abs(value(pixdimAt + a * (isDouble ? 8 : 4), isDouble)) >= 1e-6))
            throw InputError(path, "NIfTI header: zero or near-zero voxel spacing (pixdim[" +
                                       std::to_string(a) + "])");
    check("quatern/qoffset", nifti2 ? 352 : 256, 6, isDouble);
    check("srow", nifti2 ? 400 : 280, 12, isDouble);
    std::int32_t sformCode;
    if (nifti2) {
        std::memcpy(&sformCode, h + 348, 4);
        if (swap) sformCode = std::int32_t(__builtin_bswap32(std::uint32_t(sformCode)));
    } else {
        std::uint16_t u;
        std::memcpy(&u, h + 254, 2);
        if (swap) u = __builtin_bswap16(u);
        sformCode = std::int16_t(u);
    }
    if (sformCode > 0) checkNonZero("sform", nifti2 ? 400 : 280, 4, isDouble);
}

namespace {

/// NRRD header fields are "name: value" lines up to the first empty line; names are matched
/// without case and spaces ("data file" and "datafile" are one field).
std::string nrrdFieldName(const std::string& line)
{
    std::string name;
    for (const char ch : line.substr(0, line.find(':')))
        if (ch != ' ') name += char(std::tolower(static_cast<unsigned char>(ch)));
    return name;
}

std::string trimmed(const std::string& s)
{
    const std::size_t a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
    return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
}

/// Throws unless every whitespace-separated token of the bytes from `in`'s position on is at most
/// `maxToken` characters long (whitespace as fscanf's %s skips it).
void checkTokenLengths(std::istream& in, const std::string& path, const std::string& what,
                       std::size_t maxToken)
{
    std::vector<char> buf(1 << 16);
    std::size_t run = 0;
    while (in) {
        in.read(buf.data(), std::streamsize(buf.size()));
        for (std::streamsize i = 0; i < in.gcount(); ++i) {
            if (std::isspace(static_cast<unsigned char>(buf[std::size_t(i)]))) {
                run = 0;
            } else if (++run > maxToken) {
                throw InputError(path, what + " holds a value over " + std::to_string(maxToken) +
                                           " characters long: not ascii numbers");
            }
        }
    }
}

} // namespace

void checkNrrdData(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "cannot open");
    // The header is parsed from its first MiB only: a file without line breaks is not read whole.
    std::string head(std::size_t(1) << 20, '\0');
    in.read(head.data(), std::streamsize(head.size()));
    head.resize(std::size_t(in.gcount()));
    const bool more = in.gcount() == std::streamsize(std::size_t(1) << 20);
    std::istringstream header(head);
    std::string line;
    if (!std::getline(header, line) || line.compare(0, 4, "NRRD") != 0) return; // not NRRD: ITK says so
    std::string encoding, dataFile;
    std::size_t headerBytes = line.size() + 1;
    bool ended = false;
    while (std::getline(header, line)) {
        headerBytes += line.size() + 1;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) {
            ended = true; // the data follow (attached), or the header ends (.nhdr)
            break;
        }
        if (line[0] == '#' || line.find(":=") != std::string::npos) continue; // comment, key/value
        const std::size_t colon = line.find(':');
        if (colon == std::string::npos) continue;
        const std::string name = nrrdFieldName(line), value = trimmed(line.substr(colon + 1));
        if (name == "encoding") {
            for (const char ch : value) encoding += char(std::tolower(static_cast<unsigned char>(ch)));
        } else if (name == "datafile") {
            dataFile = value;
        } else if (name == "spacings") {
            // teem allows "nan" for an axis without spacing, and ITK then reads 1 mm: a CT's
            // three axes all have one, so a scan would silently get the wrong geometry.
            std::istringstream values(value);
            for (std::string v; values >> v;) {
                char* end = nullptr;
                const double d = std::strtod(v.c_str(), &end);
                if (end == v.c_str() || *end != '\0' || !std::isfinite(d))
                    throw InputError(path, "NRRD spacing '" + v + "' is not a finite number of millimetres");
            }
        }
    }
    if (!ended && more) throw InputError(path, "NRRD header over 1 MiB: no end of header");
    const bool ascii = encoding == "ascii" || encoding == "text" || encoding == "txt";
    // One detached file (not a LIST or a numbered pattern "name%03d.raw min max step").
    if (!dataFile.empty() && dataFile.compare(0, 4, "LIST") != 0 && dataFile.find(' ') == std::string::npos) {
        const fs::path data =
            fs::path(dataFile).is_absolute() ? fs::path(dataFile) : fs::path(path).parent_path() / dataFile;
        std::error_code ec;
        if (fs::exists(data, ec) && !fs::is_regular_file(data, ec))
            throw InputError(path, "its data file " + data.string() + " is not a regular file");
        if (ascii) {
            std::ifstream d(data, std::ios::binary);
            if (d) checkTokenLengths(d, path, "its ascii data file " + data.string(), 64);
        }
        return;
    }
    if (ascii && !dataFile.empty()) // checking every listed file is not worth it for so rare a layout
        throw InputError(path, "ascii data in several data files is not supported (write raw or gzip data)");
    if (ascii) {
        in.clear();
        in.seekg(std::streamoff(headerBytes));
        checkTokenLengths(in, path, "its ascii data", 64);
    }
}

} // namespace vdbslab
