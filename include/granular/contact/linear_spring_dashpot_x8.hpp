#pragma once
// The paper's contact law (LinearSpringDashpot: linear spring-dashpot normal force clipped at
// zero, Coulomb-bounded tangential spring-dashpot; contact_law.hpp, linear_normal.hpp,
// coulomb_tangential.hpp) for eight particle pairs at once, in AVX-512 lanes.
//
// The scalar kernel is bound by its instruction count (about 250 per contact, 4 square roots
// and 3 divisions), not by its dependency chain: interleaving two contacts by hand gains
// nothing, so only wider arithmetic helps, and GCC 12 does not vectorise the generic law
// (its aggregate Vec3 / ContactKinematics copies block the loop vectoriser; docs/performance.md).
// Each lane performs the scalar kernel's IEEE operations in the scalar kernel's order (no
// fused multiply-add; std::max / std::min / a conditional as compare-and-blend with the same
// NaN behaviour), so the results are the same bits as pair_contact (pair_contact.hpp) with
// LinearSpringDashpot; tests/test_contact_x8.cpp checks it on every pair of a flowing state,
// and a whole run against the scalar path.
#include <cstddef>
#include <algorithm>
#include <cstdint>
#include <limits>
#include <type_traits>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "granular/contact/contact_law.hpp"
#include "granular/contact/lanes_x4.hpp"
#include "granular/contact/pair_contact.hpp"

namespace granular {

#if defined(__AVX512F__)
/// Outputs and the spring of eight contacts, one array of eight per component.
struct ContactLanes8 {
    alignas(64) double spring[3][8];      ///< in: xi before the step; out: xi after  [D]
    alignas(64) double force[3][8];       ///< force on i  [m* g]
    alignas(64) double n_cross_ft[3][8];  ///< n x F_t (the torque on i is -r_i n x F_t)
};

namespace detail_x8 {
/// wrapped_difference of domain.hpp on eight lanes: d -= d > L/2 ? L : 0; d += d < -L/2 ? L : 0.
template <bool Periodic>
[[gnu::always_inline]] inline __m512d wrap(__m512d d, double period, double half) noexcept {
    if constexpr (Periodic) {
        const __m512d p = _mm512_set1_pd(period);
        d = _mm512_sub_pd(d, _mm512_maskz_mov_pd(_mm512_cmp_pd_mask(d, _mm512_set1_pd(half), _CMP_GT_OQ), p));
        d = _mm512_add_pd(d, _mm512_maskz_mov_pd(_mm512_cmp_pd_mask(d, _mm512_set1_pd(-half), _CMP_LT_OQ), p));
    }
    return d;
}
// The "gathers" are eight scalar loads put into one register, not the AVX-512 gather
// instructions: on the AMD Zen 4 VM of the sixteenth session (docs/performance.md) the kernel
// ran 1.2-2.4x faster so (micro_contact_kernel, pair_contact_x8, three alternations), as the
// four-lane kernel did on Zen 3 (lanes_x4.hpp). The same values reach the lanes either way.
/// a[index[0..7]] (the indices in memory): two of the four-lane kernel's loads. (The zero-masked
/// insert with every lane kept is the same instruction as _mm512_insertf64x4; that one's
/// undefined pass-through draws a false -Wmaybe-uninitialized from GCC 12 at -O1.)
[[gnu::always_inline]] inline __m512d gather(const double* a, const std::uint32_t* index) noexcept {
    return _mm512_maskz_insertf64x4(__mmask8{0xFF}, _mm512_castpd256_pd512(detail_x4::gather(a, index)),
                                    detail_x4::gather(a, index + 4), 1);
}
/// a[index[0..7]] as eight 32-bit lanes.
[[gnu::always_inline]] inline __m256i gather_int(const int* a, const std::uint32_t* index) noexcept {
    return _mm256_set_epi32(a[index[7]], a[index[6]], a[index[5]], a[index[4]], a[index[3]], a[index[2]], a[index[1]],
                            a[index[0]]);
}
/// a.x b.x + a.y b.y + a.z b.z, left to right (vec3.hpp dot).
[[gnu::always_inline]] inline __m512d dot(__m512d ax, __m512d ay, __m512d az, __m512d bx, __m512d by,
                                          __m512d bz) noexcept {
    return _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(ax, bx), _mm512_mul_pd(ay, by)), _mm512_mul_pd(az, bz));
}
/// (a x b) components (vec3.hpp cross).
[[gnu::always_inline]] inline void cross(__m512d ax, __m512d ay, __m512d az, __m512d bx, __m512d by, __m512d bz,
                                         __m512d& cx, __m512d& cy, __m512d& cz) noexcept {
    cx = _mm512_sub_pd(_mm512_mul_pd(ay, bz), _mm512_mul_pd(az, by));
    cy = _mm512_sub_pd(_mm512_mul_pd(az, bx), _mm512_mul_pd(ax, bz));
    cz = _mm512_sub_pd(_mm512_mul_pd(ax, by), _mm512_mul_pd(ay, bx));
}
// The square root takes an explicit zero source (the unmasked intrinsic starts from an
// undefined register, which GCC 12 reports as maybe-uninitialized where it is inlined).
[[gnu::always_inline]] inline __m512d sqrt(__m512d a) noexcept { return _mm512_maskz_sqrt_pd(0xff, a); }
[[gnu::always_inline]] inline __m512i sign_bit() noexcept { return _mm512_set1_epi64(static_cast<long long>(1ULL << 63)); }
/// -a, as the scalar unary minus (the sign bit flipped).
[[gnu::always_inline]] inline __m512d flip_sign(__m512d a) noexcept {
    return _mm512_castsi512_pd(_mm512_xor_epi64(_mm512_castpd_si512(a), sign_bit()));
}
/// std::max(a, b) = (a < b) ? b : a.
[[gnu::always_inline]] inline __m512d max(__m512d a, __m512d b) noexcept {
    return _mm512_mask_mov_pd(a, _mm512_cmp_pd_mask(a, b, _CMP_LT_OQ), b);
}
/// std::min(a, b) = (b < a) ? b : a.
[[gnu::always_inline]] inline __m512d min(__m512d a, __m512d b) noexcept {
    return _mm512_mask_mov_pd(a, _mm512_cmp_pd_mask(b, a, _CMP_LT_OQ), b);
}
} // namespace detail_x8

