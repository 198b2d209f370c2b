#pragma once
// granular/cg/fields.hpp — the fields policy of the coarse graining: what every particle deposits
// at every sample point (a fixed number of accumulator slots), and how the accumulated kernel
// moments become named continuum fields with units.
//
// A fields policy F (concept CoarseGrainingFields) provides
//     F::name                         a short name (written into the CSV/VTK headers);
//     F::slots                        accumulator slots per sample point (std::size_t, >= 1);
//     F::Charge                       what one particle carries, computed once per particle;
//     f.charge(ParticleRef, w)        → Charge, w = the particle's weight factor 1/Πℓ [× 1/M_in]
//                                       (may be a const member function: the policy object can
//                                       hold user data, e.g. a span of per-particle tags);
//     F::deposit(Charge, φ, slots)    static, adds the particle's share at one sample point:
//                                       slots[k] += φ·q_k (inlined in the engine's grid loop);
//     F::Values                       a struct of Eigen::ArrayXd, one array per field;
//     F::table                        std::array<FieldColumn<Values>, N>: name, unit, description
//                                       and member of every field, in output order;
//     F::finalise(moments, v_ref, values, i)
//                                     static, the fields at point i from its `slots` moments;
//                                       values start at 0 (undefined values may be left at 0).
//   optional:
//     F::shift_reference(moments, Δ)  re-express one point's moments for a reference velocity
//                                       lowered by Δ = v_ref,old − v_ref,new.  Policies with it get
//                                       u = v − v_ref (v_ref: the snapshot's mass-weighted mean
//                                       velocity, which keeps second moments free of cancellation
//                                       error); policies without it get v_ref = 0, i.e. u = v.
//     F::notes                        std::array<std::string_view, N> of extra CSV header lines.
//     f.validate(ParticleSpans)       called (const) before every snapshot, after the spans'
//                                       own checks: a policy holding per-particle data checks it.
// Because every field is linear in φ, time averaging (sums of moments) works for every policy.
//
// Policies provided:
//   BinaryMixtureFields (default)  per species (S, L) and mixture, 24 slots: everything below;
//   MomentumFields                 mixture n, c, ρ, ρV, V (6 slots);
//   DensityFields                  mixture n, c, ρ (3 slots).
//
// BinaryMixtureFields: for every sample point r and species I ∈ {S, L} it accumulates
//     Σ φ_p,  Σ V_p φ_p,  Σ m_p φ_p,  Σ m_p u_p φ_p,  Σ m_p u_p ⊗ u_p φ_p,       φ_p = φ(r − r_p),
// with V_p = 4π r_p³/3 and u_p = v_p − v_ref.  The fields are Galilean invariant.  The fields
// (paper section 2) follow:
//     n_I = Σ_I φ                          number density               [L^-3]
//     c_I = Σ_I V_p φ                      volume fraction (concentration) [1]
//     ρ_I = Σ_I m φ                        mass density                 [M L^-3]
//     V   = Σ m v φ / ρ                    barycentric velocity         [L T^-1]
//     V_I = Σ_I m v φ / ρ_I                species velocity             [L T^-1]
//     σ_I = Σ_I m (v − V)⊗(v − V) φ        kinetic stress (w.r.t. the mixture V) [M L^-1 T^-2]
//     T_I = tr σ_I / (2 n_I)               = ½ m_I ⟨|v_I − V|²⟩, the paper's species temperature [M L² T^-2]
//     T   = (n_S T_S + n_L T_L) / n        mixture temperature (= tr σ / (2n))
//     T_per_mass = tr σ / (3ρ)             temperature per unit mass    [L² T^-2]
//     cL_over_c = c_L / c,  X = (n_L − n_S)/(2n),  rhoVx = ρ V_x          [1], [1], [M L^-2 T^-1]
// Undefined values are written as 0: velocities where ρ = 0, temperatures where n (n_I) = 0,
// X where n = 0, and cL_over_c where c < empty_volume_fraction.

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <concepts>
#include <cstddef>
#include <numbers>
#include <span>
#include <stdexcept>
#include <string_view>
#include <type_traits>
#include <vector>

#include "granular/cg/particles.hpp"

