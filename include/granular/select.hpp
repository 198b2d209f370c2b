#pragma once
// std::max and std::min by value, for vectorised loops. std::max(a, b) selects between two
// references; in a '#pragma omp simd' reduction GCC 12 if-converts that select only with
// AVX-512's masked loads, so on an AVX2 target the whole loop stays scalar (measured on AMD
// Zen 3: the fused begin pass took 206 us per step instead of 88, together with the other two
// causes in docs/performance.md, ninth session). A select of values it vectorises. The same
// results as std::max / std::min for every input, NaN and signed zeros included (the same
// comparison, the same operand chosen).
#include <concepts>

namespace granular {

/// std::max(a, b) = (a < b) ? b : a, by value.
template <std::floating_point T>
[[gnu::always_inline]] constexpr T max_of(T a, T b) noexcept {
    return a < b ? b : a;
}
/// std::min(a, b) = (b < a) ? b : a, by value.
template <std::floating_point T>
[[gnu::always_inline]] constexpr T min_of(T a, T b) noexcept {
    return b < a ? b : a;
}

} // namespace granular
