// Small text helpers the readers share: ASCII case folding for file extensions and header keys.
#pragma once

#include <algorithm>
#include <cctype>
#include <cstddef>
#include <string>

namespace vdbslab::io_detail {

/// ASCII lower case (file extensions and MetaImage keys are ASCII; no locale).
inline std::string lowerCase(std::string s)
{
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

/// Does `path` end with `suffix` (lower case), ignoring the case of `path`? (No copy: the
/// readers dispatch on several suffixes per path.)
inline bool hasExtension(const std::string& path, const std::string& suffix)
{
    if (path.size() < suffix.size()) return false;
    return std::equal(suffix.begin(), suffix.end(), path.end() - std::ptrdiff_t(suffix.size()),
                      [](char s, char p) { return s == char(std::tolower(static_cast<unsigned char>(p))); });
}

} // namespace vdbslab::io_detail
