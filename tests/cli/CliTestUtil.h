// Helpers for tests that run the vdbslab command.
#pragma once

#include "TestSupport.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

namespace vdbslab::test {

inline std::string quote(const std::string& s)
{
    return "'" + s + "'";
}

inline int countLines(const std::string& text)
{
    std::istringstream s(text);
    std::string line;
    int n = 0;
    while (std::getline(s, line)) n += !line.empty();
    return n;
}

/// Writes a MetaImage (.mha) with a hand-written header and `data` as its voxel bytes.
inline void writeMha(const std::string& path, const std::string& header, const std::string& data)
{
    std::ofstream f(path, std::ios::binary);
    f << header << "ElementDataFile = LOCAL\n" << data;
}

inline std::string readBytes(const std::string& path)
{
    std::ifstream f(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
}

inline void writeBytes(const std::string& path, const std::string& bytes)
{
    std::ofstream f(path, std::ios::binary);
    f << bytes;
}

} // namespace vdbslab::test
