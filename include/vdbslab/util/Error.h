// vdbslab: errors reported at the API boundary.
//
// Every error carries one line that names the file (or object) and the cause, so the CLI can print
// it as is. The class tells the caller what kind of failure it was (and the CLI's exit code).
#pragma once

#include <stdexcept>
#include <string>

namespace vdbslab {

/// Base of every exception vdbslab throws.
class Error : public std::runtime_error
{
public:
    explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// An input file or folder is missing, unreadable, corrupt or describes something impossible.
class InputError : public Error
{
public:
    InputError(const std::string& path, const std::string& cause);
};

/// An output could not be written (unwritable folder, path is a directory, disk full, ...).
class OutputError : public Error
{
public:
    OutputError(const std::string& path, const std::string& cause);
};

/// A request exceeds a configured resource budget (e.g. a volume larger than the memory budget).
class ResourceError : public Error
{
public:
    using Error::Error;
};

/// The input was valid but the operation found nothing to work with (e.g. no lumen segmented).
class EmptyResultError : public Error
{
public:
    using Error::Error;
};

/// A long operation was cancelled through its interrupter.
class InterruptedError : public Error
{
public:
    InterruptedError() : Error("interrupted") {}
};

} // namespace vdbslab