namespace granular::cg {

// ------------------------------------------------------------------------- the policy concept

/// One particle as a fields policy sees it (built by the engine for every particle it deposits).
struct ParticleRef {
  std::size_t index = 0;             ///< index into the ParticleSpans (to read user per-particle data)
  std::array<double, 3> position{};  ///< centre (x, y, z) [L]
  std::array<double, 3> velocity{};  ///< v [L T^-1]
  std::array<double, 3> u{};         ///< v − v_ref [L T^-1] (v_ref = 0 for policies without shift_reference)
  double radius = 0.0;               ///< [L]
  double mass = 0.0;                 ///< [M]
  int species = 0;                   ///< 0 = small, 1 = large
};

/// Name, unit and meaning of one field column (units: L length, M mass, T time of the input),
/// and the array of `Values` that holds it.
template <class Values>
struct FieldColumn {
  std::string_view name;
  std::string_view unit;
  std::string_view description;
  Eigen::ArrayXd Values::*member;
};

namespace detail {
template <class Table, class Values>
inline constexpr bool is_field_table_v = false;
template <class Values, std::size_t N>
inline constexpr bool is_field_table_v<std::array<FieldColumn<Values>, N>, Values> = N >= 1;
}  // namespace detail

/// The fields policy (see the header comment of this file).
template <class F>
concept CoarseGrainingFields =
    requires {
      { F::name } -> std::convertible_to<std::string_view>;
      { F::slots } -> std::convertible_to<std::size_t>;
      typename F::Charge;
      typename F::Values;
      F::table;
    } &&
    (F::slots >= 1) && detail::is_field_table_v<std::remove_cvref_t<decltype(F::table)>, typename F::Values> &&
    std::copy_constructible<F> && std::default_initializable<typename F::Values> &&
    requires(const F& policy, const ParticleRef& particle, double weight, const typename F::Charge& charge,
             double* slots, std::span<const double, F::slots> moments, const std::array<double, 3>& reference_velocity,
             typename F::Values& values, Eigen::Index point) {
      { policy.charge(particle, weight) } -> std::same_as<typename F::Charge>;
      { F::deposit(charge, weight, slots) } -> std::same_as<void>;
      { F::finalise(moments, reference_velocity, values, point) } -> std::same_as<void>;
    };

/// A fields policy whose moments depend on the reference velocity and that can shift them.
template <class F>
concept ShiftsReferenceVelocity =
    CoarseGrainingFields<F> && requires(std::span<double, F::slots> moments, const std::array<double, 3>& delta) {
      { F::shift_reference(moments, delta) } -> std::same_as<void>;
    };

/// A fields policy that checks the particle set it is given (e.g. the length of its own data).
template <class F>
concept ValidatesParticles = CoarseGrainingFields<F> && requires(const F& policy, const ParticleSpans& particles) {
  policy.validate(particles);
};

/// A fields policy with extra CSV header lines F::notes.
template <class F>
concept HasFieldNotes = CoarseGrainingFields<F> && requires {
  { F::notes.size() } -> std::convertible_to<std::size_t>;
  { F::notes[0] } -> std::convertible_to<std::string_view>;
};

/// Values of policy F at `points` points, every field set to `value`.
template <CoarseGrainingFields F>
[[nodiscard]] typename F::Values make_values(std::size_t points, double value = 0.0) {
  typename F::Values v;
  for (const auto& info : F::table) v.*(info.member) = Eigen::ArrayXd::Constant(static_cast<Eigen::Index>(points), value);
  return v;
}

/// The column of policy F called `name`, or nullptr.
template <CoarseGrainingFields F>
[[nodiscard]] constexpr const FieldColumn<typename F::Values>* find_field(std::string_view name) noexcept {
  for (const auto& info : F::table)
    if (info.name == name) return &info;
  return nullptr;
}

// ------------------------------------------------------------------------------ raw moments

/// Kernel-weighted sums of policy F at `points` sample points; data[point * F::slots + slot].
template <CoarseGrainingFields F>
struct BasicRawMoments {
  using Policy = F;
  std::size_t points = 0;
  std::vector<double> data;                           ///< points × F::slots, point-major
  std::array<double, 3> reference_velocity{0, 0, 0};  ///< v_ref [L T^-1] (0 unless F shifts)

