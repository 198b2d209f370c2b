// granular/kt/formulas.hpp -- scalar formulas of the kinetic theory of dense binary
// mixtures used in section 5 of the paper (equations 5.3-5.23).
//
// Units: any consistent system. The granular temperature T is an ENERGY (mass x
// velocity^2), as in the kinetic theory (p = nT in a dilute gas); number densities are
// per volume; radii are lengths; masses are masses. The dimensionless helpers use the
// paper's scales: lengths in D, masses in m*, T in m* g D, velocities in sqrt(gD).
//
// Approximations (the paper's): linear in the small quantities
//   delta_r = r_L/r_S - 1 and delta_m = (m_L - m_S)/(m_L + m_S),
// products of X = (n_L - n_S)/(2n) with delta_r, delta_m neglected, only the terms that
// dominate in the dense limit retained. Departures from the printed equations are marked
// "PAPER:" below and listed in docs/kinetic_theory.md.
//
// Standard library and Eigen only.
#pragma once

#include <cmath>
#include <numbers>
#include <string>

#include <Eigen/Core>

#include "validation.hpp"

namespace granular::kinetic_theory {

// ---------------------------------------------------------------------------------------
// Constants
// ---------------------------------------------------------------------------------------

/// Prefactor 5.69 and freezing fraction 0.49 of Torquato's (1995) dense radial
/// distribution function G/c = 5.69 (c_M - 0.49)/(c_M - c) (text after eq. 5.10).
inline constexpr double torquato_prefactor = 5.69;
inline constexpr double torquato_freezing_fraction = 0.49;

/// The uniform mixture concentration of the dense core assumed in section 5 (text before
/// eq. 5.21), and the value G(0.59) = 6.49 the paper quotes there.
inline constexpr double paper_concentration = 0.59;
inline constexpr double paper_G = 6.49;

/// c_M for which Torquato's G gives G(c) = G_value: solving
///   G/c = 5.69 (c_M - 0.49)/(c_M - c)  for c_M  gives
///   c_M = (G - 5.69*0.49) / (G/c - 5.69).
/// Constexpr, no validation (see critical_volume_fraction() for the checked version).
constexpr double critical_volume_fraction_unchecked(double c, double G_value) {
  return (G_value - torquato_prefactor * torquato_freezing_fraction) /
         (G_value / c - torquato_prefactor);
}

/// Default critical volume fraction c_M = 0.6971563...: the paper does not print c_M; its
/// statement G = 6.49 at c = 0.59 (before eq. 5.21) fixes it through Torquato's form.
inline constexpr double default_c_M =
    critical_volume_fraction_unchecked(paper_concentration, paper_G);

/// Which coefficients of eqs. (5.20)-(5.23) a function uses:
///  - exact: computed from lambda(c): 4[(3+lambda)/2 - 177/58] delta_r + (179/29) delta_m,
///           which at c = 0.59 is -4.190 delta_r + 6.172 delta_m (5.069 delta_r for the same
///           material);
///  - paper: the rounded values printed in (5.21)-(5.23): 6.2 delta_m - 4.2 delta_r,
///           5.1 delta_r and the exponent 10.2 G delta_r.
enum class Coefficients { exact, paper };

inline const char* to_string(Coefficients c) { return c == Coefficients::exact ? "exact" : "paper"; }

// ---------------------------------------------------------------------------------------
// Size and mass contrasts, mixture sphere
// ---------------------------------------------------------------------------------------

/// delta_r = r_L/r_S - 1 (dimensionless; text before eq. 5.8). Radii > 0 (any length unit).
inline double delta_r(double r_S, double r_L) {
  detail::require_positive("delta_r", "r_S", r_S);
  detail::require_positive("delta_r", "r_L", r_L);
  return r_L / r_S - 1.0;
}

/// delta_m = (m_L - m_S)/(m_L + m_S) = (m_L - m_S)/m (dimensionless; before eq. 5.8).
inline double delta_m(double m_S, double m_L) {
  detail::require_positive("delta_m", "m_S", m_S);
  detail::require_positive("delta_m", "m_L", m_L);
  return (m_L - m_S) / (m_L + m_S);
}

/// delta_m of two spheres of the same material, to the linear order of the theory:
/// delta_m = 1.5 delta_r (text after eq. 5.21). The exact value ((1+dr)^3-1)/((1+dr)^3+1)
/// is 0.422 instead of 0.525 at delta_r = 0.35; the theory is linear, so the paper (and
/// this library, in the same-material case) uses 1.5 delta_r.
inline double same_material_delta_m(double dr) {
  detail::require_finite("same_material_delta_m", "delta_r", dr);
  return 1.5 * dr;
}

/// Radius of the 'mixture sphere' r = (r_S + r_L)/2 (section 2 and text after eq. 5.10).
inline double mixture_radius(double r_S, double r_L) {
  detail::require_positive("mixture_radius", "r_S", r_S);
  detail::require_positive("mixture_radius", "r_L", r_L);
  return 0.5 * (r_S + r_L);
}

/// Mass of a sphere (4/3) pi r^3 rho_p. With r in D and rho_p in units of the paper's
/// reference density rho* = 6 m*/(pi D^3), the mass in m* is 8 r^3 rho_p.
inline double sphere_mass(double radius, double material_density) {
  detail::require_positive("sphere_mass", "radius", radius);
  detail::require_positive("sphere_mass", "material_density", material_density);
  return 4.0 / 3.0 * std::numbers::pi * radius * radius * radius * material_density;
}

/// Number density of the mixture from its concentration, n = 3c/(4 pi r^3) (eqs. 5.14,
/// 5.17; the (1 + 3 X delta_r) correction of c is neglected as in 5.17). Units 1/length^3.
inline double number_density(double c, double r) {
  detail::require_open("number_density", "c", c, 0.0, 1.0);
  detail::require_positive("number_density", "r", r);
  return 3.0 * c / (4.0 * std::numbers::pi * r * r * r);
}

// ---------------------------------------------------------------------------------------
// lambda, G, H
// ---------------------------------------------------------------------------------------

/// lambda(c) = c (3 - c)/(2 - c) (dimensionless; text before eq. 5.8). c in (0, 1).
inline double lambda(double c) {
  detail::require_open("lambda", "c", c, 0.0, 1.0);
  return c * (3.0 - c) / (2.0 - c);
}

namespace detail {
inline void check_c_M(std::string_view where, double c_M) {
  require_open(where, "c_M", c_M, torquato_freezing_fraction, 1.0);
}
inline void check_c(std::string_view where, double c, double c_M) {
  check_c_M(where, c_M);
  require_open(where, "c", c, 0.0, c_M, "(0, c_M) = (0, " + format_number(c_M) + ")");
}
}  // namespace detail

/// Dense radial distribution function at contact of the mixture sphere (Torquato 1995),
/// G(c) = c * 5.69 (c_M - 0.49)/(c_M - c)   (text after eq. 5.10; dimensionless).
/// c in (0, c_M), c_M in (0.49, 1). G(0.59; c_M = 0.697156) = 6.490.
inline double radial_distribution(double c, double c_M = default_c_M) {
  detail::check_c("radial_distribution", c, c_M);
  return c * torquato_prefactor * (c_M - torquato_freezing_fraction) / (c_M - c);
}

/// H = dG/dc = (G/c) c_M/(c_M - c)  (text after eq. 5.11; dimensionless). The paper
/// writes G (c_M/c)/(c_M - c), the same expression.
inline double radial_distribution_derivative(double c, double c_M = default_c_M) {
  detail::check_c("radial_distribution_derivative", c, c_M);
  const double G_over_c = torquato_prefactor * (c_M - torquato_freezing_fraction) / (c_M - c);
  return G_over_c * c_M / (c_M - c);
}

/// c_M for which G(c) = G_value (checked version of critical_volume_fraction_unchecked).
inline double critical_volume_fraction(double c, double G_value) {
  detail::require_open("critical_volume_fraction", "c", c, 0.0, 1.0);
  detail::require_positive("critical_volume_fraction", "G", G_value);
  const double c_M = critical_volume_fraction_unchecked(c, G_value);
  if (!(c_M > c && c_M > torquato_freezing_fraction && c_M < 1.0))
    detail::throw_out_of_range("critical_volume_fraction", "G", G_value,
                               "giving c_M in (max(c, 0.49), 1)");
  return c_M;
}

// ---------------------------------------------------------------------------------------
// Pair radial distributions g_IJ and collisional coefficients K_IJ (eqs. 5.3, 5.8-5.10)
// ---------------------------------------------------------------------------------------

struct PairRadialDistributions {
  double LL;  ///< g_LL (5.8a)
  double SS;  ///< g_SS (5.9a, consistent form, see below)
  double LS;  ///< g_LS (5.10a)
};

/// g_LL = (G/c)(1 + 0.5 lambda delta_r)  (5.8a),
/// g_SS = (G/c)(1 - 0.5 lambda delta_r)  (5.9a, consistent form),
/// g_LS = G/c                            (5.10a); dimensionless.
/// PAPER: (5.9a) prints g_SS = (2 - c)/(2 (1 - c)^3) (1 - 0.5 lambda delta_r), i.e. the
/// Carnahan-Starling g0 of a singularity at c = 1, while (5.8a), (5.10a) and the K_SS of
/// (5.9b) use Torquato's G/c. With the printed g_SS, K_SS = (2/3) pi n_S^2 (2 r_S)^3 g_SS
/// would not reduce to (5.9b); the form here does (to first order in delta_r). The printed
/// version is g_SS_as_printed().
inline PairRadialDistributions pair_radial_distributions(double c, double dr,
                                                         double c_M = default_c_M) {
  detail::check_c("pair_radial_distributions", c, c_M);
  detail::require_finite("pair_radial_distributions", "delta_r", dr);
  const double G_over_c = radial_distribution(c, c_M) / c;
  const double l = lambda(c);
  return {G_over_c * (1.0 + 0.5 * l * dr), G_over_c * (1.0 - 0.5 * l * dr), G_over_c};
}

/// g_SS exactly as printed in (5.9a): (2 - c)/(2 (1 - c)^3) (1 - 0.5 lambda delta_r).
inline double g_SS_as_printed(double c, double dr) {
  detail::require_open("g_SS_as_printed", "c", c, 0.0, 1.0);
  detail::require_finite("g_SS_as_printed", "delta_r", dr);
  const double omc = 1.0 - c;
  return (2.0 - c) / (2.0 * omc * omc * omc) * (1.0 - 0.5 * lambda(c) * dr);
}

/// Definition after (5.3): K_IJ = (2/3) pi n_I n_J r_IJ^3 g_IJ, r_IJ = r_I + r_J.
/// Units: 1/volume (so that p = K T is a pressure).
inline double collisional_coefficient(double n_I, double n_J, double r_IJ, double g_IJ) {
  detail::require_non_negative("collisional_coefficient", "n_I", n_I);
  detail::require_non_negative("collisional_coefficient", "n_J", n_J);
  detail::require_positive("collisional_coefficient", "r_IJ", r_IJ);
  detail::require_positive("collisional_coefficient", "g_IJ", g_IJ);
  return 2.0 / 3.0 * std::numbers::pi * n_I * n_J * r_IJ * r_IJ * r_IJ * g_IJ;
}

struct CollisionalCoefficients {
  double LL;  ///< K_LL (5.8b)
  double SS;  ///< K_SS (5.9b)
  double LS;  ///< K_LS = K_SL (5.10b)
};

/// Dense-limit K_IJ (units 1/volume), with n = n_L + n_S and G = G(c):
///   K_LL = 4 (n_L^2/n) G [1 + 0.5 (3 + lambda) delta_r]   (5.8b)
///   K_SS = 4 (n_S^2/n) G [1 - 0.5 (3 + lambda) delta_r]   (5.9b)
///   K_LS = 4 G n_L n_S / n                                (5.10b)
/// n_L, n_S >= 0 with n > 0; c in (0, c_M).
inline CollisionalCoefficients collisional_coefficients(double n_L, double n_S, double c,
                                                        double dr, double c_M = default_c_M) {
  constexpr std::string_view where = "collisional_coefficients";
  detail::require_non_negative(where, "n_L", n_L);
  detail::require_non_negative(where, "n_S", n_S);
  detail::require_positive(where, "n_L + n_S", n_L + n_S);
  detail::check_c(where, c, c_M);
  detail::require_finite(where, "delta_r", dr);
  const double n = n_L + n_S;
  const double G = radial_distribution(c, c_M);
  const double s = 0.5 * (3.0 + lambda(c)) * dr;
  return {4.0 * n_L * n_L / n * G * (1.0 + s), 4.0 * n_S * n_S / n * G * (1.0 - s),
          4.0 * G * n_L * n_S / n};
}

struct PartialPressures {
  double L;  ///< p_L
  double S;  ///< p_S
};

/// Partial pressures p_L = (K_LL + K_LS) T, p_S = (K_SS + K_SL) T  (5.3a,b); units of
/// pressure when K is per volume and T an energy. T > 0.
inline PartialPressures partial_pressures(const CollisionalCoefficients& K, double T) {
  detail::require_positive("partial_pressures", "T", T);
  detail::require_non_negative("partial_pressures", "K_LL", K.LL);
  detail::require_non_negative("partial_pressures", "K_SS", K.SS);
  detail::require_non_negative("partial_pressures", "K_LS", K.LS);
  return {(K.LL + K.LS) * T, (K.SS + K.LS) * T};
}

/// Mixture pressure in the dense limit P = 4 n G T  (5.17); n per volume, T energy.
inline double mixture_pressure(double n, double G, double T) {
  detail::require_positive("mixture_pressure", "n", n);
  detail::require_positive("mixture_pressure", "G", G);
  detail::require_positive("mixture_pressure", "T", T);
  return 4.0 * n * G * T;
}

/// P = 3 c G(c) T/(pi r^3)  (5.17, second form), r the mixture-sphere radius.
inline double mixture_pressure_from_concentration(double c, double r, double T,
                                                  double c_M = default_c_M) {
  detail::check_c("mixture_pressure_from_concentration", c, c_M);
  detail::require_positive("mixture_pressure_from_concentration", "r", r);
  detail::require_positive("mixture_pressure_from_concentration", "T", T);
  return 3.0 * c * radial_distribution(c, c_M) * T / (std::numbers::pi * r * r * r);
}

// ---------------------------------------------------------------------------------------
// Chemical potential, thermal diffusion, diffusion coefficient (eqs. 5.5, 5.11, 5.12)
// ---------------------------------------------------------------------------------------

struct ChemicalPotentialDerivatives {
  double dmuL_dnL;  ///< d mu_L / d n_L  (energy x volume)
  double dmuL_dnS;  ///< d mu_L / d n_S  (energy x volume)
};

/// (5.11a,b) with H = H(c), X = (n_L - n_S)/(2n):
///   d mu_L/d n_L = (4/n)(1 + 6 (n_S/n) delta_r) c H T,
///   d mu_L/d n_S = (4/n)(1 - 6 X delta_r) c H T.
/// PAPER: (5.11a) keeps only the dense (collisional) part. Eq. (5.13) also contains the
/// kinetic part T/n_L of d mu_L/d n_L (the term (n/n_L) grad n_L, which gives the
/// n^2/(n_L n_S) grad X of (5.20)). include_kinetic_part = true adds it.
inline ChemicalPotentialDerivatives chemical_potential_derivatives(
    double n_L, double n_S, double c, double T, double dr, double c_M = default_c_M,
    bool include_kinetic_part = false) {
  constexpr std::string_view where = "chemical_potential_derivatives";
  detail::require_non_negative(where, "n_L", n_L);
  detail::require_non_negative(where, "n_S", n_S);
  detail::require_positive(where, "n_L + n_S", n_L + n_S);
  detail::check_c(where, c, c_M);
  detail::require_positive(where, "T", T);
  detail::require_finite(where, "delta_r", dr);
  if (include_kinetic_part) detail::require_positive(where, "n_L", n_L);
  const double n = n_L + n_S;
  const double X = (n_L - n_S) / (2.0 * n);
  const double cHT = c * radial_distribution_derivative(c, c_M) * T;
  double a = 4.0 / n * (1.0 + 6.0 * n_S / n * dr) * cHT;
  if (include_kinetic_part) a += T / n_L;
  return {a, 4.0 / n * (1.0 - 6.0 * X * dr) * cHT};
}

/// Thermal-diffusion coefficient exactly as printed in (5.12) (dimensionless):
///   K_T = n_L n_S/(29 n^2) (-6 delta_r + 63 delta_m).
/// PAPER: in (5.13) (and 5.16) the corresponding term (1/T) K_T grad T appears as
/// (3/29)(n_L n_S/n^2) G (-2 delta_r + 21 delta_m) grad T/T, i.e. multiplied by G; only
/// with that factor do (5.16) and (5.19) give the coefficients 177/58 and 179/116 of
/// (5.20) (checked by hand). Use thermal_diffusion_coefficient_dense() for the form that
/// (5.13)-(5.23) actually use.
inline double thermal_diffusion_coefficient(double n_L, double n_S, double dr, double dm) {
  constexpr std::string_view where = "thermal_diffusion_coefficient";
  detail::require_non_negative(where, "n_L", n_L);
  detail::require_non_negative(where, "n_S", n_S);
  detail::require_positive(where, "n_L + n_S", n_L + n_S);
  detail::require_finite(where, "delta_r", dr);
  detail::require_finite(where, "delta_m", dm);
  const double n = n_L + n_S;
  return n_L * n_S / (29.0 * n * n) * (-6.0 * dr + 63.0 * dm);
}

/// K_T in the dense form used in (5.13): G n_L n_S/(29 n^2) (-6 delta_r + 63 delta_m).
inline double thermal_diffusion_coefficient_dense(double n_L, double n_S, double dr, double dm,
                                                  double G) {
  detail::require_positive("thermal_diffusion_coefficient_dense", "G", G);
  return G * thermal_diffusion_coefficient(n_L, n_S, dr, dm);
}

/// Binary diffusion coefficient (5.5), consistent form (units length^2/time):
///   D_LS = (3/2) (1/(n g_LS)) (2 m T/(pi m_L m_S))^{1/2} / (8 r_LS^2),  m = m_L + m_S,
/// equal to the Chapman-Enskog value 3/(8 n g_LS r_LS^2) (T/(2 pi mu))^{1/2} with the
/// reduced mass mu = m_L m_S/m.
/// PAPER: (5.5) prints 2 m_L T in the square root. That is dimensionally possible but
/// makes D_LS = ... (2T/(pi m_S))^{1/2} asymmetric in L <-> S, which a binary diffusion
/// coefficient cannot be, and it misses the Chapman-Enskog limit; m = m_L + m_S (the m of
/// the rest of section 5) is used. The printed form is diffusion_coefficient_as_printed().
/// n > 0 per volume, g_LS > 0, T > 0 energy, masses > 0, r_LS = r_L + r_S > 0.
namespace detail {
/// (3/2) / (n g_LS) (2 m_num T / (pi m_L m_S))^{1/2} / (8 r_LS^2), with validation.
inline double diffusion_coefficient_with(std::string_view where, double m_num, double n, double g_LS,
                                         double T, double m_L, double m_S, double r_LS) {
  detail::require_positive(where, "n", n);
  detail::require_positive(where, "g_LS", g_LS);
  detail::require_positive(where, "T", T);
  detail::require_positive(where, "m_L", m_L);
  detail::require_positive(where, "m_S", m_S);
  detail::require_positive(where, "r_LS", r_LS);
  return 1.5 / (n * g_LS) * std::sqrt(2.0 * m_num * T / (std::numbers::pi * m_L * m_S)) /
         (8.0 * r_LS * r_LS);
}
}  // namespace detail

inline double diffusion_coefficient(double n, double g_LS, double T, double m_L, double m_S,
                                    double r_LS) {
  return detail::diffusion_coefficient_with("diffusion_coefficient", m_L + m_S, n, g_LS, T, m_L,
                                            m_S, r_LS);
}

/// D_LS with the 2 m_L T of the printed (5.5) (see diffusion_coefficient()).
inline double diffusion_coefficient_as_printed(double n, double g_LS, double T, double m_L,
                                               double m_S, double r_LS) {
  return detail::diffusion_coefficient_with("diffusion_coefficient_as_printed", m_L, n, g_LS, T,
                                            m_L, m_S, r_LS);
}

// ---------------------------------------------------------------------------------------
// Coefficients of (5.20)-(5.23)
// ---------------------------------------------------------------------------------------

/// Coefficient of G ln w in (5.21) (dimensionless), i.e. the temperature-gradient
/// coefficient of (5.20) divided by G:
///   exact: 4 [ ((3 + lambda)/2 - 177/58) delta_r + (179/116) delta_m ]
///          = -4.190 delta_r + 6.172 delta_m at c = 0.59 (lambda = 1.00844);
///   paper: 6.2 delta_m - 4.2 delta_r (5.21).
/// c in (0, 1) (only lambda(c) is needed).
inline double log_w_coefficient(double c, double dr, double dm,
                                Coefficients which = Coefficients::paper) {
  detail::require_open("log_w_coefficient", "c", c, 0.0, 1.0);
  detail::require_finite("log_w_coefficient", "delta_r", dr);
  detail::require_finite("log_w_coefficient", "delta_m", dm);
  if (which == Coefficients::paper) return 6.2 * dm - 4.2 * dr;
  return 4.0 * ((0.5 * (3.0 + lambda(c)) - 177.0 / 58.0) * dr + 179.0 / 116.0 * dm);
}

/// Same-material coefficient s with (6.2 delta_m - 4.2 delta_r) = s delta_r for
/// delta_m = 1.5 delta_r (5.22): exact 2(3 + lambda) - 708/58 + 1.5*179/29 = 5.069 at
/// c = 0.59; paper 5.1.
inline double same_material_coefficient(double c, Coefficients which = Coefficients::paper) {
  detail::require_open("same_material_coefficient", "c", c, 0.0, 1.0);
  if (which == Coefficients::paper) return 5.1;
  return log_w_coefficient(c, 1.0, 1.5, Coefficients::exact);
}

/// Temperature-gradient coefficient of (5.20), multiplying grad T / T (dimensionless):
///   exact: 4 G [ ((3 + lambda)/2 - 177/58) delta_r + (179/116) delta_m ],
///   paper: G (6.2 delta_m - 4.2 delta_r);  G = G(c; c_M), lambda = lambda(c).
inline double temperature_gradient_coefficient(double c, double dr, double dm,
                                               Coefficients which = Coefficients::exact,
                                               double c_M = default_c_M) {
  detail::check_c("temperature_gradient_coefficient", c, c_M);
  return radial_distribution(c, c_M) * log_w_coefficient(c, dr, dm, which);
}

/// Gravity coefficient of (5.20), multiplying g/T: (m/2)(3 delta_r - 2 delta_m), m =
/// m_L + m_S (units of mass).
inline double gravity_coefficient(double m, double dr, double dm) {
  detail::require_positive("gravity_coefficient", "m", m);
  detail::require_finite("gravity_coefficient", "delta_r", dr);
  detail::require_finite("gravity_coefficient", "delta_m", dm);
  return 0.5 * m * (3.0 * dr - 2.0 * dm);
}

/// Dimensionless gravity factor beta = delta_m - 1.5 delta_r of (5.21), whose right-hand
/// side is -beta cos(theta)/w^2 k (zero for the same material).
inline double gravity_factor(double dr, double dm) {
  detail::require_finite("gravity_factor", "delta_r", dr);
  detail::require_finite("gravity_factor", "delta_m", dm);
  return dm - 1.5 * dr;
}

/// Exponent a of (5.23), a = 2 s G delta_r with s = same_material_coefficient(c, which):
/// paper: a = 10.2 G delta_r (= 23.169 for G = 6.49, delta_r = 0.35); exact: 10.137 G dr.
/// G > 0 is given explicitly (usually radial_distribution(c)); c only enters via lambda.
inline double segregation_exponent(double G, double dr, Coefficients which = Coefficients::paper,
                                   double c = paper_concentration) {
  detail::require_positive("segregation_exponent", "G", G);
  detail::require_finite("segregation_exponent", "delta_r", dr);
  return 2.0 * same_material_coefficient(c, which) * G * dr;
}

/// Dimensionless temperature w = (2T/(m g D))^{1/2}, m = m_L + m_S (after 5.21).
/// T > 0 (energy), m > 0, g > 0, D > 0 in one consistent system. In the paper's units
/// (T in m* g D, m in m*) call with g = D = 1.
inline double dimensionless_temperature(double T, double m, double g = 1.0, double D = 1.0) {
  detail::require_positive("dimensionless_temperature", "T", T);
  detail::require_positive("dimensionless_temperature", "m", m);
  detail::require_positive("dimensionless_temperature", "g", g);
  detail::require_positive("dimensionless_temperature", "D", D);
  return std::sqrt(2.0 * T / (m * g * D));
}

/// Segregation index of the same-material solution (5.23) (dimensionless):
///   X = (1/2)(w0^a - w^a)/(w0^a + w^a) = -(1/2) tanh((a/2) ln(w/w0)),
/// evaluated in the tanh form (no overflow of w^a). w > 0, w0 > 0, a finite.
/// X is in (-1/2, 1/2) (reaching +-1/2 only by round-off for |a ln(w/w0)| > ~37), zero at
/// w = w0, odd in ln(w/w0); for a > 0 large grains (X > 0) sit where w < w0 (cooler).
inline double segregation_index(double w, double w0, double a) {
  detail::require_positive("segregation_index", "w", w);
  detail::require_positive("segregation_index", "w0", w0);
  detail::require_finite("segregation_index", "a", a);
  return -0.5 * std::tanh(0.5 * a * std::log(w / w0));
}

/// X from the potential of (5.21): atanh(2X) + b G ln w = F, i.e. X = tanh(F - bG ln w)/2.
/// Here bG = log_w_coefficient * G (dimensionless), F the local value of the potential.
inline double segregation_index_from_potential(double F, double bG, double w) {
  detail::require_positive("segregation_index_from_potential", "w", w);
  detail::require_finite("segregation_index_from_potential", "F", F);
  detail::require_finite("segregation_index_from_potential", "bG", bG);
  return 0.5 * std::tanh(F - bG * std::log(w));
}

// ---------------------------------------------------------------------------------------
// Diffusion velocity (5.20)
// ---------------------------------------------------------------------------------------

/// The local state needed by (5.20).
struct LocalState {
  double n_L;               ///< number density of large spheres (1/volume), > 0
  double n_S;               ///< number density of small spheres (1/volume), > 0
  double c;                 ///< mixture concentration, (0, c_M)
  double T;                 ///< mixture granular temperature (energy), > 0
  Eigen::Vector3d grad_T;   ///< grad T (energy/length)
  Eigen::Vector3d grad_X;   ///< grad X (1/length)
};

/// The pair of spheres.
struct SpherePair {
  double r_S;  ///< radius of the small spheres (length), > 0
  double r_L;  ///< radius of the large spheres (length), > 0
  double m_S;  ///< mass of a small sphere, > 0
  double m_L;  ///< mass of a large sphere, > 0
};

/// Diffusion velocity v_L - v_S from (5.20), with Fick's sign (units length/time):
///   (v_L - v_S)/D_LS = -[ A grad T/T + (m/2)(3 delta_r - 2 delta_m) g/T + n^2/(n_L n_S) grad X ]
/// with A = temperature_gradient_coefficient(c, delta_r, delta_m, which), D_LS from the
/// consistent (5.5) with g_LS = G(c)/c and r_LS = r_L + r_S, g the gravity vector.
/// delta_m is taken from the masses (for the same material pass m_L/m_S consistent with
/// delta_m = 1.5 delta_r, or use the field-level API's same_material switch).
/// PAPER: (5.4), and with it (5.13), (5.16) and (5.20), is printed without the minus sign
/// of the Chapman-Enskog / Fick relation v_L - v_S = -(n^2/(n_L n_S)) D_LS (d_L + ...).
/// As printed, a gradient of X would drive large grains up their own concentration
/// gradient (anti-diffusion), heavier grains of equal size would rise under gravity and
/// large grains would move towards higher temperature -- the opposite of what section 1 of
/// the paper states and of the steady solution (5.23) (X largest where w is smallest). The
/// overall sign does not change the steady state v_L = v_S used in (5.21)-(5.23); it is
/// restored here.
/// PAPER: (5.16)+(5.19) also produce a term 24 G delta_r grad X (from -12 G delta_r grad X
/// in 5.19) that (5.20) does not print; it is not included (see docs/kinetic_theory.md).
inline Eigen::Vector3d diffusion_velocity(const LocalState& s, const SpherePair& p,
                                          const Eigen::Vector3d& g, double dm,
                                          Coefficients which = Coefficients::exact,
                                          double c_M = default_c_M) {
  constexpr std::string_view where = "diffusion_velocity";
  detail::require_positive(where, "n_L", s.n_L);
  detail::require_positive(where, "n_S", s.n_S);
  detail::check_c(where, s.c, c_M);
  detail::require_positive(where, "T", s.T);
  detail::require_positive(where, "r_S", p.r_S);
  detail::require_positive(where, "r_L", p.r_L);
  detail::require_positive(where, "m_S", p.m_S);
  detail::require_positive(where, "m_L", p.m_L);
  detail::require_finite(where, "delta_m", dm);
  const double dr = p.r_L / p.r_S - 1.0;
  const double n = s.n_L + s.n_S;
  const double G = radial_distribution(s.c, c_M);
  const double D =
      diffusion_coefficient(n, G / s.c, s.T, p.m_L, p.m_S, p.r_L + p.r_S);
  const double A = temperature_gradient_coefficient(s.c, dr, dm, which, c_M);
  const double B = gravity_coefficient(p.m_L + p.m_S, dr, dm);
  return -D * (A * s.grad_T / s.T + B * g / s.T + n * n / (s.n_L * s.n_S) * s.grad_X);
}

}  // namespace granular::kinetic_theory
