#include <vdbslab/util/AtomicFile.h>

#include <vdbslab/util/Error.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <random>
#include <sys/statvfs.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace vdbslab {

namespace {

// A small fixed table of in-flight temporary files that a signal handler may unlink without
// allocating (std::filesystem is not async-signal-safe; unlink(2) is).
constexpr int kMaxPending = 16;
std::atomic<const char*> gPending[kMaxPending];

int registerPending(const char* path)
{
    for (int i = 0; i < kMaxPending; ++i) {
        const char* expected = nullptr;
        if (gPending[i].compare_exchange_strong(expected, path)) return i;
    }
    return -1;
}

void unregisterPending(int slot)
{
    if (slot >= 0) gPending[slot].store(nullptr);
}

std::string extensionOf(const fs::path& p)
{
    const std::string name = p.filename().string();
    for (const char* ext : {".nii.gz", ".tar.gz"})
        if (name.size() > std::strlen(ext) &&
            name.compare(name.size() - std::strlen(ext), std::string::npos, ext) == 0)
            return ext;
    return p.extension().string();
}

/// checkWritable without making a file: for writeAtomically, whose temporary file is that test.
void checkWritableTarget(const std::string& path)
{
    if (path.empty()) throw OutputError("(empty path)", "no output path given");
    const fs::path p(path);
    std::error_code ec;
    if (fs::is_directory(p, ec)) throw OutputError(path, "is a directory");
    const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
    if (!fs::is_directory(dir, ec)) throw OutputError(path, "folder " + dir.string() + " does not exist");
    if (::access(dir.c_str(), W_OK) != 0)
        throw OutputError(path, "folder " + dir.string() + " is not writable");
    if (fs::exists(p, ec)) {
        // The rename would replace a device or a pipe by a plain file (as root: /dev/full).
        if (!fs::is_regular_file(p, ec)) throw OutputError(path, "exists and is not a regular file");
        if (::access(p.c_str(), W_OK) != 0) throw OutputError(path, "file is not writable");
    }
}

} // namespace

void checkWritable(const std::string& path)
{
    checkWritableTarget(path);
    const fs::path p(path);
    const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
    // access() says yes for root in /proc or /sys, where no file can be made: make one.
    const fs::path probe = dir / (".vdbslab-probe-" + std::to_string(::getpid()) + "-" +
                                  std::to_string(std::random_device{}() % 1000000));
    const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0600);
    if (fd < 0) {
        const int err = errno;
        throw OutputError(path, "cannot create a file in " + dir.string() + ": " + std::strerror(err));
    }
    ::close(fd);
    ::unlink(probe.c_str());
}

void checkWrittenFile(const std::string& tempPath, const std::string& path)
{
    std::error_code ec;
    const std::uintmax_t bytes = fs::file_size(tempPath, ec);
    if (ec || bytes == 0) throw OutputError(path, "nothing was written");
    // Some writers (ITK's NIfTI and MetaImage, OpenImageIO's PNG) report no error when the device
    // fills up and leave a truncated file: a full file system after the write means it failed.
    struct statvfs fsStat;
    if (::statvfs(tempPath.c_str(), &fsStat) == 0 &&
        (::geteuid() == 0 ? fsStat.f_bfree : fsStat.f_bavail) == 0)
        throw OutputError(path, "no space left on the device (the file would be truncated)");
}

void checkFolderWritable(const std::string& path)
{
    if (path.empty()) throw OutputError("(empty path)", "no output folder given");
    std::error_code ec;
    fs::path p = fs::absolute(fs::path(path), ec);
    if (ec) throw OutputError(path, ec.message());
    if (fs::exists(p, ec) && !fs::is_directory(p, ec)) throw OutputError(path, "is a file, not a folder");
    // The nearest existing ancestor must be a folder we may write into.
    while (!fs::exists(p, ec) && p.has_parent_path() && p.parent_path() != p) p = p.parent_path();
    if (!fs::is_directory(p, ec)) throw OutputError(path, p.string() + " is not a folder");
    if (::access(p.c_str(), W_OK) != 0)
        throw OutputError(path, "cannot create the folder (" + p.string() + " is not writable)");
}

void makeOutputFolder(const std::string& path)
{
    checkFolderWritable(path);
    std::error_code ec;
    fs::create_directories(path, ec);
    if (!fs::is_directory(path, ec)) throw OutputError(path, "cannot create the folder");
}

void writeAtomically(const std::string& path, const std::function<void(const std::string&)>& write)
{
    checkWritableTarget(path); // no probe file: the temporary file is made next (once per frame written)
    const fs::path p(path);
    const std::string ext = extensionOf(p);
    std::random_device rd;
    const std::string stem = p.filename().string().substr(0, p.filename().string().size() - ext.size());
    const fs::path temp =
        (p.has_parent_path() ? p.parent_path() : fs::path(".")) /
        ("." + stem + ".tmp" + std::to_string(::getpid()) + "-" + std::to_string(rd() % 100000) + ext);
    const std::string tempPath = temp.string();
    const int slot = registerPending(tempPath.c_str());
    try {
        write(tempPath);
        checkWrittenFile(tempPath, path);
        std::error_code ec;
        fs::rename(temp, p, ec);
        if (ec) throw OutputError(path, ec.message());
    } catch (...) {
        std::error_code ec;
        fs::remove(temp, ec);
        unregisterPending(slot);
        throw;
    }
    unregisterPending(slot);
}

bool sameFile(const std::string& a, const std::string& b)
{
    if (a.empty() || b.empty()) return false;
    std::error_code ec;
    if (fs::exists(a, ec) && fs::exists(b, ec)) return fs::equivalent(a, b, ec);
    const fs::path ca = fs::weakly_canonical(a, ec);
    if (ec) return false;
    const fs::path cb = fs::weakly_canonical(b, ec);
    return !ec && ca == cb;
}

void removePendingTemporaryFiles()
{
    for (auto& entry : gPending) {
        if (const char* p = entry.load()) ::unlink(p);
    }
}

} // namespace vdbslab
