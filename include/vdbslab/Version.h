// vdbslab: library version.
#pragma once

namespace vdbslab {

/// The library's version, e.g. "0.1.0" (also written into every asset).
const char* version();

} // namespace vdbslab
