#include <vdbslab/Version.h>

namespace vdbslab {

const char* version()
{
    return VDBSLAB_VERSION_STRING;
}

} // namespace vdbslab
