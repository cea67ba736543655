// vdbslab: atomic file output.
//
// Every file we write goes to a temporary name in the same folder and is renamed over the target
// only when complete, so an error or an interrupt never leaves a partial output file.
#pragma once

#include <functional>
#include <string>

namespace vdbslab {

/// Checks that `path` can be written (its folder exists and a file can be made there, it is not a
/// directory, a device or a pipe), throwing OutputError otherwise. Called before expensive work
/// so failures come early.
void checkWritable(const std::string& path);

/// Checks a finished temporary file `tempPath` for `path` before it is renamed: OutputError when
/// it is empty, or when the file system is full after it (the writer's data were likely cut off:
/// some third-party writers report no error then).
void checkWrittenFile(const std::string& tempPath, const std::string& path);

/// Checks that folder `path` is a writable folder, or can be made: its nearest existing ancestor
/// is a writable folder. Creates nothing (commands check before their work and make the folder
/// only once their input has been read, so a failure leaves no empty folder behind).
void checkFolderWritable(const std::string& path);

/// Creates folder `path` and its missing parents (nothing if it exists); OutputError if it cannot.
void makeOutputFolder(const std::string& path);

/// Calls `write(tempPath)` and then renames the temporary file to `path`; on any exception the
/// temporary file is removed and the exception is rethrown (I/O failures as OutputError).
/// The temporary name keeps the final extension (some writers choose the format by it).
void writeAtomically(const std::string& path, const std::function<void(const std::string& tempPath)>& write);

/// True when `a` and `b` name one file: the same file where both exist, else the same path once
/// made absolute and normalised (symbolic links of the existing part resolved). For refusing an
/// output that would be written over an input or another output.
bool sameFile(const std::string& a, const std::string& b);

/// Removes every temporary file still registered (for signal handlers: async-signal-safe).
void removePendingTemporaryFiles();

} // namespace vdbslab
