// vdbslab command: what every subcommand shares (exit codes, progress, errors, signals).
#pragma once

#include <vdbslab/util/Interrupt.h>

#include <CLI/CLI.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <ostream>
#include <string>
#include <vector>

namespace vdbslab::cli {

/// Exit codes (documented in docs/cli.md).
enum ExitCode : int {
    kOk = 0,
    kInternalError = 1,
    kUsage = 2,
    kBadInput = 3,
    kCannotWrite = 4,
    kOverBudget = 5,
    kEmptyResult = 6,
    kInterrupted = 130,
};

struct Context
{
    bool quiet = false;
    int exitCode = kOk;
};

/// A subcommand adds itself to the app and, when chosen, runs and sets ctx.exitCode.
using CommandFactory = void (*)(CLI::App& app, Context& ctx);
void addConvertCommand(CLI::App& app, Context& ctx);
void addInfoCommand(CLI::App& app, Context& ctx);
void addPhantomCommand(CLI::App& app, Context& ctx);
void addCenterlineCommand(CLI::App& app, Context& ctx);
void addSlabsCommand(CLI::App& app, Context& ctx);
void addRenderCommand(CLI::App& app, Context& ctx);
void addFlythroughCommand(CLI::App& app, Context& ctx);
void addBenchCommand(CLI::App& app, Context& ctx);

/// Progress on stderr (only when stderr is a terminal and not --quiet); stops on Ctrl-C.
class Progress : public Interrupter
{
public:
    explicit Progress(const Context& ctx);
    void start(const char* name = nullptr) override;
    void end() override;
    bool wasInterrupted(int percent = -1) override;

private:
    bool mShow = false;
    std::string mName;
    int mLastPercent = -1;
};

/// Installs SIGINT/SIGTERM handlers that set a flag the Progress interrupter reports; a second
/// signal removes pending temporary files and exits at once.
void installSignalHandlers();
bool interruptRequested();

/// Our own messages go to the process's original stderr. Third-party libraries (ITK's MetaIO,
/// GDCM, OpenJPEG) print diagnostics straight to file descriptor 2, which would break the
/// one-line error contract, so fd 2 is pointed at /dev/null unless `verbose`.
void routeLibraryDiagnostics(bool verbose);
/// The original stderr (use instead of std::cerr in commands).
std::ostream& err();
/// True when the original stderr is a terminal.
bool errIsTerminal();

/// Informational output on stderr unless --quiet.
void note(const Context& ctx, const std::string& line);

/// Parses "x,y,z" into three numbers (CLI11 validator-friendly).
bool parseTriple(const std::string& text, double out[3]);

/// Validator of a finite number in [lo, hi] for floating-point options. CLI::Range lets "nan"
/// through (every comparison with NaN is false), which then reached the library as an internal
/// error; this one refuses NaN and infinities as usage errors and prints its bounds compactly.
CLI::Validator finiteRange(double lo, double hi);
/// A --memory-budget in GiB as bytes.
inline std::uint64_t gibToBytes(double gib)
{
    return std::uint64_t(gib * 1024.0 * 1024.0 * 1024.0);
}

/// What a command that writes into a folder undoes when it fails (a bad input, a full disk,
/// Ctrl-C): the files it wrote, and the folders it made when they are left empty, so no half
/// report nor half fly-through stays behind. Call makeFolder() instead of makeOutputFolder(),
/// wrote() after each file, and done() on success.
class UndoOnFailure
{
public:
    UndoOnFailure() = default;
    UndoOnFailure(const UndoOnFailure&) = delete;
    UndoOnFailure& operator=(const UndoOnFailure&) = delete;
    ~UndoOnFailure();
    void makeFolder(const std::string& path); ///< makeOutputFolder, noting the folders it makes
    void wrote(const std::string& path) { mWritten.push_back(path); }
    void done() { mDone = true; }

private:
    std::vector<std::string> mMadeFolders; // deepest first
    std::vector<std::string> mWritten;
    bool mDone = false;
};

/// Validator of a transfer function: a preset's name or a .json file (read by the command:
/// loadTransferFunction, whose errors name the file).
CLI::Validator transferFunctionName();

/// OutputError when an output names the same file as an input or an earlier output (empty paths
/// are skipped): `centerline a.vdb --json a.vdb` replaced the asset by JSON, `render -o f.png
/// --depth f.png` the colour image by the depth. (--store, which rewrites the asset, is meant.)
void checkOutputsDistinct(const std::vector<std::string>& inputs, const std::vector<std::string>& outputs);

/// Wall clock in seconds since `start`.
double secondsSince(std::chrono::steady_clock::time_point start);

} // namespace vdbslab::cli
