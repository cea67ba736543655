#include "io/FileChecks.h"

#include <vdbslab/util/Error.h>

#include <zlib.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <memory>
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

void checkMetaImageData(const std::string& path, std::uint64_t bytes)
{
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "cannot open");
    std::string line, dataFile;
    bool compressed = false;
    while (std::getline(in, line)) {
        auto valueOf = [&](const std::string& key) -> std::string {
            if (line.compare(0, key.size(), key) != 0) return {};
            const auto eq = line.find('=');
            if (eq == std::string::npos) return {};
            std::string v = line.substr(eq + 1);
            v.erase(0, v.find_first_not_of(" \t"));
            while (!v.empty() && (v.back() == '\r' || v.back() == ' ')) v.pop_back();
            return v;
        };
        const std::string c = valueOf("CompressedData");
        if (c == "True" || c == "true" || c == "1") compressed = true;
        dataFile = valueOf("ElementDataFile");
        if (!dataFile.empty()) break; // the header's last line
    }
    if (compressed || dataFile.empty()) return; // zlib streams carry their own checks
    std::uint64_t available = 0;
    std::string where = path;
    if (dataFile == "LOCAL") {
        const std::streampos headerEnd = in.tellg();
        if (headerEnd < 0) throw InputError(path, "no voxel data after the header");
        available = fs::file_size(path) - std::uint64_t(headerEnd);
    } else if (dataFile.find_first_of("%") == std::string::npos && dataFile.rfind("LIST", 0) != 0) {
        const fs::path data = fs::path(path).parent_path() / dataFile;
        std::error_code ec;
        if (!fs::is_regular_file(data, ec))
            throw InputError(path, "its voxel data file " + data.string() + " is missing");
        available = fs::file_size(data, ec);
        where = data.string();
    } else {
        return; // file lists and patterns: checked by ITK per slice
    }
    if (available < bytes)
        throw InputError(where, "truncated voxel data: " + std::to_string(available) +
                                    " bytes where the header needs " + std::to_string(bytes));
}

} // namespace vdbslab
