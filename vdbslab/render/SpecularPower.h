// vdbslab (internal): the specular power x^n of the headlight, one definition for the reference
// caster (RayContext.h) and the CPU compositor's deferred shading (CpuCompositor.cpp).
#pragma once

namespace vdbslab::render_detail {

/// True when x^n is computed by binary powering: integral n in [0, 256] (the presets' 24). Exact
/// to the last bit between the caster and the compositor, and a few multiplications instead of
/// powf; other exponents use std::pow.
inline bool integralShininess(float n)
{
    return n >= 0.0f && n <= 256.0f && float(int(n)) == n;
}

/// x^n by binary powering, `one` the 1 of T (float, or a vector of floats lane by lane).
template <class T> T binaryPower(T x, unsigned n, T one)
{
    T result = one, base = x;
    for (unsigned e = n; e; e >>= 1, base *= base)
        if (e & 1) result *= base;
    return result;
}

} // namespace vdbslab::render_detail
