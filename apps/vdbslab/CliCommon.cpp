#include "CliCommon.h"

#include <vdbslab/render/TransferFunctionFile.h>
#include <vdbslab/util/AtomicFile.h>

#include <ext/stdio_filebuf.h>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fcntl.h>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>
#include <unistd.h>

namespace vdbslab::cli {

namespace {
volatile std::sig_atomic_t gSignals = 0;

extern "C" void onSignal(int sig)
{
    if (gSignals++ > 0) {
        removePendingTemporaryFiles();
        std::_Exit(128 + sig);
    }
}
} // namespace

namespace {
int gErrFd = STDERR_FILENO;
std::unique_ptr<__gnu_cxx::stdio_filebuf<char>> gErrBuf;
std::unique_ptr<std::ostream> gErr;
} // namespace

void routeLibraryDiagnostics(bool verbose)
{
    if (verbose || gErr) return;
    const int saved = ::dup(STDERR_FILENO);
    const int null = ::open("/dev/null", O_WRONLY);
    if (saved < 0 || null < 0) return;
    std::fflush(stderr);
    std::cerr.flush();
    gErrFd = saved;
    gErrBuf = std::make_unique<__gnu_cxx::stdio_filebuf<char>>(saved, std::ios::out, 1);
    gErr = std::make_unique<std::ostream>(gErrBuf.get());
    gErr->setf(std::ios::unitbuf);
    ::dup2(null, STDERR_FILENO);
    ::close(null);
}

std::ostream& err()
{
    return gErr ? *gErr : std::cerr;
}

bool errIsTerminal()
{
    return ::isatty(gErrFd);
}

void installSignalHandlers()
{
    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);
}

bool interruptRequested()
{
    return gSignals > 0;
}

Progress::Progress(const Context& ctx) : mShow(!ctx.quiet && errIsTerminal()) {}

void Progress::start(const char* name)
{
    mName = name ? name : "";
    mLastPercent = -1;
}

void Progress::end()
{
    if (mShow && mLastPercent >= 0) err() << '\r' << mName << ": done" << std::string(30, ' ') << '\n';
    mLastPercent = -1;
}

bool Progress::wasInterrupted(int percent)
{
    if (mShow && percent >= 0 && percent != mLastPercent) {
        mLastPercent = percent;
        err() << '\r' << mName << ": " << percent << " %   " << std::flush;
    }
    return interruptRequested();
}

void note(const Context& ctx, const std::string& line)
{
    if (!ctx.quiet) err() << line << '\n';
}

bool parseTriple(const std::string& text, double out[3])
{
    std::istringstream s(text);
    char c1 = 0, c2 = 0;
    if (!(s >> out[0] >> c1 >> out[1] >> c2 >> out[2]) || c1 != ',' || c2 != ',') return false;
    s >> std::ws;
    return s.eof();
}

CLI::Validator finiteRange(double lo, double hi)
{
    std::ostringstream desc;
    desc << "FLOAT in [" << lo << " - " << hi << "]";
    return CLI::Validator(
        [lo, hi](std::string& text) -> std::string {
            char* end = nullptr;
            const double v = std::strtod(text.c_str(), &end);
            if (end == text.c_str() || *end != '\0' || !std::isfinite(v))
                return "expected a finite number, got '" + text + "'";
            if (v < lo || v > hi) {
                std::ostringstream m;
                m << "value " << text << " is not in [" << lo << ", " << hi << "]";
                return m.str();
            }
            return std::string();
        },
        desc.str());
}

void UndoOnFailure::makeFolder(const std::string& path)
{
    std::error_code e;
    for (std::filesystem::path p = std::filesystem::absolute(path, e);
         !e && !std::filesystem::exists(p, e) && p.has_parent_path() && p != p.parent_path();
         p = p.parent_path())
        mMadeFolders.push_back(p.string());
    makeOutputFolder(path);
}

UndoOnFailure::~UndoOnFailure()
{
    if (mDone) return;
    std::error_code e;
    for (const std::string& f : mWritten) std::filesystem::remove(f, e);
    for (const std::string& d : mMadeFolders)
        if (std::filesystem::is_empty(d, e)) std::filesystem::remove(d, e);
}

CLI::Validator transferFunctionName()
{
    return CLI::Validator(
        [](std::string& text) -> std::string {
            return namesTransferFunction(text)
                       ? std::string()
                       : "'" + text + "' is neither a preset (ctc, soft-tissue) nor a .json file";
        },
        "PRESET|FILE.json");
}

void checkOutputsDistinct(const std::vector<std::string>& inputs, const std::vector<std::string>& outputs)
{
    for (std::size_t o = 0; o < outputs.size(); ++o) {
        for (const std::string& in : inputs)
            if (sameFile(outputs[o], in))
                throw OutputError(outputs[o], "is also an input: refusing to write over it");
        for (std::size_t e = 0; e < o; ++e)
            if (sameFile(outputs[o], outputs[e]))
                throw OutputError(outputs[o], "is given for two outputs: one would overwrite the other");
    }
}

double secondsSince(std::chrono::steady_clock::time_point start)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

} // namespace vdbslab::cli
