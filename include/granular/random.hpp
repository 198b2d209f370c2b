#pragma once
// Portable random numbers: std::mt19937_64 is fully specified by the standard, but the
// standard distributions are not, so the same seed would give different states on different
// standard libraries. These helpers map raw 64-bit draws to numbers the same way everywhere.
#include <cstdint>
#include <random>

namespace granular {

using random_engine = std::mt19937_64;

/// Uniform in [0, 1) with 53 random bits.
inline double uniform01(random_engine& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
/// Uniform in [a, b).
inline double uniform(random_engine& rng, double a, double b) { return a + (b - a) * uniform01(rng); }
/// Uniform integer in [0, n), n > 0 (rejection sampling, no modulo bias).
inline std::uint64_t uniform_index(random_engine& rng, std::uint64_t n) {
    const std::uint64_t limit = UINT64_MAX - UINT64_MAX % n;
    std::uint64_t r;
    do { r = rng(); } while (r >= limit);
    return r % n;
}
/// Fisher-Yates shuffle with uniform_index.
template <class Vec>
void shuffle(Vec& v, random_engine& rng) {
    for (std::size_t i = v.size(); i > 1; --i) {
        const auto j = static_cast<std::size_t>(uniform_index(rng, i));
        std::swap(v[i - 1], v[j]);
    }
}

} // namespace granular
