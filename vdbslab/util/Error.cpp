#include <vdbslab/util/Error.h>

namespace vdbslab {

InputError::InputError(const std::string& path, const std::string& cause) : Error(path + ": " + cause) {}

OutputError::OutputError(const std::string& path, const std::string& cause)
    : Error(path + ": cannot write: " + cause)
{
}

} // namespace vdbslab
