// vdbslab (internal): body(i) for i in [0, n), on TBB's threads or, with `threaded` false, in
// order on the calling thread (the `threaded` flag every long operation takes). For bodies whose
// indices are independent: the results do not depend on the split.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cstddef>

namespace vdbslab::util_detail {

template <typename Body> void forEachIndex(bool threaded, std::size_t n, const Body& body)
{
    if (threaded)
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                              for (std::size_t i = r.begin(); i != r.end(); ++i) body(i);
                          });
    else
        for (std::size_t i = 0; i < n; ++i) body(i);
}

} // namespace vdbslab::util_detail
