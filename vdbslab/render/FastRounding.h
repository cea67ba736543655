// vdbslab (internal): std::floor and std::ceil to integers for the ray caster's per-sample loops.
#pragma once

namespace vdbslab::render_detail {

/// std::floor and std::ceil for finite values well inside the integer range (positions and
/// lattice indices of clipped rays): the same values, without the libm calls that x86-64's
/// baseline (no SSE4.1 rounding) makes of them in the per-sample loops.
inline int floorToInt(double x)
{
    const int i = int(x);
    return i - (x < double(i) ? 1 : 0);
}
inline long ceilToLong(double x)
{
    const long i = long(x);
    return i + (x > double(i) ? 1 : 0);
}

} // namespace vdbslab::render_detail