  BasicRawMoments() = default;
  explicit BasicRawMoments(std::size_t n, std::array<double, 3> vref = {0, 0, 0})
      : points(n), data(n * F::slots, 0.0), reference_velocity(vref) {}

  /// The slots of point g.
  [[nodiscard]] std::span<double, F::slots> at(std::size_t g) noexcept {
    return std::span<double, F::slots>(data.data() + g * F::slots, F::slots);
  }
  [[nodiscard]] std::span<const double, F::slots> at(std::size_t g) const noexcept {
    return std::span<const double, F::slots>(data.data() + g * F::slots, F::slots);
  }

  /// Re-express the moments relative to another reference velocity (F::shift_reference; a
  /// policy without it only accepts the same reference: std::logic_error otherwise).
  void shift_reference(const std::array<double, 3>& new_reference) {
    if (new_reference == reference_velocity) return;
    if constexpr (ShiftsReferenceVelocity<F>) {
      const std::array<double, 3> d{reference_velocity[0] - new_reference[0], reference_velocity[1] - new_reference[1],
                                    reference_velocity[2] - new_reference[2]};
      if (d[0] == 0.0 && d[1] == 0.0 && d[2] == 0.0) return;
      for (std::size_t g = 0; g < points; ++g) F::shift_reference(at(g), d);
      reference_velocity = new_reference;
    } else {
      throw std::logic_error("granular::cg: this fields policy has no shift_reference; moments need the same reference velocity");
    }
  }
  /// Add `other` (same points), first shifting a copy to this reference velocity.
  BasicRawMoments& add(const BasicRawMoments& other) {
    if (other.reference_velocity != reference_velocity) {
      BasicRawMoments o = other;
      o.shift_reference(reference_velocity);
      return add(o);
    }
    for (std::size_t k = 0; k < data.size(); ++k) data[k] += other.data[k];
    return *this;
  }
  BasicRawMoments& scale(double f) {
    for (double& v : data) v *= f;
    return *this;
  }
  void clear() { std::fill(data.begin(), data.end(), 0.0); }
};

/// The fields of policy F from raw moments (one call of F::finalise per point).
template <CoarseGrainingFields F>
[[nodiscard]] typename F::Values derive_fields(const BasicRawMoments<F>& raw) {
  typename F::Values f = make_values<F>(raw.points);
  for (std::size_t g = 0; g < raw.points; ++g) F::finalise(raw.at(g), raw.reference_velocity, f, static_cast<Eigen::Index>(g));
  return f;
}

// ------------------------------------------------- BinaryMixtureFields: the full default set

/// Number of raw moments per species and sample point (BinaryMixtureFields has 2 × 12 slots).
inline constexpr std::size_t moments_per_point = 12;
/// Moment slots of one species: number, volume, mass, momentum (3), second moment (xx, xy, xz, yy, yz, zz).
enum Moment : std::size_t { m_number = 0, m_volume, m_mass, m_px, m_py, m_pz, m_xx, m_xy, m_xz, m_yy, m_yz, m_zz };

/// Below this volume fraction c_L/c is reported as 0 (undefined).
inline constexpr double empty_volume_fraction = 1e-12;

/// The continuum fields, one value per sample point (see the header comment for definitions).
struct Fields {
  Eigen::ArrayXd n, n_S, n_L, c, c_S, c_L, rho, rho_S, rho_L;
  Eigen::ArrayXd Vx, Vy, Vz, Vx_S, Vy_S, Vz_S, Vx_L, Vy_L, Vz_L;
  Eigen::ArrayXd sigma_xx, sigma_xy, sigma_xz, sigma_yy, sigma_yz, sigma_zz;
  Eigen::ArrayXd T, T_S, T_L, T_per_mass, cL_over_c, X, rhoVx;
};

/// A column of the full field set.
using FieldInfo = FieldColumn<Fields>;

/// All fields of BinaryMixtureFields, in CSV column order.
inline constexpr std::array<FieldInfo, 31> field_table{{
    {"n", "L^-3", "number density, mixture", &Fields::n},
    {"n_S", "L^-3", "number density, small", &Fields::n_S},
    {"n_L", "L^-3", "number density, large", &Fields::n_L},
    {"c", "1", "volume fraction (packing fraction), mixture", &Fields::c},
    {"c_S", "1", "volume fraction, small", &Fields::c_S},
    {"c_L", "1", "volume fraction, large", &Fields::c_L},
    {"rho", "M L^-3", "mass density, mixture", &Fields::rho},
    {"rho_S", "M L^-3", "mass density, small", &Fields::rho_S},
    {"rho_L", "M L^-3", "mass density, large", &Fields::rho_L},
    {"Vx", "L T^-1", "barycentric velocity x", &Fields::Vx},
    {"Vy", "L T^-1", "barycentric velocity y", &Fields::Vy},
    {"Vz", "L T^-1", "barycentric velocity z", &Fields::Vz},
    {"Vx_S", "L T^-1", "velocity of the small species x", &Fields::Vx_S},
    {"Vy_S", "L T^-1", "velocity of the small species y", &Fields::Vy_S},
    {"Vz_S", "L T^-1", "velocity of the small species z", &Fields::Vz_S},
    {"Vx_L", "L T^-1", "velocity of the large species x", &Fields::Vx_L},
    {"Vy_L", "L T^-1", "velocity of the large species y", &Fields::Vy_L},
    {"Vz_L", "L T^-1", "velocity of the large species z", &Fields::Vz_L},
    {"sigma_xx", "M L^-1 T^-2", "kinetic stress sum m (v-V)(v-V) phi, xx", &Fields::sigma_xx},
    {"sigma_xy", "M L^-1 T^-2", "kinetic stress xy", &Fields::sigma_xy},
    {"sigma_xz", "M L^-1 T^-2", "kinetic stress xz", &Fields::sigma_xz},
    {"sigma_yy", "M L^-1 T^-2", "kinetic stress yy", &Fields::sigma_yy},
    {"sigma_yz", "M L^-1 T^-2", "kinetic stress yz", &Fields::sigma_yz},
    {"sigma_zz", "M L^-1 T^-2", "kinetic stress zz", &Fields::sigma_zz},
    {"T", "M L^2 T^-2", "granular temperature of the mixture (n_S T_S + n_L T_L)/n", &Fields::T},
    {"T_S", "M L^2 T^-2", "granular temperature of the small species 1/2 m_S <|v_S - V|^2>", &Fields::T_S},
    {"T_L", "M L^2 T^-2", "granular temperature of the large species 1/2 m_L <|v_L - V|^2>", &Fields::T_L},
    {"T_per_mass", "L^2 T^-2", "temperature per unit mass tr(sigma)/(3 rho)", &Fields::T_per_mass},
    {"cL_over_c", "1", "relative concentration of large grains c_L/c (0 where c < 1e-12)", &Fields::cL_over_c},
    {"X", "1", "segregation index (n_L - n_S)/(2n)", &Fields::X},
    {"rhoVx", "M L^-2 T^-1", "streamwise mass flux rho V_x", &Fields::rhoVx},
}};

/// Call f(Eigen::ArrayXd&) for every field of `fields`.
template <class F>
void for_each_field(Fields& fields, F&& f) {
  for (const auto& info : field_table) f(fields.*(info.member));
}

/// Fields of `points` points, all set to `value`.
[[nodiscard]] inline Fields make_fields(std::size_t points, double value = 0.0) {
  Fields f;
  for_each_field(f, [&](Eigen::ArrayXd& a) { a = Eigen::ArrayXd::Constant(static_cast<Eigen::Index>(points), value); });
  return f;
}


/// Species temperature from the kinetic stress trace: T_I = tr σ_I / (2 n_I) (0 where n_I = 0).
[[nodiscard]] inline double temperature_from_trace(double trace, double number_density) noexcept {
  return number_density > 0.0 ? 0.5 * trace / number_density : 0.0;
}
/// Mixture temperature T = (n_S T_S + n_L T_L)/n (0 where n = 0).
[[nodiscard]] inline double mixture_temperature(double n_S, double T_S, double n_L, double T_L) noexcept {
  const double n = n_S + n_L;
  return n > 0.0 ? (n_S * T_S + n_L * T_L) / n : 0.0;
}
/// Segregation index X = (n_L − n_S)/(2n) (0 where n = 0).
[[nodiscard]] inline double segregation_index(double n_S, double n_L) noexcept {
  const double n = n_S + n_L;
  return n > 0.0 ? (n_L - n_S) / (2.0 * n) : 0.0;
}
/// Relative concentration of large grains c_L/c (0 where c < empty_volume_fraction).
[[nodiscard]] inline double relative_large_concentration(double c_S, double c_L) noexcept {
  const double c = c_S + c_L;
  return c >= empty_volume_fraction ? c_L / c : 0.0;
}

/// The default fields policy: every field of the paper per species (S, L) and for the mixture,
/// in one pass (2 × 12 slots per point: species S in slots 0–11, L in 12–23, see `Moment`).
struct BinaryMixtureFields {
  static constexpr std::string_view name = "BinaryMixture";
  static constexpr std::size_t slots = 2 * moments_per_point;
  using Values = Fields;
  static constexpr const std::array<FieldInfo, 31>& table = field_table;
  static constexpr std::array<std::string_view, 1> notes{
      "undefined values written as 0: velocities where rho=0, temperatures where n=0, X where n=0, cL_over_c where c<1e-12"};

