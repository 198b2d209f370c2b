#pragma once
// The paper's contact law (LinearSpringDashpot; contact_law.hpp, linear_normal.hpp,
// coulomb_tangential.hpp) for four particle pairs at once, in AVX2 lanes: the kernel of
// linear_spring_dashpot_x8.hpp for machines with AVX2 but without AVX-512F (AMD Zen 1-3,
// Intel before Skylake-SP and most client cores). On a target with AVX-512F the simulator
// takes the eight-lane kernel; this one is compiled wherever AVX2 is, so that its test
// (tests/test_contact_x8.cpp) runs on both kinds of machine.
//
// Each lane performs the scalar kernel's IEEE operations in the scalar kernel's order (no
// fused multiply-add: the library builds with -ffp-contract=off; std::max / std::min / a
// conditional as compare-and-blend with the same NaN behaviour), so the results are the same
// bits as pair_contact (pair_contact.hpp) with LinearSpringDashpot.
#include <cstddef>
#include <algorithm>
#include <cstdint>
#include <limits>
#include <type_traits>

#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include "granular/contact/contact_law.hpp"
#include "granular/contact/lanes_x4.hpp"
#include "granular/contact/pair_contact.hpp"

namespace granular {

#if defined(__AVX2__)
/// Outputs and the spring of four contacts, one array of four per component.
struct ContactLanes4 {
    alignas(32) double spring[3][4];      ///< in: xi before the step; out: xi after  [D]
    alignas(32) double force[3][4];       ///< force on i  [m* g]
    alignas(32) double n_cross_ft[3][4];  ///< n x F_t (the torque on i is -r_i n x F_t)
};


/// Contacts of the particle pairs (first[q], second[q]), q = 0..3 (all touching; repeat the
/// last pair to fill a short batch). Reads and writes `lanes.spring`, writes the forces; the
/// largest overlap excess delta - f r_min is folded into `excess` lane by lane (std::max order).
template <unsigned Periodic>
[[gnu::always_inline]] inline void linear_spring_dashpot_x4(const PairView<LinearSpringDashpot::parameters>& v,
                                                           const std::uint32_t* first,
                                                           const std::uint32_t* second, ContactLanes4& lanes,
                                                           __m256d& excess) noexcept {
    using namespace detail_x4;
    using parameters = LinearSpringDashpot::parameters;
    static_assert(std::is_standard_layout_v<parameters> && sizeof(parameters) == 5 * sizeof(double),
                  "the parameter gather reads k_n, gamma_n, k_t, gamma_t, mu as five doubles");
    const __m128i i = _mm_loadu_si128(reinterpret_cast<const __m128i*>(first));
    const __m128i j = _mm_loadu_si128(reinterpret_cast<const __m128i*>(second));
    // geometry (Simulator::pair_contact)
    const __m256d dx = wrap<(Periodic & 1u) != 0>(_mm256_sub_pd(gather(v.x, i), gather(v.x, j)), v.period[0], v.half_period[0]);
    const __m256d dy = wrap<(Periodic & 2u) != 0>(_mm256_sub_pd(gather(v.y, i), gather(v.y, j)), v.period[1], v.half_period[1]);
    const __m256d dz = wrap<(Periodic & 4u) != 0>(_mm256_sub_pd(gather(v.z, i), gather(v.z, j)), v.period[2], v.half_period[2]);
    const __m256d r2 = dot(dx, dy, dz, dx, dy, dz);
    const __m256d ri = gather(v.radius, i), rj = gather(v.radius, j), rsum = _mm256_add_pd(ri, rj);
    const __m256d d = _mm256_sqrt_pd(r2);
    const __m256d inv_d = _mm256_div_pd(_mm256_set1_pd(1.0), d);
    const __m256d nx = _mm256_mul_pd(dx, inv_d), ny = _mm256_mul_pd(dy, inv_d), nz = _mm256_mul_pd(dz, inv_d);
    const __m256d wsx = _mm256_add_pd(_mm256_mul_pd(ri, gather(v.wx, i)), _mm256_mul_pd(rj, gather(v.wx, j)));
    const __m256d wsy = _mm256_add_pd(_mm256_mul_pd(ri, gather(v.wy, i)), _mm256_mul_pd(rj, gather(v.wy, j)));
    const __m256d wsz = _mm256_add_pd(_mm256_mul_pd(ri, gather(v.wz, i)), _mm256_mul_pd(rj, gather(v.wz, j)));
    __m256d cx, cy, cz;
    cross(wsx, wsy, wsz, nx, ny, nz, cx, cy, cz);
    const __m256d vrx = _mm256_sub_pd(_mm256_sub_pd(gather(v.vx, i), gather(v.vx, j)), cx);
    const __m256d vry = _mm256_sub_pd(_mm256_sub_pd(gather(v.vy, i), gather(v.vy, j)), cy);
    const __m256d vrz = _mm256_sub_pd(_mm256_sub_pd(gather(v.vz, i), gather(v.vz, j)), cz);
    const __m256d mi = gather(v.mass, i), mj = gather(v.mass, j);
    const __m256d sqrt_m = _mm256_sqrt_pd(_mm256_div_pd(_mm256_mul_pd(mi, mj), _mm256_add_pd(mi, mj)));
    const __m256d overlap = _mm256_sub_pd(rsum, d);
    excess = max(excess, _mm256_sub_pd(overlap, _mm256_mul_pd(_mm256_set1_pd(v.max_overlap_fraction), min(ri, rj))));
    // material pair: params[s_i * S + s_j], five doubles each
    const __m128i si = gather_int(v.species, i), sj = gather_int(v.species, j);
    const __m128i row =
        _mm_mullo_epi32(_mm_add_epi32(_mm_mullo_epi32(si, _mm_set1_epi32(v.species_count)), sj), _mm_set1_epi32(5));
    const auto* table = reinterpret_cast<const double*>(v.params);
    // one material pair in all lanes (a one-species flow, or a run of equal pairs): broadcast
    const int row0 = _mm_cvtsi128_si32(row);
    const bool uniform = _mm_movemask_epi8(_mm_cmpeq_epi32(row, _mm_set1_epi32(row0))) == 0xffff;
    const double* first_row = table + row0;
    auto parameter = [&](int field) { return uniform ? _mm256_set1_pd(first_row[field]) : gather(table + field, row); };
    const __m256d kn = parameter(0), gn = parameter(1), kt = parameter(2), gt = parameter(3), mu = parameter(4);
    // ContactLaw::evaluate, LinearNormal<non_negative>::magnitude
    const __m256d vn = dot(vrx, vry, vrz, nx, ny, nz);
    __m256d fn = _mm256_sub_pd(_mm256_mul_pd(kn, overlap), _mm256_mul_pd(_mm256_mul_pd(gn, sqrt_m), vn));
    fn = max(fn, _mm256_setzero_pd());
    const __m256d vtx = _mm256_sub_pd(vrx, _mm256_mul_pd(nx, vn));
    const __m256d vty = _mm256_sub_pd(vry, _mm256_mul_pd(ny, vn));
    const __m256d vtz = _mm256_sub_pd(vrz, _mm256_mul_pd(nz, vn));
    // CoulombSpringDashpot::force: the spring turned into the tangent plane, length kept
    const __m256d sx = _mm256_load_pd(lanes.spring[0]), sy = _mm256_load_pd(lanes.spring[1]),
                  sz = _mm256_load_pd(lanes.spring[2]);
    const __m256d len2_old = dot(sx, sy, sz, sx, sy, sz);
    const __m256d sn = dot(sx, sy, sz, nx, ny, nz);
    __m256d xx = _mm256_sub_pd(sx, _mm256_mul_pd(nx, sn));
    __m256d xy = _mm256_sub_pd(sy, _mm256_mul_pd(ny, sn));
    __m256d xz = _mm256_sub_pd(sz, _mm256_mul_pd(nz, sn));
    const __m256d len2_new = dot(xx, xy, xz, xx, xy, xz);
    const __m256d turned = _mm256_cmp_pd(len2_new, _mm256_setzero_pd(), _CMP_GT_OQ);
    const __m256d keep_length = _mm256_sqrt_pd(_mm256_div_pd(len2_old, len2_new));
    xx = select(turned, xx, _mm256_mul_pd(xx, keep_length));
    xy = select(turned, xy, _mm256_mul_pd(xy, keep_length));
    xz = select(turned, xz, _mm256_mul_pd(xz, keep_length));
    const __m256d dt = _mm256_set1_pd(v.dt);
    xx = _mm256_add_pd(xx, _mm256_mul_pd(vtx, dt));
    xy = _mm256_add_pd(xy, _mm256_mul_pd(vty, dt));
    xz = _mm256_add_pd(xz, _mm256_mul_pd(vtz, dt));
    const __m256d gamma = _mm256_mul_pd(gt, sqrt_m);
    const __m256d minus_kt = flip_sign(kt);  // -k_t as the scalar unary minus
    __m256d ftx = _mm256_sub_pd(_mm256_mul_pd(xx, minus_kt), _mm256_mul_pd(vtx, gamma));
    __m256d fty = _mm256_sub_pd(_mm256_mul_pd(xy, minus_kt), _mm256_mul_pd(vty, gamma));
    __m256d ftz = _mm256_sub_pd(_mm256_mul_pd(xz, minus_kt), _mm256_mul_pd(vtz, gamma));
    const __m256d f2 = dot(ftx, fty, ftz, ftx, fty, ftz);
    const __m256d abs_fn = _mm256_andnot_pd(_mm256_set1_pd(-0.0), fn);  // std::abs: the sign bit cleared
    const __m256d fmax = _mm256_mul_pd(mu, abs_fn);
    const __m256d sliding = _mm256_cmp_pd(f2, _mm256_mul_pd(fmax, fmax), _CMP_GT_OQ);
    if (_mm256_movemask_pd(sliding) != 0) {  // gross sliding: scale to the Coulomb cone, spring made consistent
        const __m256d scale = _mm256_div_pd(fmax, _mm256_sqrt_pd(f2));
        ftx = select(sliding, ftx, _mm256_mul_pd(ftx, scale));
        fty = select(sliding, fty, _mm256_mul_pd(fty, scale));
        ftz = select(sliding, ftz, _mm256_mul_pd(ftz, scale));
        const __m256d c = _mm256_div_pd(_mm256_set1_pd(-1.0), kt);
        xx = select(sliding, xx, _mm256_mul_pd(_mm256_add_pd(ftx, _mm256_mul_pd(vtx, gamma)), c));
        xy = select(sliding, xy, _mm256_mul_pd(_mm256_add_pd(fty, _mm256_mul_pd(vty, gamma)), c));
        xz = select(sliding, xz, _mm256_mul_pd(_mm256_add_pd(ftz, _mm256_mul_pd(vtz, gamma)), c));
    }
    _mm256_store_pd(lanes.spring[0], xx);
    _mm256_store_pd(lanes.spring[1], xy);
    _mm256_store_pd(lanes.spring[2], xz);
    // force on i = F_n n + F_t; n x F_t for the torques
    _mm256_store_pd(lanes.force[0], _mm256_add_pd(_mm256_mul_pd(nx, fn), ftx));
    _mm256_store_pd(lanes.force[1], _mm256_add_pd(_mm256_mul_pd(ny, fn), fty));
    _mm256_store_pd(lanes.force[2], _mm256_add_pd(_mm256_mul_pd(nz, fn), ftz));
    __m256d tx, ty, tz;
    cross(nx, ny, nz, ftx, fty, ftz, tx, ty, tz);
    _mm256_store_pd(lanes.n_cross_ft[0], tx);
    _mm256_store_pd(lanes.n_cross_ft[1], ty);
    _mm256_store_pd(lanes.n_cross_ft[2], tz);
}
/// The four-lane kernel as the simulator's batch loop uses it: lane count, the lanes' data,
/// the running largest overlap excess (one per lane), evaluate() on `width` contacts, and
/// fold() of the lanes' excess into a scalar one.
struct PaperLawInLanes4 {
    static constexpr std::size_t width = 4;
    using lanes_type = ContactLanes4;
    using excess_type = __m256d;
    [[gnu::always_inline]] static excess_type no_excess() noexcept {
        return _mm256_set1_pd(-std::numeric_limits<double>::infinity());
    }
    template <unsigned Periodic>
    [[gnu::always_inline]] static void evaluate(const PairView<LinearSpringDashpot::parameters>& v,
                                                const std::uint32_t* first, const std::uint32_t* second,
                                                lanes_type& lanes, excess_type& excess) noexcept {
        linear_spring_dashpot_x4<Periodic>(v, first, second, lanes, excess);
    }
    /// The largest lane of `excess`, folded into `into` lane by lane (std::max order).
    static double fold(excess_type excess, double into) noexcept {
        alignas(32) double lane[4];
        _mm256_store_pd(lane, excess);
        for (const double x : lane) into = std::max(into, x);
        return into;
    }
};
#endif

} // namespace granular
