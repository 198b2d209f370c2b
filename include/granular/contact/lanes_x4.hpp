#pragma once
// Four double lanes in AVX2 registers: the operations that the four-lane kernels
// (linear_spring_dashpot_x4.hpp, touch_test.hpp) build from, each the scalar code's IEEE
// operation or selection with its NaN and signed-zero behaviour, so that a lane gives the
// scalar result's bits.
#include <array>
#include <cstdint>

#if defined(__AVX2__)
#include <immintrin.h>
#endif

namespace granular {

#if defined(__AVX2__)
namespace detail_x4 {
/// a where the mask lane is clear, b where it is set (the mask: all ones or all zeros per lane).
[[gnu::always_inline]] inline __m256d select(__m256d mask, __m256d a, __m256d b) noexcept {
    return _mm256_blendv_pd(a, b, mask);
}
/// wrapped_difference of domain.hpp on four lanes: d -= d > L/2 ? L : 0; d += d < -L/2 ? L : 0.
template <bool Periodic>
[[gnu::always_inline]] inline __m256d wrap(__m256d d, double period, double half) noexcept {
    if constexpr (Periodic) {
        const __m256d p = _mm256_set1_pd(period);
        d = _mm256_sub_pd(d, _mm256_and_pd(_mm256_cmp_pd(d, _mm256_set1_pd(half), _CMP_GT_OQ), p));
        d = _mm256_add_pd(d, _mm256_and_pd(_mm256_cmp_pd(d, _mm256_set1_pd(-half), _CMP_LT_OQ), p));
    }
    return d;
}
// The "gathers" are four scalar loads put into one register, not the AVX2 gather
// instructions: on the AMD Zen 3 VM of the tenth session (docs/performance.md) the kernel ran
// 1.1-1.9x faster so (micro_contact_kernel, pair_contact_x4), and Intel's gathers are slow
// under the Gather Data Sampling mitigation. The same values reach the lanes either way.
/// The four 32-bit indices of a register, lane 0 first.
[[gnu::always_inline]] inline std::array<std::uint32_t, 4> indices_of(__m128i index) noexcept {
    return {static_cast<std::uint32_t>(_mm_cvtsi128_si32(index)), static_cast<std::uint32_t>(_mm_extract_epi32(index, 1)),
            static_cast<std::uint32_t>(_mm_extract_epi32(index, 2)), static_cast<std::uint32_t>(_mm_extract_epi32(index, 3))};
}
/// a[index[0..3]] (the indices in memory).
[[gnu::always_inline]] inline __m256d gather(const double* a, const std::uint32_t* index) noexcept {
    return _mm256_set_pd(a[index[3]], a[index[2]], a[index[1]], a[index[0]]);
}
/// a[index lanes 0..3].
[[gnu::always_inline]] inline __m256d gather(const double* a, __m128i index) noexcept {
    return gather(a, indices_of(index).data());
}
[[gnu::always_inline]] inline __m128i gather_int(const int* a, __m128i index) noexcept {
    const auto q = indices_of(index);
    return _mm_set_epi32(a[q[3]], a[q[2]], a[q[1]], a[q[0]]);
}
/// a.x b.x + a.y b.y + a.z b.z, left to right (vec3.hpp dot).
[[gnu::always_inline]] inline __m256d dot(__m256d ax, __m256d ay, __m256d az, __m256d bx, __m256d by,
                                          __m256d bz) noexcept {
    return _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(ax, bx), _mm256_mul_pd(ay, by)), _mm256_mul_pd(az, bz));
}
/// (a x b) components (vec3.hpp cross).
[[gnu::always_inline]] inline void cross(__m256d ax, __m256d ay, __m256d az, __m256d bx, __m256d by, __m256d bz,
                                         __m256d& cx, __m256d& cy, __m256d& cz) noexcept {
    cx = _mm256_sub_pd(_mm256_mul_pd(ay, bz), _mm256_mul_pd(az, by));
    cy = _mm256_sub_pd(_mm256_mul_pd(az, bx), _mm256_mul_pd(ax, bz));
    cz = _mm256_sub_pd(_mm256_mul_pd(ax, by), _mm256_mul_pd(ay, bx));
}
/// -a, as the scalar unary minus (the sign bit flipped).
[[gnu::always_inline]] inline __m256d flip_sign(__m256d a) noexcept { return _mm256_xor_pd(a, _mm256_set1_pd(-0.0)); }
/// std::max(a, b) = (a < b) ? b : a.
[[gnu::always_inline]] inline __m256d max(__m256d a, __m256d b) noexcept {
    return select(_mm256_cmp_pd(a, b, _CMP_LT_OQ), a, b);
}
/// std::min(a, b) = (b < a) ? b : a.
[[gnu::always_inline]] inline __m256d min(__m256d a, __m256d b) noexcept {
    return select(_mm256_cmp_pd(b, a, _CMP_LT_OQ), a, b);
}
} // namespace detail_x4
#endif

} // namespace granular
