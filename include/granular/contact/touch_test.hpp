#pragma once
// The touch test of the pair loop: which pairs of the neighbour list overlap now. Most listed
// pairs do not (93 % in the shared flowing state: 1 315 of 19 093 touch), so the simulator
// runs this cheap test over all of them and the contact law over the touching ones only.
//
// touching[k] = 1 when |x_i - x_j|^2 < (r_i + r_j)^2 for pair k = (first[k], second[k]), the
// difference taken as the minimum image on the periodic axes (bit a of Periodic: axis a;
// wrapped_difference, domain.hpp), the sum of squares left to right; else 0. A pair exactly
// at contact (|x_i - x_j| = r_i + r_j) does not touch, nor does one with a NaN coordinate.
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "granular/contact/lanes_x4.hpp"
#include "granular/contact/pair_contact.hpp"
#include "granular/domain.hpp"

namespace granular {

/// Pair k's squared centre distance (minimum image on the periodic axes, the sum of squares
/// left to right) and the sum of its radii: what every touch test compares.
template <unsigned Periodic, class Parameters>
[[gnu::always_inline]] inline void pair_separation(const PairView<Parameters>& v, std::size_t k, double& distance2,
                                                   double& radius_sum) noexcept {
    const std::size_t i = v.first[k], j = v.second[k];
    const double dx = wrapped_difference<(Periodic & 1u) != 0>(v.x[i] - v.x[j], v.period[0], v.half_period[0]);
    const double dy = wrapped_difference<(Periodic & 2u) != 0>(v.y[i] - v.y[j], v.period[1], v.half_period[1]);
    const double dz = wrapped_difference<(Periodic & 4u) != 0>(v.z[i] - v.z[j], v.period[2], v.half_period[2]);
    distance2 = dx * dx + dy * dy + dz * dz;
    radius_sum = v.radius[i] + v.radius[j];
}

/// The touch test for pairs [begin, end), one pair at a time.
template <unsigned Periodic, class Parameters>
void mark_touching_scalar(const PairView<Parameters>& v, std::size_t begin, std::size_t end,
                          std::uint8_t* __restrict touching) noexcept {
    for (std::size_t k = begin; k < end; ++k) {
        double d2 = 0.0, rsum = 0.0;
        pair_separation<Periodic>(v, k, d2, rsum);
        touching[k] = static_cast<std::uint8_t>(d2 < rsum * rsum);
    }
}

/// The touch test for the listed pairs only, k = listed[0], ..., listed[count - 1]: touching[k]
/// as mark_touching_scalar; the other flags are left as they are (the near list's steps:
/// SimulationOptions::near_pair_gap).
template <unsigned Periodic, class Parameters>
void mark_touching_listed(const PairView<Parameters>& v, const std::uint32_t* listed, std::size_t count,
                          std::uint8_t* __restrict touching) noexcept {
    for (std::size_t q = 0; q < count; ++q) {
        const std::size_t k = listed[q];
        double d2 = 0.0, rsum = 0.0;
        pair_separation<Periodic>(v, k, d2, rsum);
        touching[k] = static_cast<std::uint8_t>(d2 < rsum * rsum);
    }
}

/// The touch test for pairs [begin, end) as mark_touching_scalar, and the near list: the
/// indices k of the pairs closer than `gap` [D] from surface to surface (|x_i - x_j|^2 <
/// (r_i + r_j + gap)^2) go to near[0], near[1], ... in increasing order; returns how many
/// (near has room for end - begin).
template <unsigned Periodic, class Parameters>
std::size_t mark_touching_and_near(const PairView<Parameters>& v, std::size_t begin, std::size_t end, double gap,
                                   std::uint8_t* __restrict touching, std::uint32_t* __restrict near) noexcept {
    std::size_t count = 0;
    for (std::size_t k = begin; k < end; ++k) {
        double d2 = 0.0, rsum = 0.0;
        pair_separation<Periodic>(v, k, d2, rsum);
        touching[k] = static_cast<std::uint8_t>(d2 < rsum * rsum);
        const double reach = rsum + gap;
        near[count] = static_cast<std::uint32_t>(k);
        count += d2 < reach * reach ? 1u : 0u;
    }
    return count;
}

#if defined(__AVX2__)
/// The touch test for pairs [begin, end) in AVX2 lanes, eight pairs a turn as two groups of four
/// (the rest one at a time): the scalar test's operations in its order, so the same flags. Each
/// lane is filled by four scalar loads (detail_x4::gather). On the Zen 3 VM of the tenth
/// session: 1.5-1.8x the scalar loop over the shared state's list in cache
/// (micro_contact_kernel); a '#pragma omp simd' loop with AVX2 gather instructions was slower
/// than the scalar one there (docs/performance.md). Not measured on AVX-512 machines, which
/// take it too.
template <unsigned Periodic, class Parameters>
void mark_touching_x4(const PairView<Parameters>& v, std::size_t begin, std::size_t end,
                      std::uint8_t* __restrict touching) noexcept {
    using namespace detail_x4;
    const double *x = v.x, *y = v.y, *z = v.z, *rad = v.radius;
    const auto *first = v.first, *second = v.second;
    // the four lanes' flags (a 4-bit movemask) as four bytes 0 / 1, in memory order
    static constexpr std::uint32_t bytes_of[16] = {
        0x00000000u, 0x00000001u, 0x00000100u, 0x00000101u, 0x00010000u, 0x00010001u, 0x00010100u, 0x00010101u,
        0x01000000u, 0x01000001u, 0x01000100u, 0x01000101u, 0x01010000u, 0x01010001u, 0x01010100u, 0x01010101u};
    static_assert(std::endian::native == std::endian::little, "x86 stores the flags' bytes little-endian");
    auto group = [&](std::size_t k) noexcept {
        const std::uint32_t *i = first + k, *j = second + k;
        const __m256d dx = wrap<(Periodic & 1u) != 0>(_mm256_sub_pd(gather(x, i), gather(x, j)), v.period[0], v.half_period[0]);
        const __m256d dy = wrap<(Periodic & 2u) != 0>(_mm256_sub_pd(gather(y, i), gather(y, j)), v.period[1], v.half_period[1]);
        const __m256d dz = wrap<(Periodic & 4u) != 0>(_mm256_sub_pd(gather(z, i), gather(z, j)), v.period[2], v.half_period[2]);
        const __m256d rsum = _mm256_add_pd(gather(rad, i), gather(rad, j));
        const __m256d r2 = dot(dx, dy, dz, dx, dy, dz);
        return _mm256_movemask_pd(_mm256_cmp_pd(r2, _mm256_mul_pd(rsum, rsum), _CMP_LT_OQ));
    };
    std::size_t k = begin;
    for (; k + 8 <= end; k += 8) {
        const std::uint64_t flags = bytes_of[group(k)] | (std::uint64_t{bytes_of[group(k + 4)]} << 32);
        std::memcpy(touching + k, &flags, sizeof flags);
    }
    mark_touching_scalar<Periodic>(v, k, end, touching);
}
#endif

#if defined(__AVX2__)
/// mark_touching_listed in AVX2 lanes, four listed pairs a group (the rest one at a time): the
/// same operations in the same order as the scalar test, so the same flags.
template <unsigned Periodic, class Parameters>
void mark_touching_listed_x4(const PairView<Parameters>& v, const std::uint32_t* listed, std::size_t count,
                             std::uint8_t* __restrict touching) noexcept {
    using namespace detail_x4;
    const double *x = v.x, *y = v.y, *z = v.z, *rad = v.radius;
    std::size_t q = 0;
    for (; q + 4 <= count; q += 4) {
        const std::uint32_t* k = listed + q;
        const std::uint32_t i[4] = {v.first[k[0]], v.first[k[1]], v.first[k[2]], v.first[k[3]]};
        const std::uint32_t j[4] = {v.second[k[0]], v.second[k[1]], v.second[k[2]], v.second[k[3]]};
        const __m256d dx = wrap<(Periodic & 1u) != 0>(_mm256_sub_pd(gather(x, i), gather(x, j)), v.period[0], v.half_period[0]);
        const __m256d dy = wrap<(Periodic & 2u) != 0>(_mm256_sub_pd(gather(y, i), gather(y, j)), v.period[1], v.half_period[1]);
        const __m256d dz = wrap<(Periodic & 4u) != 0>(_mm256_sub_pd(gather(z, i), gather(z, j)), v.period[2], v.half_period[2]);
        const __m256d rsum = _mm256_add_pd(gather(rad, i), gather(rad, j));
        const __m256d r2 = dot(dx, dy, dz, dx, dy, dz);
        const int m = _mm256_movemask_pd(_mm256_cmp_pd(r2, _mm256_mul_pd(rsum, rsum), _CMP_LT_OQ));
        for (int u = 0; u < 4; ++u) touching[k[u]] = static_cast<std::uint8_t>((m >> u) & 1);
    }
    mark_touching_listed<Periodic>(v, listed + q, count - q, touching);
}
#endif

/// The listed pairs' touch test the simulator runs: in AVX2 lanes where the target has them.
template <unsigned Periodic, class Parameters>
[[gnu::always_inline]] inline void mark_touching_listed_pairs(const PairView<Parameters>& v, const std::uint32_t* listed,
                                                              std::size_t count, std::uint8_t* touching) noexcept {
#if defined(__AVX2__)
    mark_touching_listed_x4<Periodic>(v, listed, count, touching);
#else
    mark_touching_listed<Periodic>(v, listed, count, touching);
#endif
}

/// The touch test the simulator's pair loop runs: in AVX2 lanes where the target has them.
template <unsigned Periodic, class Parameters>
[[gnu::always_inline]] inline void mark_touching(const PairView<Parameters>& v, std::size_t begin, std::size_t end,
                                                 std::uint8_t* touching) noexcept {
#if defined(__AVX2__)
    mark_touching_x4<Periodic>(v, begin, end, touching);
#else
    mark_touching_scalar<Periodic>(v, begin, end, touching);
#endif
}

} // namespace granular