/// Contacts of the particle pairs (first[q], second[q]), q = 0..7 (all touching; repeat the
/// last pair to fill a short batch). Reads and writes `lanes.spring`, writes the forces; the
/// largest overlap excess delta - f r_min is folded into `excess` lane by lane (std::max order).
template <unsigned Periodic>
[[gnu::always_inline]] inline void linear_spring_dashpot_x8(const PairView<LinearSpringDashpot::parameters>& v,
                                                           const std::uint32_t* first,
                                                           const std::uint32_t* second, ContactLanes8& lanes,
                                                           __m512d& excess) noexcept {
    using namespace detail_x8;
    using parameters = LinearSpringDashpot::parameters;
    static_assert(std::is_standard_layout_v<parameters> && sizeof(parameters) == 5 * sizeof(double),
                  "the parameter gather reads k_n, gamma_n, k_t, gamma_t, mu as five doubles");
    const std::uint32_t *i = first, *j = second;
    // geometry (Simulator::pair_contact)
    const __m512d dx = wrap<(Periodic & 1u) != 0>(_mm512_sub_pd(gather(v.x, i), gather(v.x, j)), v.period[0], v.half_period[0]);
    const __m512d dy = wrap<(Periodic & 2u) != 0>(_mm512_sub_pd(gather(v.y, i), gather(v.y, j)), v.period[1], v.half_period[1]);
    const __m512d dz = wrap<(Periodic & 4u) != 0>(_mm512_sub_pd(gather(v.z, i), gather(v.z, j)), v.period[2], v.half_period[2]);
    const __m512d r2 = dot(dx, dy, dz, dx, dy, dz);
    const __m512d ri = gather(v.radius, i), rj = gather(v.radius, j), rsum = _mm512_add_pd(ri, rj);
    const __m512d d = sqrt(r2);
    const __m512d inv_d = _mm512_div_pd(_mm512_set1_pd(1.0), d);
    const __m512d nx = _mm512_mul_pd(dx, inv_d), ny = _mm512_mul_pd(dy, inv_d), nz = _mm512_mul_pd(dz, inv_d);
    const __m512d wsx = _mm512_add_pd(_mm512_mul_pd(ri, gather(v.wx, i)), _mm512_mul_pd(rj, gather(v.wx, j)));
    const __m512d wsy = _mm512_add_pd(_mm512_mul_pd(ri, gather(v.wy, i)), _mm512_mul_pd(rj, gather(v.wy, j)));
    const __m512d wsz = _mm512_add_pd(_mm512_mul_pd(ri, gather(v.wz, i)), _mm512_mul_pd(rj, gather(v.wz, j)));
    __m512d cx, cy, cz;
    cross(wsx, wsy, wsz, nx, ny, nz, cx, cy, cz);
    const __m512d vrx = _mm512_sub_pd(_mm512_sub_pd(gather(v.vx, i), gather(v.vx, j)), cx);
    const __m512d vry = _mm512_sub_pd(_mm512_sub_pd(gather(v.vy, i), gather(v.vy, j)), cy);
    const __m512d vrz = _mm512_sub_pd(_mm512_sub_pd(gather(v.vz, i), gather(v.vz, j)), cz);
    const __m512d mi = gather(v.mass, i), mj = gather(v.mass, j);
    const __m512d sqrt_m = sqrt(_mm512_div_pd(_mm512_mul_pd(mi, mj), _mm512_add_pd(mi, mj)));
    const __m512d overlap = _mm512_sub_pd(rsum, d);
    excess = max(excess, _mm512_sub_pd(overlap, _mm512_mul_pd(_mm512_set1_pd(v.max_overlap_fraction), min(ri, rj))));
    // material pair: params[s_i * S + s_j], five doubles each
    const __m256i si = gather_int(v.species, i), sj = gather_int(v.species, j);
    const __m256i row = _mm256_mullo_epi32(
        _mm256_add_epi32(_mm256_mullo_epi32(si, _mm256_set1_epi32(v.species_count)), sj), _mm256_set1_epi32(5));
    const auto* table = reinterpret_cast<const double*>(v.params);
    // one material pair in all lanes (a one-species flow, or a run of equal pairs): broadcast
    const bool uniform = _mm256_movemask_epi8(_mm256_cmpeq_epi32(row, _mm256_set1_epi32(_mm256_extract_epi32(row, 0)))) == -1;
    const double* first_row = table + _mm256_extract_epi32(row, 0);
    alignas(32) std::uint32_t rows[8];  // a mixed batch's rows, for its parameters' loads
    if (!uniform) _mm256_store_si256(reinterpret_cast<__m256i*>(rows), row);
    auto parameter = [&](int field) { return uniform ? _mm512_set1_pd(first_row[field]) : gather(table + field, rows); };
    const __m512d kn = parameter(0), gn = parameter(1), kt = parameter(2), gt = parameter(3), mu = parameter(4);
    // ContactLaw::evaluate, LinearNormal<non_negative>::magnitude
    const __m512d vn = dot(vrx, vry, vrz, nx, ny, nz);
    __m512d fn = _mm512_sub_pd(_mm512_mul_pd(kn, overlap), _mm512_mul_pd(_mm512_mul_pd(gn, sqrt_m), vn));
    fn = max(fn, _mm512_setzero_pd());
    const __m512d vtx = _mm512_sub_pd(vrx, _mm512_mul_pd(nx, vn));
    const __m512d vty = _mm512_sub_pd(vry, _mm512_mul_pd(ny, vn));
    const __m512d vtz = _mm512_sub_pd(vrz, _mm512_mul_pd(nz, vn));
    // CoulombSpringDashpot::force: the spring turned into the tangent plane, length kept
    const __m512d sx = _mm512_load_pd(lanes.spring[0]), sy = _mm512_load_pd(lanes.spring[1]),
                  sz = _mm512_load_pd(lanes.spring[2]);
    const __m512d len2_old = dot(sx, sy, sz, sx, sy, sz);
    const __m512d sn = dot(sx, sy, sz, nx, ny, nz);
    __m512d xx = _mm512_sub_pd(sx, _mm512_mul_pd(nx, sn));
    __m512d xy = _mm512_sub_pd(sy, _mm512_mul_pd(ny, sn));
    __m512d xz = _mm512_sub_pd(sz, _mm512_mul_pd(nz, sn));
    const __m512d len2_new = dot(xx, xy, xz, xx, xy, xz);
    const __mmask8 turned = _mm512_cmp_pd_mask(len2_new, _mm512_setzero_pd(), _CMP_GT_OQ);
    const __m512d keep_length = sqrt(_mm512_div_pd(len2_old, len2_new));
    xx = _mm512_mask_mul_pd(xx, turned, xx, keep_length);
    xy = _mm512_mask_mul_pd(xy, turned, xy, keep_length);
    xz = _mm512_mask_mul_pd(xz, turned, xz, keep_length);
    const __m512d dt = _mm512_set1_pd(v.dt);
    xx = _mm512_add_pd(xx, _mm512_mul_pd(vtx, dt));
    xy = _mm512_add_pd(xy, _mm512_mul_pd(vty, dt));
    xz = _mm512_add_pd(xz, _mm512_mul_pd(vtz, dt));
    const __m512d gamma = _mm512_mul_pd(gt, sqrt_m);
    const __m512d minus_kt = flip_sign(kt);  // -k_t as the scalar unary minus
    __m512d ftx = _mm512_sub_pd(_mm512_mul_pd(xx, minus_kt), _mm512_mul_pd(vtx, gamma));
    __m512d fty = _mm512_sub_pd(_mm512_mul_pd(xy, minus_kt), _mm512_mul_pd(vty, gamma));
    __m512d ftz = _mm512_sub_pd(_mm512_mul_pd(xz, minus_kt), _mm512_mul_pd(vtz, gamma));
    const __m512d f2 = dot(ftx, fty, ftz, ftx, fty, ftz);
    const __m512d abs_fn = _mm512_castsi512_pd(
        _mm512_and_epi64(_mm512_castpd_si512(fn), _mm512_set1_epi64(0x7fffffffffffffffLL)));  // std::abs
    const __m512d fmax = _mm512_mul_pd(mu, abs_fn);
    const __mmask8 sliding = _mm512_cmp_pd_mask(f2, _mm512_mul_pd(fmax, fmax), _CMP_GT_OQ);
    if (sliding != 0) {  // gross sliding: scale to the Coulomb cone, spring made consistent
        const __m512d scale = _mm512_div_pd(fmax, sqrt(f2));
        ftx = _mm512_mask_mul_pd(ftx, sliding, ftx, scale);
        fty = _mm512_mask_mul_pd(fty, sliding, fty, scale);
        ftz = _mm512_mask_mul_pd(ftz, sliding, ftz, scale);
        const __m512d c = _mm512_div_pd(_mm512_set1_pd(-1.0), kt);
        xx = _mm512_mask_mul_pd(xx, sliding, _mm512_add_pd(ftx, _mm512_mul_pd(vtx, gamma)), c);
        xy = _mm512_mask_mul_pd(xy, sliding, _mm512_add_pd(fty, _mm512_mul_pd(vty, gamma)), c);
        xz = _mm512_mask_mul_pd(xz, sliding, _mm512_add_pd(ftz, _mm512_mul_pd(vtz, gamma)), c);
    }
    _mm512_store_pd(lanes.spring[0], xx);
    _mm512_store_pd(lanes.spring[1], xy);
    _mm512_store_pd(lanes.spring[2], xz);
    // force on i = F_n n + F_t; n x F_t for the torques
    _mm512_store_pd(lanes.force[0], _mm512_add_pd(_mm512_mul_pd(nx, fn), ftx));
    _mm512_store_pd(lanes.force[1], _mm512_add_pd(_mm512_mul_pd(ny, fn), fty));
    _mm512_store_pd(lanes.force[2], _mm512_add_pd(_mm512_mul_pd(nz, fn), ftz));
    __m512d tx, ty, tz;
    cross(nx, ny, nz, ftx, fty, ftz, tx, ty, tz);
    _mm512_store_pd(lanes.n_cross_ft[0], tx);
    _mm512_store_pd(lanes.n_cross_ft[1], ty);
    _mm512_store_pd(lanes.n_cross_ft[2], tz);
}
/// The eight-lane kernel as the simulator's batch loop uses it (see PaperLawInLanes4).
struct PaperLawInLanes8 {
    static constexpr std::size_t width = 8;
    using lanes_type = ContactLanes8;
    using excess_type = __m512d;
    [[gnu::always_inline]] static excess_type no_excess() noexcept {
        return _mm512_set1_pd(-std::numeric_limits<double>::infinity());
    }
    template <unsigned Periodic>
    [[gnu::always_inline]] static void evaluate(const PairView<LinearSpringDashpot::parameters>& v,
                                                const std::uint32_t* first, const std::uint32_t* second,
                                                lanes_type& lanes, excess_type& excess) noexcept {
        linear_spring_dashpot_x8<Periodic>(v, first, second, lanes, excess);
    }
    /// The largest lane of `excess`, folded into `into` lane by lane (std::max order).
    static double fold(excess_type excess, double into) noexcept {
        alignas(64) double lane[8];
        _mm512_store_pd(lane, excess);
        for (const double x : lane) into = std::max(into, x);
        return into;
    }
};
#endif

} // namespace granular
