#include "TestSupport.h"

#include <array>
#include <cstdio>
#include <filesystem>
#include <random>
#include <sys/wait.h>

namespace fs = std::filesystem;

namespace vdbslab::test {

std::string sharedData(const std::string& relative)
{
    const fs::path p = fs::path(VDBSLAB_SHARED_DATA) / relative;
    return fs::exists(p) ? p.string() : std::string();
}

std::string outputPath(const std::string& name)
{
    static std::mt19937 rng(std::random_device{}());
    const fs::path dir = fs::path(VDBSLAB_TEST_OUTPUT) / ("t" + std::to_string(rng() % 1000000000));
    fs::create_directories(dir);
    return (dir / name).string();
}

std::string cliPath()
{
    return VDBSLAB_CLI;
}

CommandResult run(const std::string& commandLine)
{
    CommandResult result;
    FILE* pipe = ::popen((commandLine + " 2>&1").c_str(), "r");
    if (!pipe) return result;
    std::array<char, 4096> buffer{};
    size_t n;
    while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0)
        result.output.append(buffer.data(), n);
    const int status = ::pclose(pipe);
    result.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return result;
}

CommandResult runCli(const std::string& args)
{
    return run("'" + cliPath() + "' " + args);
}

bool fileExists(const std::string& path)
{
    return fs::exists(path);
}

int countFilesContaining(const std::string& dir, const std::string& needle)
{
    int count = 0;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec))
        count += entry.path().filename().string().find(needle) != std::string::npos;
    return count;
}

} // namespace vdbslab::test
