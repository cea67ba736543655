// The structural walk of DicomStructureCheck.h (PS3.5 §7.1 data elements, §7.5 sequences,
// §A.4 encapsulated pixel data; PS3.10 §7.1 file meta information). Hand-written because the
// walk must run before GDCM, whose own reader is what it protects against.
#include "io/DicomStructureCheck.h"

#include <vdbslab/util/Error.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <iterator>

namespace vdbslab {

std::optional<std::vector<unsigned char>> readIfDicom(const std::string& file)
{
    std::FILE* f = std::fopen(file.c_str(), "rb");
    if (!f) return std::nullopt;
    std::vector<unsigned char> b(132);
    b.resize(std::fread(b.data(), 1, b.size(), f));
    const bool part10 = b.size() == 132 && std::memcmp(b.data() + 128, "DICM", 4) == 0;
    const unsigned group = b.size() >= 2 ? unsigned(b[0]) | unsigned(b[1]) << 8 : 0;
    if (!part10 && !(b.size() >= 8 && (group == 0x0002 || group == 0x0008))) {
        std::fclose(f);
        return std::nullopt;
    }
    // The rest straight into the buffer, 64 KB at a time (not through a chunk on the stack).
    for (std::size_t n = 1; n > 0;) {
        const std::size_t at = b.size();
        b.resize(at + 65536);
        n = std::fread(b.data() + at, 1, 65536, f);
        b.resize(at + n);
    }
    std::fclose(f);
    if (b.size() < (part10 ? 132u + 12u : 16u)) return std::nullopt;
    return b;
}

namespace {

/// PS3.5 Table 6.2-1 (2023): every VR; the long-form ones carry a 4-byte length after 2 reserved
/// bytes (PS3.5 §7.1.2).
bool knownVr(const char* vr, bool& longForm)
{
    static const char* shortVrs[] = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FL", "FD", "IS", "LO",
                                     "LT", "PN", "SH", "SL", "SS", "ST", "TM", "UI", "UL", "US"};
    static const char* longVrs[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                    "SV", "UC", "UN", "UR", "UT", "UV"};
    auto in = [&](auto& list) {
        return std::any_of(std::begin(list), std::end(list),
                           [&](const char* v) { return std::strcmp(v, vr) == 0; });
    };
    longForm = in(longVrs);
    return longForm || in(shortVrs);
}

std::string tagName(unsigned group, unsigned element)
{
    char s[16];
    std::snprintf(s, sizeof s, "(%04X,%04X)", group, element);
    return s;
}

} // namespace