  /// The species' first slot and q = w (1, V_p, m, m u, m u⊗u).
  struct Charge {
    std::size_t offset = 0;
    std::array<double, moments_per_point> q{};
  };
  [[nodiscard]] static Charge charge(const ParticleRef& p, double w) noexcept {
    const double r = p.radius, m = p.mass;
    const double ux = p.u[0], uy = p.u[1], uz = p.u[2];
    const double wm = w * m;
    return {static_cast<std::size_t>(p.species) * moments_per_point,
            {w, w * (4.0 / 3.0) * std::numbers::pi * r * r * r, wm, wm * ux, wm * uy, wm * uz, wm * ux * ux, wm * ux * uy,
             wm * ux * uz, wm * uy * uy, wm * uy * uz, wm * uz * uz}};
  }
  static void deposit(const Charge& c, double phi, double* __restrict slots) noexcept {
    const auto& q = c.q;  // written out: GCC 12 does not unroll the loop as well
    slots += c.offset;
    slots[0] += phi * q[0]; slots[1] += phi * q[1]; slots[2] += phi * q[2]; slots[3] += phi * q[3];
    slots[4] += phi * q[4]; slots[5] += phi * q[5]; slots[6] += phi * q[6]; slots[7] += phi * q[7];
    slots[8] += phi * q[8]; slots[9] += phi * q[9]; slots[10] += phi * q[10]; slots[11] += phi * q[11];
  }

