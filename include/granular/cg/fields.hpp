#pragma once
// granular/cg/fields.hpp — raw kernel moments and the continuum fields derived from them.
//
// For every sample point r and species I ∈ {S, L} one pass over the particles accumulates
//     Σ φ_p,  Σ V_p φ_p,  Σ m_p φ_p,  Σ m_p u_p φ_p,  Σ m_p u_p ⊗ u_p φ_p,       φ_p = φ(r − r_p),
// with V_p = 4π r_p³/3 and u_p = v_p − v_ref (v_ref: a reference velocity, the snapshot's
// mass-weighted mean velocity; the fields are Galilean invariant and subtracting it keeps the
// fluctuation moments free of cancellation error).  The fields (paper section 2) follow:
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

#include <array>
#include <cstddef>
#include <string_view>
#include <vector>

namespace granular::cg {

/// Number of raw moments per species and sample point.
inline constexpr std::size_t moments_per_point = 12;
/// Moment slots: number, volume, mass, momentum (3), second moment (xx, xy, xz, yy, yz, zz).
enum Moment : std::size_t { m_number = 0, m_volume, m_mass, m_px, m_py, m_pz, m_xx, m_xy, m_xz, m_yy, m_yz, m_zz };

/// Below this volume fraction c_L/c is reported as 0 (undefined).
inline constexpr double empty_volume_fraction = 1e-12;

/// Kernel-weighted sums at `points` sample points; layout species[I][point * 12 + moment].
struct RawMoments {
  std::size_t points = 0;
  std::array<std::vector<double>, 2> species;
  std::array<double, 3> reference_velocity{0, 0, 0};  ///< v_ref [L T^-1]

  RawMoments() = default;
  explicit RawMoments(std::size_t n, std::array<double, 3> vref = {0, 0, 0})
      : points(n), species{std::vector<double>(n * moments_per_point, 0.0), std::vector<double>(n * moments_per_point, 0.0)},
        reference_velocity(vref) {}

  /// Re-express the moments relative to another reference velocity (exact algebra:
  /// P' = P + ρ Δ, M' = M + P⊗Δ + Δ⊗P + ρ Δ⊗Δ with Δ = v_ref,old − v_ref,new).
  void shift_reference(const std::array<double, 3>& new_reference) {
    const std::array<double, 3> d{reference_velocity[0] - new_reference[0], reference_velocity[1] - new_reference[1],
                                  reference_velocity[2] - new_reference[2]};
    if (d[0] == 0.0 && d[1] == 0.0 && d[2] == 0.0) return;
    static constexpr std::array<std::array<std::size_t, 2>, 6> pairs{{{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}}};
    for (auto& s : species)
      for (std::size_t g = 0; g < points; ++g) {
        double* r = s.data() + g * moments_per_point;
        const double rho = r[m_mass];
        const std::array<double, 3> p{r[m_px], r[m_py], r[m_pz]};
        for (std::size_t k = 0; k < 6; ++k) {
          const auto [i, j] = pairs[k];
          r[m_xx + k] += p[i] * d[j] + d[i] * p[j] + rho * d[i] * d[j];
        }
        for (std::size_t i = 0; i < 3; ++i) r[m_px + i] += rho * d[i];
      }
    reference_velocity = new_reference;
  }
  /// Add `other` (same points), first shifting a copy to this reference velocity.
  RawMoments& add(const RawMoments& other) {
    if (other.reference_velocity != reference_velocity) {
      RawMoments o = other;
      o.shift_reference(reference_velocity);
      return add(o);
    }
    for (std::size_t s = 0; s < 2; ++s)
      for (std::size_t k = 0; k < species[s].size(); ++k) species[s][k] += other.species[s][k];
    return *this;
  }
  RawMoments& scale(double f) {
    for (auto& s : species)
      for (double& v : s) v *= f;
    return *this;
  }
  void clear() {
    for (auto& s : species) std::fill(s.begin(), s.end(), 0.0);
  }
};

/// The continuum fields, one value per sample point (see the header comment for definitions).
struct Fields {
  Eigen::ArrayXd n, n_S, n_L, c, c_S, c_L, rho, rho_S, rho_L;
  Eigen::ArrayXd Vx, Vy, Vz, Vx_S, Vy_S, Vz_S, Vx_L, Vy_L, Vz_L;
  Eigen::ArrayXd sigma_xx, sigma_xy, sigma_xz, sigma_yy, sigma_yz, sigma_zz;
  Eigen::ArrayXd T, T_S, T_L, T_per_mass, cL_over_c, X, rhoVx;
};

/// Name, unit and meaning of one field column (units: L length, M mass, T time of the input).
struct FieldInfo {
  std::string_view name;
  std::string_view unit;
  std::string_view description;
  Eigen::ArrayXd Fields::*member;
};

/// All fields, in CSV column order.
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

/// Derive the fields from raw moments (one pass over the points).
[[nodiscard]] inline Fields derive_fields(const RawMoments& raw) {
  const std::size_t N = raw.points;
  Fields f = make_fields(N);
  const auto& vr = raw.reference_velocity;
  for (std::size_t g = 0; g < N; ++g) {
    const auto i = static_cast<Eigen::Index>(g);
    const double* S = raw.species[0].data() + g * moments_per_point;
    const double* L = raw.species[1].data() + g * moments_per_point;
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
      const double* R = s == 0 ? S : L;
      const double rs = R[m_mass];
      std::array<double, 3> Vs{0, 0, 0};
      if (rs > 0.0)
        for (std::size_t k = 0; k < 3; ++k) Vs[k] = R[m_px + k] / rs + vr[k];
      Eigen::ArrayXd* vx = s == 0 ? &f.Vx_S : &f.Vx_L;
      Eigen::ArrayXd* vy = s == 0 ? &f.Vy_S : &f.Vy_L;
      Eigen::ArrayXd* vz = s == 0 ? &f.Vz_S : &f.Vz_L;
      (*vx)(i) = Vs[0];
      (*vy)(i) = Vs[1];
      (*vz)(i) = Vs[2];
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
  return f;
}

}  // namespace granular::cg