void checkDicomStructure(const std::string& file, const std::vector<unsigned char>& b)
{
    const std::size_t size = b.size();
    bool bigEndian = false; // the data set of the retired Explicit VR Big Endian syntax
    auto u16 = [&](std::size_t at) {
        return bigEndian ? unsigned(b[at]) << 8 | unsigned(b[at + 1])
                         : unsigned(b[at]) | unsigned(b[at + 1]) << 8;
    };
    auto u32 = [&](std::size_t at) {
        return bigEndian ? std::uint32_t(u16(at)) << 16 | std::uint32_t(u16(at + 2))
                         : std::uint32_t(u16(at)) | std::uint32_t(u16(at + 2)) << 16;
    };
    auto fail = [&](const std::string& what) {
        throw InputError(file, "corrupt or truncated DICOM: " + what);
    };
    constexpr std::uint32_t kUndefined = 0xFFFFFFFFu;
    std::size_t pos = size >= 132 && std::memcmp(b.data() + 128, "DICM", 4) == 0 ? 132 : 0;
    // The meta group is explicit VR by PS3.10, but GDCM also reads implicit ones (old GE files);
    // it decides by whether the first element's VR bytes are a VR, and so does this walk.
    bool longForm = false;
    const char firstVr[3] = {char(size > pos + 5 ? b[pos + 4] : 0), char(size > pos + 5 ? b[pos + 5] : 0), 0};
    const bool metaExplicit = knownVr(firstVr, longForm);
    bool explicitVr = metaExplicit;
    bool inMeta = size >= pos + 2 && u16(pos) == 0x0002, encapsulated = false;
    std::string syntax;
    // An explicit-VR element of VR UN with undefined length holds implicit-VR items (CP-246):
    // the walk reads implicitly until that sequence's delimiter, found by counting the open
    // undefined-length sequences and items (each closes with its own delimiter).
    int openUndefined = 0, implicitFrom = -1;
    while (pos < size) {
        if (size - pos < 8)
            fail(std::to_string(size - pos) +
                 " bytes of an incomplete element header at the end of the file");
        if (inMeta && u16(pos) != 0x0002) { // the data set starts: its own transfer syntax
            inMeta = false;
            if (syntax == "1.2.840.10008.1.2")
                explicitVr = false;
            else if (syntax == "1.2.840.10008.1.2.2")
                explicitVr = bigEndian = true;
            else if (syntax == "1.2.840.10008.1.2.1.99") // fuzz_dicom: GDCM asserts on bad deflate data
                fail("the deflated transfer syntax (1.2.840.10008.1.2.1.99) is not supported for CT images");
            else if (!syntax.empty())
                explicitVr = true;
        }
        const unsigned group = u16(pos), element = u16(pos + 2);
        const std::string tag = tagName(group, element);
        if (group == 0xFFFE) { // item and delimiters: tag + 4-byte length, never a VR
            if (inMeta) fail("an item " + tag + " inside the file meta information");
            const std::uint32_t len = u32(pos + 4);
            pos += 8;
            if (element == 0xE0DD || element == 0xE00D) openUndefined = std::max(0, openUndefined - 1);
            if (element == 0xE0DD) encapsulated = false;
            if (implicitFrom >= 0 && openUndefined < implicitFrom) {
                explicitVr = true;
                implicitFrom = -1;
            }
            if (element == 0xE000 && len == kUndefined) ++openUndefined;
            if (element != 0xE000 || len == kUndefined) continue;
            if (len > size - pos)
                fail("an item declares " + std::to_string(len) + " bytes where " +
                     std::to_string(size - pos) + " remain");
            if (encapsulated) pos += len; // a compressed frame's bytes, not elements
            continue;
        }
        std::size_t header = 8;
        std::uint32_t len = 0;
        bool sequence = false, unknownVr = false;
        if (inMeta ? metaExplicit : explicitVr) {
            const char vr[3] = {char(b[pos + 4]), char(b[pos + 5]), 0};
            if (!knownVr(vr, longForm)) {
                const bool printable = std::isprint(b[pos + 4]) && std::isprint(b[pos + 5]);
                fail("element " + tag + " has no valid VR" +
                     (printable ? std::string(" ('") + vr + "')" : ""));
            }
            sequence = std::strcmp(vr, "SQ") == 0;
            unknownVr = std::strcmp(vr, "UN") == 0;
            if (longForm) {
                if (size - pos < 12) fail("element " + tag + " is cut off by the end of the file");
                len = u32(pos + 8);
                header = 12;
            } else {
                len = u16(pos + 6);
            }
        } else {
            len = u32(pos + 4);
        }
        if (inMeta && (sequence || len == kUndefined))
            fail("element " + tag + " of the file meta information is a sequence or has an undefined length");
        pos += header;
        if (len == kUndefined) { // a sequence or encapsulated pixel data: walk into it
            encapsulated = group == 0x7FE0 && element == 0x0010;
            ++openUndefined;
            if (unknownVr && explicitVr && implicitFrom < 0) {
                implicitFrom = openUndefined;
                explicitVr = false;
            }
            continue;
        }
        if (len > size - pos)
            fail("element " + tag + " declares " + std::to_string(len) + " bytes where " +
                 std::to_string(size - pos) + " remain");
        if (inMeta && element == 0x0010) {
            syntax.assign(reinterpret_cast<const char*>(b.data() + pos), len);
            while (!syntax.empty() && (syntax.back() == '\0' || syntax.back() == ' ')) syntax.pop_back();
        }
        if (!sequence) pos += len; // a defined-length sequence: its items follow as elements
    }
    if (inMeta) fail("the file ends inside its file meta information (no data set)");
}

} // namespace vdbslab