  /// Per species: P' = P + ρ Δ, M' = M + P⊗Δ + Δ⊗P + ρ Δ⊗Δ.
  static void shift_reference(std::span<double, slots> moments, const std::array<double, 3>& d) noexcept {
    static constexpr std::array<std::array<std::size_t, 2>, 6> pairs{{{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}}};
    for (std::size_t s = 0; s < 2; ++s) {
      const std::span<double, moments_per_point> r = moments.subspan(s * moments_per_point).template first<moments_per_point>();
      const double rho = r[m_mass];
      const std::array<double, 3> p{r[m_px], r[m_py], r[m_pz]};
      for (std::size_t k = 0; k < 6; ++k) {
        const auto [i, j] = pairs[k];
        r[m_xx + k] += p[i] * d[j] + d[i] * p[j] + rho * d[i] * d[j];
      }
      for (std::size_t i = 0; i < 3; ++i) r[m_px + i] += rho * d[i];
    }
  }

  static void finalise(std::span<const double, slots> moments, const std::array<double, 3>& vr, Fields& f, Eigen::Index i) noexcept {
    const std::span<const double, moments_per_point> S = moments.template first<moments_per_point>();
    const std::span<const double, moments_per_point> L = moments.template last<moments_per_point>();
    f.n_S(i) = S[m_number];
    f.n_L(i) = L[m_number];
    f.n(i) = S[m_number] + L[m_number];
    f.c_S(i) = S[m_volume];
    f.c_L(i) = L[m_volume];
    f.c(i) = S[m_volume] + L[m_volume];
    f.rho_S(i) = S[m_mass];
    f.rho_L(i) = L[m_mass];
    const double rho = S[m_mass] + L[m_mass];
    f.rho(i) = rho;
    // barycentric velocity relative to v_ref
    std::array<double, 3> U{0, 0, 0};
    if (rho > 0.0)
      for (std::size_t k = 0; k < 3; ++k) U[k] = (S[m_px + k] + L[m_px + k]) / rho;
    if (rho > 0.0) {
      f.Vx(i) = U[0] + vr[0];
      f.Vy(i) = U[1] + vr[1];
      f.Vz(i) = U[2] + vr[2];
    }
    f.rhoVx(i) = S[m_px] + L[m_px] + rho * vr[0];
    // species velocities and kinetic stresses σ_I = M_I − U⊗P_I − P_I⊗U + ρ_I U⊗U
    std::array<double, 2> trace{0, 0};
    std::array<double, 6> sigma{0, 0, 0, 0, 0, 0};
    static constexpr std::array<std::array<std::size_t, 2>, 6> pairs{{{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}}};
    for (std::size_t s = 0; s < 2; ++s) {
      const std::span<const double, moments_per_point> R = s == 0 ? S : L;
      const double rs = R[m_mass];
      std::array<double, 3> Vs{0, 0, 0};
      if (rs > 0.0)
        for (std::size_t k = 0; k < 3; ++k) Vs[k] = R[m_px + k] / rs + vr[k];
      (s == 0 ? f.Vx_S : f.Vx_L)(i) = Vs[0];
      (s == 0 ? f.Vy_S : f.Vy_L)(i) = Vs[1];
      (s == 0 ? f.Vz_S : f.Vz_L)(i) = Vs[2];
      for (std::size_t k = 0; k < 6; ++k) {
        const auto [a, b] = pairs[k];
        const double sk = R[m_xx + k] - U[a] * R[m_px + b] - R[m_px + a] * U[b] + rs * U[a] * U[b];
        sigma[k] += sk;
        if (a == b) trace[s] += sk;
      }
    }
    f.sigma_xx(i) = sigma[0];
    f.sigma_xy(i) = sigma[1];
    f.sigma_xz(i) = sigma[2];
    f.sigma_yy(i) = sigma[3];
    f.sigma_yz(i) = sigma[4];
    f.sigma_zz(i) = sigma[5];
    f.T_S(i) = temperature_from_trace(trace[0], f.n_S(i));
    f.T_L(i) = temperature_from_trace(trace[1], f.n_L(i));
    f.T(i) = mixture_temperature(f.n_S(i), f.T_S(i), f.n_L(i), f.T_L(i));
    f.T_per_mass(i) = rho > 0.0 ? (trace[0] + trace[1]) / (3.0 * rho) : 0.0;
    f.cL_over_c(i) = relative_large_concentration(f.c_S(i), f.c_L(i));
    f.X(i) = segregation_index(f.n_S(i), f.n_L(i));
  }
};
static_assert(CoarseGrainingFields<BinaryMixtureFields> && ShiftsReferenceVelocity<BinaryMixtureFields>);

/// Raw moments of the default policy.
using RawMoments = BasicRawMoments<BinaryMixtureFields>;

// --------------------------------------------------------------- reduced (cheaper) policies

/// Mixture densities only (3 slots): n = Σ φ, c = Σ V_p φ, ρ = Σ m φ.  Species are not separated.
struct DensityFields {
  static constexpr std::string_view name = "Density";
  static constexpr std::size_t slots = 3;
  struct Values {
    Eigen::ArrayXd n, c, rho;
  };
  static constexpr std::array<FieldColumn<Values>, 3> table{{
      {"n", "L^-3", "number density, mixture", &Values::n},
      {"c", "1", "volume fraction (packing fraction), mixture", &Values::c},
      {"rho", "M L^-3", "mass density, mixture", &Values::rho},
  }};
  using Charge = std::array<double, slots>;
  [[nodiscard]] static Charge charge(const ParticleRef& p, double w) noexcept {
    return {w, w * (4.0 / 3.0) * std::numbers::pi * p.radius * p.radius * p.radius, w * p.mass};
  }
  static void deposit(const Charge& q, double phi, double* __restrict slots_out) noexcept {
    slots_out[0] += phi * q[0];
    slots_out[1] += phi * q[1];
    slots_out[2] += phi * q[2];
  }
  static void finalise(std::span<const double, slots> m, const std::array<double, 3>& /*vref*/, Values& v, Eigen::Index i) noexcept {
    v.n(i) = m[0];
    v.c(i) = m[1];
    v.rho(i) = m[2];
  }
};
static_assert(CoarseGrainingFields<DensityFields> && !ShiftsReferenceVelocity<DensityFields>);

/// Mixture densities, momentum and barycentric velocity (6 slots): n, c, ρ, ρV = Σ m v φ, V = ρV/ρ.
/// The momentum is accumulated relative to the snapshot's mean velocity (shift_reference).
struct MomentumFields {
  static constexpr std::string_view name = "Momentum";
  static constexpr std::size_t slots = 6;
  struct Values {
    Eigen::ArrayXd n, c, rho, Vx, Vy, Vz, rhoVx, rhoVy, rhoVz;
  };
  static constexpr std::array<FieldColumn<Values>, 9> table{{
      {"n", "L^-3", "number density, mixture", &Values::n},
      {"c", "1", "volume fraction (packing fraction), mixture", &Values::c},
      {"rho", "M L^-3", "mass density, mixture", &Values::rho},
      {"Vx", "L T^-1", "barycentric velocity x", &Values::Vx},
      {"Vy", "L T^-1", "barycentric velocity y", &Values::Vy},
      {"Vz", "L T^-1", "barycentric velocity z", &Values::Vz},
      {"rhoVx", "M L^-2 T^-1", "momentum density (mass flux) x", &Values::rhoVx},
      {"rhoVy", "M L^-2 T^-1", "momentum density (mass flux) y", &Values::rhoVy},
      {"rhoVz", "M L^-2 T^-1", "momentum density (mass flux) z", &Values::rhoVz},
  }};
  static constexpr std::array<std::string_view, 1> notes{"undefined values written as 0: velocities where rho=0"};
  using Charge = std::array<double, slots>;
  [[nodiscard]] static Charge charge(const ParticleRef& p, double w) noexcept {
    const double wm = w * p.mass;
    return {w, w * (4.0 / 3.0) * std::numbers::pi * p.radius * p.radius * p.radius, wm, wm * p.u[0], wm * p.u[1], wm * p.u[2]};
  }
  static void deposit(const Charge& q, double phi, double* __restrict slots_out) noexcept {
    slots_out[0] += phi * q[0];
    slots_out[1] += phi * q[1];
    slots_out[2] += phi * q[2];
    slots_out[3] += phi * q[3];
    slots_out[4] += phi * q[4];
    slots_out[5] += phi * q[5];
  }
  /// P' = P + ρ Δ.
  static void shift_reference(std::span<double, slots> m, const std::array<double, 3>& d) noexcept {
    for (std::size_t k = 0; k < 3; ++k) m[3 + k] += m[2] * d[k];
  }
  static void finalise(std::span<const double, slots> m, const std::array<double, 3>& vr, Values& v, Eigen::Index i) noexcept {
    const double rho = m[2];
    v.n(i) = m[0];
    v.c(i) = m[1];
    v.rho(i) = rho;
    v.rhoVx(i) = m[3] + rho * vr[0];
    v.rhoVy(i) = m[4] + rho * vr[1];
    v.rhoVz(i) = m[5] + rho * vr[2];
    if (rho > 0.0) {
      v.Vx(i) = m[3] / rho + vr[0];
      v.Vy(i) = m[4] / rho + vr[1];
      v.Vz(i) = m[5] / rho + vr[2];
    }
  }
};
static_assert(CoarseGrainingFields<MomentumFields> && ShiftsReferenceVelocity<MomentumFields>);

}  // namespace granular::cg
