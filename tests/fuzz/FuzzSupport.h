// Shared pieces of the libFuzzer targets (docs/reliability.md): a per-process scratch folder, the
// fuzzed bytes written to a file there, and the one rule every target checks.
//
// The rule: a reader given any bytes either returns a valid result or throws vdbslab::Error (the
// API's documented failure, one line naming the file and the cause). Anything else - a crash, a
// sanitizer report, another exception type, a hang or an allocation beyond libFuzzer's RSS limit -
// is a finding. So the targets catch vdbslab::Error only and let everything else escape.
#pragma once

#include <vdbslab/util/Error.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

namespace vdbslab::fuzz {

/// A scratch folder of this process (libFuzzer's -fork/-jobs run several processes side by side).
/// Removed when the process exits normally.
inline const std::filesystem::path& scratchDir()
{
    struct Scratch
    {
        std::filesystem::path path;
        Scratch()
        {
            const char* tmp = std::getenv("TMPDIR");
            path = std::filesystem::path(tmp && *tmp ? tmp : "/tmp") /
                   ("vdbslab-fuzz-" + std::to_string(::getpid()));
            std::filesystem::create_directories(path);
        }
        ~Scratch()
        {
            std::error_code ec;
            std::filesystem::remove_all(path, ec);
        }
    };
    static const Scratch scratch;
    return scratch.path;
}

/// Writes `data` to `path` (replacing it).
inline void writeBytes(const std::filesystem::path& path, const std::uint8_t* data, std::size_t size)
{
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
}

/// Runs `f`, accepting vdbslab::Error as the documented failure.
template <class F> void expectValidOrError(F&& f)
{
    try {
        f();
    } catch (const vdbslab::Error&) {
    }
}

/// The readers' memory budget in the targets: small, so a header that declares a huge volume is
/// refused by the budget check (which is what we test) instead of hitting libFuzzer's RSS limit.
constexpr std::uint64_t kFuzzMemoryBudget = std::uint64_t(64) << 20;

} // namespace vdbslab::fuzz
