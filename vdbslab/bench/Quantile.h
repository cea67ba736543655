// vdbslab (internal): the bench's order statistic, shared by its runner and its report files.
#pragma once

#include <algorithm>
#include <vector>

namespace vdbslab::bench_detail {

/// The q-quantile (0: min, 1: max) by the nearest rank; 0 for no values.
inline double quantile(std::vector<double> v, double q)
{
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, std::size_t(q * double(v.size() - 1) + 0.5))];
}

} // namespace vdbslab::bench_detail
