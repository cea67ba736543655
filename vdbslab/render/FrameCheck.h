// vdbslab (internal): the renderers' output invariant as a check in debug and sanitizer builds
// (VDBSLAB_CHECK_FRAMES, set by CMake for those), free in release builds. A frame breaking it is
// an internal error, reported as such rather than written out as garbage.
#pragma once

#include <vdbslab/render/Image.h>
#include <vdbslab/util/Error.h>

#include <string>

namespace vdbslab::render_detail {

inline void checkFrame([[maybe_unused]] const Image& image, [[maybe_unused]] const char* renderer)
{
#if !defined(NDEBUG) || defined(VDBSLAB_CHECK_FRAMES)
    if (!isValidFrame(image))
        throw Error(std::string(renderer) +
                    ": internal error: the frame holds NaN, infinite or out-of-range values");
#endif
}

} // namespace vdbslab::render_detail
