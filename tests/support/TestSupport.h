// Shared helpers for vdbslab's tests: paths to data and the CLI, running commands, temp files.
#pragma once

#include <string>

namespace vdbslab::test {

/// `../shared/data/<relative>` (the real data sets); empty when that folder is missing.
std::string sharedData(const std::string& relative);
/// A fresh path under the test output folder (the file itself does not exist).
std::string outputPath(const std::string& name);
/// Path of the built vdbslab command.
std::string cliPath();

struct CommandResult
{
    int exitCode = -1;
    std::string output; ///< stdout and stderr together
};
/// Runs a shell command line and captures its output.
CommandResult run(const std::string& commandLine);
/// Runs `vdbslab <args>`.
CommandResult runCli(const std::string& args);

bool fileExists(const std::string& path);
/// Names of files in `dir` (non-recursive) whose name contains `needle`.
int countFilesContaining(const std::string& dir, const std::string& needle);

} // namespace vdbslab::test
