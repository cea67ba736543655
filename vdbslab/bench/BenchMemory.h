// vdbslab (internal): the bench's memory plan. Its rows render side by side, frame by frame, so
// that their times share the machine's load; but every slab row keeps its caches over the whole
// path, filled up to their budgets (an LRU keeps stale images until it is full), and 56 rows of
// `--sweep all` on a real colon held over 16 GiB. So the rows run in passes along the path, as
// many side by side as the memory budget holds, each pass rendering the reference again.
#pragma once

#include <vdbslab/render/SlabRenderer.h>

#include <cstdint>
#include <vector>

namespace vdbslab::bench_detail {

/// A "Key:" line of a /proc file in kB (e.g. /proc/self/status "VmHWM:", /proc/meminfo
/// "MemAvailable:"), in bytes; 0 where there is none.
std::uint64_t procBytes(const char* file, const char* key);

/// The most a slab row's caches can hold: the L2 host cache, and with the texture cache its mesh
/// cache and (any compositor but the CPU one) its GL texture cache, each of textureCacheBytes.
std::uint64_t cacheBoundBytes(const SlabRenderOptions& options);

/// Rows (in order, never reordered: a disk-reading row follows the row that fills its database)
/// packed into passes whose cache bounds sum to at most `budget` and whose frames (`frameBytes`,
/// per row; none where shorter) to at most `frameBudget`; a row over a budget alone runs in a
/// pass of its own, and rows bounded by 0 (reference rows) join the current pass as far as their
/// frames fit. A budget of 0 means no limit: one pass.
std::vector<std::vector<std::size_t>> packPasses(const std::vector<std::uint64_t>& bounds,
                                                 std::uint64_t budget,
                                                 const std::vector<std::uint64_t>& frameBytes = {},
                                                 std::uint64_t frameBudget = 0);

} // namespace vdbslab::bench_detail
