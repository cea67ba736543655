// Small text helpers the readers share: ASCII case folding for file extensions and header keys.
#pragma once

#include <algorithm>
#include <cctype>
#include <string>

namespace vdbslab::io_detail {

/// ASCII lower case (file extensions and MetaImage keys are ASCII; no locale).
inline std::string lowerCase(std::string s)
{
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

/// Does `path` end with `suffix` (lower case), ignoring the case of `path`?
inline bool hasExtension(const std::string& path, const std::string& suffix)
{
    const std::string p = lowerCase(path);
    return p.size() >= suffix.size() && p.compare(p.size() - suffix.size(), suffix.size(), suffix) == 0;
}

} // namespace vdbslab::io_detail
