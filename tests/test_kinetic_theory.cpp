// Tests of granular/kinetic_theory.hpp (paper section 5, eqs. 5.3-5.23).
//
// Expected values are independent of the code: the numbers of issue 4 (checked by hand
// from the paper), closed forms written out here, finite differences, and a synthetic
// fields CSV whose X comes from the power form of (5.23) evaluated in this file.
#include <catch2/catch.hpp>

#include <granular/kinetic_theory.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "support/array_reductions.hpp"
#include "support/refused.hpp"

namespace kt = granular::kinetic_theory;
using kt::Coefficients;
using granular::testing::mean_of;

namespace {

constexpr double pi = std::numbers::pi;

/// f() must throw E whose message contains every fragment.
template <class E = std::invalid_argument>
void check_throws(const std::function<void()>& f, std::initializer_list<std::string> fragments) {
  granular::testing::refused<E>(f, fragments);
}

// ---- the synthetic cross-section ---------------------------------------------------

struct Synthetic {
  kt::Grid grid;
  kt::Field w, c, n, X, T;
};

constexpr double kRS = 0.425, kRL = 0.575;       // 2 r_S = 0.85 D, 2 r_L = 1.15 D
constexpr double kW0 = 1.1;                      // the w0 of the synthetic X
const double kMS = 8.0 * kRS * kRS * kRS;        // masses in m* (rho = rho*)
const double kML = 8.0 * kRL * kRL * kRL;

/// 40 D x 20 D section on a 0.5 D grid: a dense core (c up to 0.62) holding two cool
/// spots at y = 13 and 27, z = 9; empty (T = 0, c = n = 0) above z = 17.
/// X from the power form X = (w0^a - w^a)/(2 (w0^a + w^a)), a = 10.2 G delta_r, G = 6.49.
Synthetic make_synthetic() {
  Synthetic s;
  for (int i = 0; i <= 80; ++i) s.grid.y.push_back(0.5 * i);
  for (int k = 0; k <= 40; ++k) s.grid.z.push_back(0.5 * k);
  const auto ny = static_cast<Eigen::Index>(s.grid.ny()), nz = static_cast<Eigen::Index>(s.grid.nz());
  s.w.resize(ny, nz); s.c.resize(ny, nz); s.n.resize(ny, nz); s.X.resize(ny, nz); s.T.resize(ny, nz);
  const double dr = kRL / kRS - 1.0;
  const double a = 10.2 * 6.49 * dr;
  const double r = 0.5 * (kRS + kRL);
  const double m = kMS + kML;
  for (Eigen::Index i = 0; i < ny; ++i)
    for (Eigen::Index k = 0; k < nz; ++k) {
      const double y = s.grid.y[static_cast<std::size_t>(i)], z = s.grid.z[static_cast<std::size_t>(k)];
      if (z > 17.0) {
        s.w(i, k) = std::nan(""); s.T(i, k) = 0.0; s.c(i, k) = 0.0; s.n(i, k) = 0.0; s.X(i, k) = std::nan("");
        continue;
      }
      const double w = 1.3 - 0.35 * (std::exp(-((y - 13) * (y - 13) / 20 + (z - 9) * (z - 9) / 8)) +
                                     std::exp(-((y - 27) * (y - 27) / 20 + (z - 9) * (z - 9) / 8)));
      const double c = 0.3 + 0.32 * std::exp(-((y - 20) * (y - 20) / 200 + (z - 9) * (z - 9) / 20));
      s.w(i, k) = w;
      s.T(i, k) = 0.5 * m * w * w;  // w^2 = 2T/(m g D) with g = D = 1
      s.c(i, k) = c;
      s.n(i, k) = 3.0 * c / (4.0 * pi * r * r * r);
      const double pa = std::pow(kW0, a), pw = std::pow(w, a);
      s.X(i, k) = 0.5 * (pa - pw) / (pa + pw);
    }
  return s;
}

/// Writes the synthetic section as a fields CSV (contract columns, z fastest).
void write_fields_csv(const std::string& path, const Synthetic& s) {
  std::ofstream o(path);
  o.precision(17);
  o << "# synthetic fields for test_kinetic_theory\n# units: lengths D, T m* g D\n";
  o << "y,z,n,n_S,n_L,c,c_S,c_L,rho,Vx,Vy,Vz,T,T_S,T_L,cL_over_c,X\n";
  for (std::size_t i = 0; i < s.grid.ny(); ++i)
    for (std::size_t k = 0; k < s.grid.nz(); ++k) {
      const auto I = static_cast<Eigen::Index>(i), K = static_cast<Eigen::Index>(k);
      const double n = s.n(I, K), X = s.X(I, K);
      const double nL = std::isfinite(X) ? n * (0.5 + X) : 0.0, nS = std::isfinite(X) ? n * (0.5 - X) : 0.0;
      o << s.grid.y[i] << ',' << s.grid.z[k] << ',' << n << ',' << nS << ',' << nL << ',' << s.c(I, K)
        << ",0,0,0,10,0,0," << s.T(I, K) << ',' << s.T(I, K) << ',' << s.T(I, K) << ",0.5,"
        << (std::isfinite(X) ? X : std::nan("")) << '\n';
    }
}

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("granular_kt_" + name)).string();
}

kt::FieldsTable parse(const std::string& text, const std::string& name = "mem.csv") {
  std::istringstream in(text);
  return kt::parse_fields_csv(in, name);
}

}  // namespace

// =======================================================================================
// Scalar formulas: the numbers of issue 4
// =======================================================================================

TEST_CASE("lambda, G, c_M and the exponent at c = 0.59 (issue 4 values)", "[kt][scalar]") {
  CHECK(kt::lambda(0.59) == Approx(1.008440).margin(5e-7));
  CHECK(kt::radial_distribution(0.59, 0.697156) == Approx(6.490).margin(1e-3));
  // c_M from G(0.59) = 6.49: 11 (c_M - 0.59) = 5.69 (c_M - 0.49) -> c_M = 3.7019/5.31
  CHECK(kt::default_c_M == Approx(3.7019 / 5.31).epsilon(1e-14));
  CHECK(kt::default_c_M == Approx(0.697156).margin(1e-6));
  CHECK(kt::radial_distribution(0.59) == Approx(6.49).epsilon(1e-12));
  CHECK(kt::critical_volume_fraction(0.59, 6.49) == Approx(0.6971563).margin(1e-7));
  CHECK(kt::segregation_exponent(6.49, 0.35) == Approx(23.169).margin(1e-3));
  CHECK(kt::segregation_exponent(6.49, 0.35) == Approx(10.2 * 6.49 * 0.35).epsilon(1e-14));
  CHECK(kt::segregation_exponent(6.49, 0.35, Coefficients::exact) ==
        Approx(2 * 5.0686 * 6.49 * 0.35).epsilon(1e-4));
}

TEST_CASE("X(w; w0) of (5.23): issue values and the power form", "[kt][scalar]") {
  const double a = 23.169;
  CHECK(kt::segregation_index(1.05, 1.0, a) == Approx(-0.25592).margin(1e-5));
  CHECK(kt::segregation_index(0.95, 1.0, a) == Approx(0.26646).margin(1e-5));
  // scale invariance w -> k w, w0 -> k w0 and agreement with 1/2 (w0^a - w^a)/(w0^a + w^a)
  for (double q : {0.8, 0.9, 0.97, 1.0, 1.02, 1.1, 1.25}) {
    const double w0 = 1.3, w = q * w0;
    const double power = 0.5 * (std::pow(w0, a) - std::pow(w, a)) / (std::pow(w0, a) + std::pow(w, a));
    CHECK(kt::segregation_index(w, w0, a) == Approx(power).margin(1e-14));
  }
}

TEST_CASE("X stays in (-1/2, 1/2), vanishes at w0, is odd in ln(w/w0)", "[kt][scalar]") {
  const double a = 23.169, w0 = 0.83;
  CHECK(kt::segregation_index(w0, w0, a) == 0.0);
  double previous = 1.0;
  for (int j = -300; j <= 300; ++j) {
    const double t = j / 200.0;  // ln(w/w0) in [-1.5, 1.5]: |a t/2| up to 17
    const double X = kt::segregation_index(w0 * std::exp(t), w0, a);
    CHECK(X > -0.5);
    CHECK(X < 0.5);
    CHECK(X + kt::segregation_index(w0 * std::exp(-t), w0, a) == Approx(0.0).margin(1e-15));
    CHECK(X <= previous);  // large grains where it is cooler (a > 0)
    previous = X;
  }
  CHECK(std::abs(kt::segregation_index(100.0, 1.0, a)) <= 0.5);  // saturates, never beyond
}

TEST_CASE("coefficients of (5.20)-(5.22): exact 4.190, 6.172, 5.069 vs printed 4.2, 6.2, 5.1",
          "[kt][scalar]") {
  // coefficient of delta_r and of delta_m in the G ln w term of (5.21)
  const double cr_exact = kt::log_w_coefficient(0.59, 1.0, 0.0, Coefficients::exact);
  const double cm_exact = kt::log_w_coefficient(0.59, 0.0, 1.0, Coefficients::exact);
  CHECK(cr_exact == Approx(-4.190).margin(5e-4));
  CHECK(cm_exact == Approx(6.172).margin(5e-4));
  CHECK(cm_exact == Approx(179.0 / 29.0).epsilon(1e-14));
  CHECK(kt::log_w_coefficient(0.59, 1.0, 0.0, Coefficients::paper) == Approx(-4.2).epsilon(1e-14));
  CHECK(kt::log_w_coefficient(0.59, 0.0, 1.0, Coefficients::paper) == Approx(6.2).epsilon(1e-14));
  CHECK(kt::same_material_coefficient(0.59, Coefficients::exact) == Approx(5.069).margin(5e-4));
  CHECK(kt::same_material_coefficient(0.59, Coefficients::paper) == 5.1);
  // the printed values are the exact ones rounded to one decimal
  CHECK(std::abs(cr_exact + 4.2) < 0.05);
  CHECK(std::abs(cm_exact - 6.2) < 0.05);
  CHECK(std::abs(kt::same_material_coefficient(0.59, Coefficients::exact) - 5.1) < 0.05);
  // temperature-gradient coefficient of (5.20) = G x the above
  CHECK(kt::temperature_gradient_coefficient(0.59, 0.35, 0.525, Coefficients::exact) ==
        Approx(6.49 * 5.0686 * 0.35).epsilon(1e-4));
  CHECK(kt::temperature_gradient_coefficient(0.59, 0.35, 0.2, Coefficients::paper) ==
        Approx(6.49 * (6.2 * 0.2 - 4.2 * 0.35)).epsilon(1e-12));
  // gravity coefficient and factor: (m/2)(3 dr - 2 dm) and dm - 1.5 dr
  CHECK(kt::gravity_coefficient(2.0, 0.35, 0.2) == Approx(1.05 - 0.4).epsilon(1e-14));
  CHECK(kt::gravity_factor(0.35, 0.525) == Approx(0.0).margin(1e-15));
  CHECK(kt::same_material_delta_m(0.35) == Approx(0.525));
}

TEST_CASE("H = dG/dc against a finite difference of G", "[kt][scalar]") {
  for (double c_M : {0.64, kt::default_c_M, 0.72})
    for (double c : {0.1, 0.3, 0.5, 0.59, 0.62}) {
      if (c >= c_M - 0.01) continue;
      const double h = 1e-6;
      const double fd = (kt::radial_distribution(c + h, c_M) - kt::radial_distribution(c - h, c_M)) / (2 * h);
      CHECK(kt::radial_distribution_derivative(c, c_M) == Approx(fd).epsilon(1e-7));
    }
}

TEST_CASE("delta_r, delta_m, lambda, masses by hand", "[kt][scalar]") {
  CHECK(kt::delta_r(0.425, 0.575) == Approx(0.575 / 0.425 - 1.0));
  CHECK(kt::delta_r(1.0, 1.35) == Approx(0.35));
  CHECK(kt::delta_m(1.0, 3.0) == Approx(0.5));
  CHECK(kt::lambda(0.5) == Approx(0.5 * 2.5 / 1.5));
  CHECK(kt::mixture_radius(0.425, 0.575) == Approx(0.5));
  CHECK(kt::sphere_mass(0.5, 6.0 / pi) == Approx(1.0));  // m* of a D sphere at rho*
  CHECK(kt::number_density(0.6, 0.5) == Approx(0.6 / (pi / 6.0)));
  CHECK(kt::dimensionless_temperature(2.0, 4.0) == Approx(1.0));
  CHECK(kt::dimensionless_temperature(2.0, 1.0, 9.81, 0.01) == Approx(std::sqrt(4.0 / 0.0981)));
}

TEST_CASE("g_IJ and K_IJ (5.8-5.10) against the definition K_IJ = (2/3) pi n_I n_J r_IJ^3 g_IJ",
          "[kt][scalar]") {
  const double c = 0.55, r = 0.5, dr = 1e-4;
  const double r_S = 2 * r / (2 + dr), r_L = r_S * (1 + dr);  // r = (r_S + r_L)/2
  const double n = 3 * c / (4 * pi * r * r * r), X = 0.1;
  const double nL = n * (0.5 + X), nS = n * (0.5 - X);
  const auto g = kt::pair_radial_distributions(c, dr);
  const auto K = kt::collisional_coefficients(nL, nS, c, dr);
  const double G = kt::radial_distribution(c);
  const double l = c * (3 - c) / (2 - c);
  CHECK(g.LS == Approx(G / c).epsilon(1e-14));
  CHECK(g.LL == Approx(G / c * (1 + 0.5 * l * dr)).epsilon(1e-14));
  // (5.8b), (5.9b), (5.10b) follow from the definition to first order in delta_r
  CHECK(K.LL == Approx(kt::collisional_coefficient(nL, nL, 2 * r_L, g.LL)).epsilon(1e-6));
  CHECK(K.SS == Approx(kt::collisional_coefficient(nS, nS, 2 * r_S, g.SS)).epsilon(1e-6));
  CHECK(K.LS == Approx(kt::collisional_coefficient(nL, nS, r_L + r_S, g.LS)).epsilon(1e-12));
  CHECK(K.LS == Approx(4 * G * nL * nS / n).epsilon(1e-14));
  // the printed (5.9a) (Carnahan-Starling, 10.23 at c = 0.59 vs G/c = 11) does not
  // reproduce (5.9b) in the dense core: off by 7 %
  const double n59 = 3 * 0.59 / (4 * pi * r * r * r);
  const auto K59 = kt::collisional_coefficients(0.5 * n59, 0.5 * n59, 0.59, dr);
  const double K_SS_printed =
      kt::collisional_coefficient(0.5 * n59, 0.5 * n59, 2 * r_S, kt::g_SS_as_printed(0.59, dr));
  CHECK(K_SS_printed / K59.SS == Approx(1.41 / (2 * 0.41 * 0.41 * 0.41) / 11.0).epsilon(1e-3));
  CHECK(std::abs(K_SS_printed / K59.SS - 1.0) > 0.05);
  CHECK(kt::g_SS_as_printed(0.5, 0.0) == Approx(1.5 / (2 * 0.125)));
}

TEST_CASE("partial pressures sum to the mixture pressure (5.3), (5.17)", "[kt][scalar]") {
  const double c = 0.58, r = 0.5, T = 0.3;
  const double n = 3 * c / (4 * pi * r * r * r);
  const auto K = kt::collisional_coefficients(0.3 * n, 0.7 * n, c, 0.0);
  const auto p = kt::partial_pressures(K, T);
  CHECK(p.L == Approx((K.LL + K.LS) * T));
  CHECK(p.S == Approx((K.SS + K.LS) * T));
  const double G = kt::radial_distribution(c);
  CHECK(p.L + p.S == Approx(4 * n * G * T).epsilon(1e-13));
  CHECK(kt::mixture_pressure(n, G, T) == Approx(4 * n * G * T));
  CHECK(kt::mixture_pressure_from_concentration(c, r, T) == Approx(3 * c * G * T / (pi * r * r * r)));
  CHECK(kt::mixture_pressure_from_concentration(c, r, T) == Approx(kt::mixture_pressure(n, G, T)).epsilon(1e-13));
}

TEST_CASE("chemical potential derivatives (5.11) and K_T (5.12) by hand", "[kt][scalar]") {
  const double nL = 0.6, nS = 0.4, c = 0.59, T = 2.0, dr = 0.35;
  const double n = 1.0, X = 0.1, H = kt::radial_distribution_derivative(c);
  const auto d = kt::chemical_potential_derivatives(nL, nS, c, T, dr);
  CHECK(d.dmuL_dnL == Approx(4.0 / n * (1 + 6 * 0.4 * dr) * c * H * T));
  CHECK(d.dmuL_dnS == Approx(4.0 / n * (1 - 6 * X * dr) * c * H * T));
  const auto dk = kt::chemical_potential_derivatives(nL, nS, c, T, dr, kt::default_c_M, true);
  CHECK(dk.dmuL_dnL - d.dmuL_dnL == Approx(T / nL));
  CHECK(kt::thermal_diffusion_coefficient(1.0, 1.0, 0.35, 0.525) == Approx(0.25 / 29 * (-2.1 + 33.075)));
  CHECK(kt::thermal_diffusion_coefficient_dense(1.0, 1.0, 0.35, 0.525, 6.49) ==
        Approx(3.0 / 29 * 0.25 * 6.49 * (-0.7 + 11.025)));
}

TEST_CASE("D_LS (5.5): Chapman-Enskog value, symmetric in L <-> S", "[kt][scalar]") {
  const double n = 1.2, g = 11.0, T = 0.7, mL = 1.52, mS = 0.61, rLS = 1.0;
  const double mu = mL * mS / (mL + mS);
  const double ce = 3.0 / (8.0 * n * g * rLS * rLS) * std::sqrt(T / (2 * pi * mu));
  CHECK(kt::diffusion_coefficient(n, g, T, mL, mS, rLS) == Approx(ce).epsilon(1e-13));
  CHECK(kt::diffusion_coefficient(n, g, T, mS, mL, rLS) == Approx(ce).epsilon(1e-13));
  // as printed (2 m_L T): a factor sqrt(m_L/m) off and not symmetric
  CHECK(kt::diffusion_coefficient_as_printed(n, g, T, mL, mS, rLS) ==
        Approx(ce * std::sqrt(mL / (mL + mS))).epsilon(1e-13));
  CHECK(kt::diffusion_coefficient_as_printed(n, g, T, mS, mL, rLS) !=
        Approx(kt::diffusion_coefficient_as_printed(n, g, T, mL, mS, rLS)));
}

TEST_CASE("local diffusion velocity (5.20): value and physical signs", "[kt][scalar]") {
  const double r_S = 0.425, r_L = 0.575, c = 0.59, T = 0.5;
  const double dr = r_L / r_S - 1, dm = 1.5 * dr, m = 1.0;
  const kt::SpherePair p{r_S, r_L, 0.5 * m * (1 - dm), 0.5 * m * (1 + dm)};
  const double n = 3 * c / (4 * pi * 0.125);
  const double G = 6.49;  // G(0.59) with the default c_M
  const double mu = p.m_L * p.m_S / m;
  const double D = 3.0 / (8.0 * n * (G / c) * 1.0) * std::sqrt(T / (2 * pi * mu));
  const double A = G * (2 * (3 + 1.0084397163) - 708.0 / 58 + 1.5 * 179.0 / 29) * dr;
  SECTION("temperature gradient only: large grains go towards the cold") {
    kt::LocalState s{0.5 * n, 0.5 * n, c, T, {0, 0, 0.2}, {0, 0, 0}};
    const Eigen::Vector3d v = kt::diffusion_velocity(s, p, Eigen::Vector3d::Zero(), dm);
    CHECK(v.z() == Approx(-D * A * 0.2 / T).epsilon(1e-6));
    CHECK(v.z() < 0);
    CHECK(v.x() == 0.0);
    CHECK(v.y() == 0.0);
  }
  SECTION("X gradient only: Fickian (down the gradient of X)") {
    kt::LocalState s{0.5 * n, 0.5 * n, c, T, {0, 0, 0}, {0, 0.1, 0}};
    const Eigen::Vector3d v = kt::diffusion_velocity(s, p, Eigen::Vector3d::Zero(), dm);
    CHECK(v.y() == Approx(-D * 4.0 * 0.1).epsilon(1e-12));
  }
  SECTION("equal sizes, heavier large species: it sinks under gravity") {
    const kt::SpherePair q{0.5, 0.5, 0.8, 1.2};
    kt::LocalState s{0.5 * n, 0.5 * n, c, T, {0, 0, 0}, {0, 0, 0}};
    const Eigen::Vector3d v = kt::diffusion_velocity(s, q, Eigen::Vector3d(0, 0, -1), 0.2);
    const double Dq = 3.0 / (8.0 * n * (G / c)) * std::sqrt(T / (2 * pi * (0.8 * 1.2 / 2.0)));
    CHECK(v.z() == Approx(-Dq * (2.0 / 2) * (-0.4) * (-1.0) / T).epsilon(1e-12));
    CHECK(v.z() < 0);
  }
}

// =======================================================================================
// Validation
// =======================================================================================

TEST_CASE("out-of-range parameters throw std::invalid_argument naming parameter, value, range",
          "[kt][validation]") {
  const double nan = std::nan("");
  // c outside (0, c_M)
  check_throws([] { kt::radial_distribution(0.75); }, {"radial_distribution", "c = 0.75", "(0, c_M)"});
  check_throws([] { kt::radial_distribution(0.0); }, {"c = 0", "(0, c_M)"});
  check_throws([] { kt::radial_distribution(0.65, 0.6); }, {"c = 0.65", "(0, c_M) = (0, 0.6)"});
  check_throws([=] { kt::radial_distribution_derivative(nan); }, {"c = nan"});
  check_throws([] { kt::pair_radial_distributions(-0.1, 0.3); }, {"c = -0.1"});
  check_throws([] { kt::lambda(1.2); }, {"lambda", "c = 1.2", "(0, 1)"});
  // c_M outside (0.49, 1)
  check_throws([] { kt::radial_distribution(0.3, 0.45); }, {"c_M = 0.45", "(0.49, 1)"});
  check_throws([] { kt::radial_distribution(0.3, 1.0); }, {"c_M = 1", "(0.49, 1)"});
  check_throws([] { kt::critical_volume_fraction(0.59, 1.0); }, {"G = 1"});
  // T <= 0
  check_throws([] { kt::partial_pressures({1, 1, 1}, 0.0); }, {"partial_pressures", "T = 0", "(0, inf)"});
  check_throws([] { kt::dimensionless_temperature(-1.0, 1.0); }, {"T = -1", "(0, inf)"});
  check_throws([] { kt::mixture_pressure(1.0, 6.0, -2.0); }, {"T = -2"});
  check_throws([] { kt::chemical_potential_derivatives(1, 1, 0.5, 0.0, 0.1); }, {"T = 0"});
  check_throws([] { kt::diffusion_coefficient(1, 1, 0.0, 1, 1, 1); }, {"T = 0"});
  // masses and radii <= 0
  check_throws([] { kt::delta_m(0.0, 1.0); }, {"delta_m", "m_S = 0", "(0, inf)"});
  check_throws([] { kt::delta_m(1.0, -3.0); }, {"m_L = -3"});
  check_throws([] { kt::delta_r(0.0, 1.0); }, {"delta_r", "r_S = 0"});
  check_throws([] { kt::delta_r(1.0, -1.0); }, {"r_L = -1"});
  check_throws([] { kt::mixture_radius(-0.5, 1.0); }, {"r_S = -0.5"});
  check_throws([] { kt::diffusion_coefficient(1, 1, 1, 0.0, 1, 1); }, {"m_L = 0"});
  check_throws([] { kt::diffusion_coefficient(1, 1, 1, 1, 1, 0.0); }, {"r_LS = 0"});
  check_throws([] { kt::sphere_mass(0.0, 1.0); }, {"radius = 0"});
  check_throws([] { kt::gravity_coefficient(0.0, 0.1, 0.1); }, {"m = 0"});
  // w <= 0
  check_throws([] { kt::segregation_index(0.0, 1.0, 23.0); }, {"segregation_index", "w = 0", "(0, inf)"});
  check_throws([] { kt::segregation_index(1.0, -1.0, 23.0); }, {"w0 = -1"});
  check_throws([=] { kt::segregation_index(1.0, 1.0, nan); }, {"a = nan"});
  // densities
  check_throws([] { kt::collisional_coefficients(-1.0, 1.0, 0.5, 0.1); }, {"n_L = -1", "[0, inf)"});
  check_throws([] { kt::collisional_coefficients(0.0, 0.0, 0.5, 0.1); }, {"n_L + n_S = 0"});
  // local diffusion velocity
  check_throws([] {
    kt::diffusion_velocity({0.0, 1.0, 0.5, 1.0, {0, 0, 0}, {0, 0, 0}}, {0.4, 0.6, 1, 1}, {0, 0, -1}, 0.0);
  }, {"diffusion_velocity", "n_L = 0"});
}

TEST_CASE("field-level validation: threshold, sizes, model parameters", "[kt][validation]") {
  const Synthetic s = make_synthetic();
  kt::SegregationModel model;
  check_throws([&] { kt::theory_region(s.c, 1.5); }, {"threshold = 1.5", "[0, 1]"});
  check_throws([&] { kt::theory_region(s.c, -0.1); }, {"threshold = -0.1", "[0, 1]"});
  {
    auto m = model;
    m.threshold = 2.0;
    check_throws([&] { kt::predict_segregation(s.grid, s.w, s.c, s.n, s.X, m); }, {"threshold = 2", "[0, 1]"});
  }
  {
    auto m = model;
    m.c_M = 0.3;
    check_throws([&] { kt::predict_segregation(s.grid, s.w, s.c, s.n, s.X, m); }, {"c_M = 0.3", "(0.49, 1)"});
  }
  {
    auto m = model;
    m.c_uniform = 0.71;
    check_throws([&] { kt::predict_segregation(s.grid, s.w, s.c, s.n, s.X, m); }, {"c = 0.71", "(0, c_M)"});
  }
  {
    auto m = model;
    m.r_L = 0.0;
    check_throws([&] { kt::predict_segregation(s.grid, s.w, s.c, s.n, s.X, m); }, {"r_L = 0"});
  }
  {
    auto m = model;
    m.m_S = -1.0;
    check_throws([&] { kt::predict_segregation(s.grid, s.w, s.c, s.n, s.X, m); }, {"m_S = -1"});
  }
  check_throws([&] { kt::predict_segregation(s.grid, s.w, s.c, s.n, s.X, model, 0.0); }, {"w0 = 0", "(0, inf)"});
  // mismatched sizes
  const kt::Field small = kt::Field::Zero(3, 4);
  check_throws([&] { kt::predict_segregation(s.grid, small, s.c, s.n, s.X, model); },
               {"w is 3 x 4", "81 x 41", "mismatched"});
  std::vector<double> wv(s.w.data(), s.w.data() + s.w.size());
  std::vector<double> cv(s.c.data(), s.c.data() + s.c.size() - 1);
  check_throws([&] { kt::predict_segregation(s.grid.y, s.grid.z, wv, cv, wv, wv, model); },
               {"c has 3320", "3321", "mismatched"});
  check_throws([&] { kt::dimensionless_temperature(kt::Field::Constant(2, 2, -1.0), 1.0); }, {"T(0, 0) = -1"});
  // the region must hold both species to fix w0
  const kt::Field pureL = kt::Field::Constant(s.X.rows(), s.X.cols(), 0.5);
  check_throws([&] { kt::predict_segregation(s.grid, s.w, s.c, s.n, pureL, model); },
               {"mean X_measured", "(-0.5, 0.5)"});
  check_throws([&] { kt::predict_segregation(s.grid, s.w, s.c, s.n, s.X * 0.0 + 0.7, model); },
               {"X_measured at cell", "[-0.5, 0.5]"});
  kt::Grid bad = s.grid;
  bad.y[3] = bad.y[2];
  check_throws([&] { kt::predict_segregation(bad, s.w, s.c, s.n, s.X, model); }, {"strictly increasing"});
  // an empty cell (w = NaN) inside the region c > threshold
  kt::Field w_hole = s.w;
  w_hole(40, 18) = std::nan("");
  check_throws([&] { kt::predict_segregation(s.grid, w_hole, s.c, s.n, s.X, model); },
               {"inside the region", "iy = 40, iz = 18"});
  check_throws([&] { kt::compare_segregation(s.grid, s.X, s.X, kt::Mask::Constant(81, 41, false)); },
               {"no cell to compare"});
}

// =======================================================================================
// Field-level API on the synthetic section, through the CSV reader
// =======================================================================================

TEST_CASE("synthetic section: CSV round trip, w0 recovery, conservation, metrics", "[kt][fields]") {
  const Synthetic s = make_synthetic();
  const std::string path = temp_path("fields.csv");
  write_fields_csv(path, s);
  const kt::FieldsTable t = kt::read_fields_csv(path);
  std::remove(path.c_str());

  REQUIRE(t.grid.ny() == 81);
  REQUIRE(t.grid.nz() == 41);
  CHECK(t.grid.y.front() == 0.0);
  CHECK(t.grid.y.back() == 40.0);
  CHECK(t.grid.z.back() == 20.0);
  CHECK(t.comments.size() == 2);
  CHECK(t.columns.size() == kt::fields_csv_columns().size());
  CHECK(t.field("c")(26, 18) == Approx(s.c(26, 18)).epsilon(1e-15));  // y = 13, z = 9

  const double m = kMS + kML;
  const kt::Field w = kt::dimensionless_temperature(t.field("T"), m);
  CHECK(w(26, 18) == Approx(s.w(26, 18)).epsilon(1e-14));
  CHECK(std::isnan(w(0, 40)));  // empty cell above the flow

  kt::SegregationModel model;
  model.r_S = kRS;
  model.r_L = kRL;
  const auto pred = kt::predict_segregation(t.grid, w, t.field("c"), t.field("n"), t.field("X"), model);

  // the paper's exponent a = 10.2 G dr and the w0 the field was made with
  CHECK(pred.exponent == Approx(10.2 * 6.49 * (kRL / kRS - 1)).epsilon(1e-12));
  CHECK(pred.w0 == Approx(kW0).epsilon(1e-10));
  CHECK(pred.w0_solved);
  CHECK(std::abs(pred.residual) < 1e-8);
  // conservation checked here from the returned field (uniform cells inside the region)
  double NL_meas = 0, NL_pred = 0;
  std::size_t cells = 0;
  for (Eigen::Index i = 0; i < 81; ++i)
    for (Eigen::Index k = 0; k < 41; ++k)
      if (s.c(i, k) > 0.5) {
        ++cells;
        NL_meas += s.n(i, k) * (0.5 + s.X(i, k));
        NL_pred += s.n(i, k) * (0.5 + pred.X(i, k));
      }
  CHECK(cells == pred.region_cells);
  CHECK(std::abs(NL_pred / NL_meas - 1) < 1e-8);
  double max_diff = 0;
  for (Eigen::Index i = 0; i < s.X.size(); ++i)
    if (std::isfinite(s.X.data()[i])) max_diff = std::max(max_diff, std::abs(pred.X.data()[i] - s.X.data()[i]));
  CHECK(max_diff < 1e-9);
  CHECK(std::isnan(pred.X(0, 40)));

  const auto metrics = kt::compare_segregation(t.grid, t.field("X"), pred.X, pred.region);
  CHECK(metrics.cells == cells);
  CHECK(metrics.rms < 1e-9);
  CHECK(metrics.correlation == Approx(1.0).margin(1e-9));
  // spots: maxima of X at the cool spots y = 13 and 27, z = 9 (to one grid step)
  CHECK(metrics.max_measured_left.y == Approx(13.0).margin(0.5));
  CHECK(metrics.max_measured_left.z == Approx(9.0).margin(0.5));
  CHECK(metrics.max_measured_right.y == Approx(27.0).margin(0.5));
  CHECK(metrics.max_predicted_left.y == metrics.max_measured_left.y);
  CHECK(metrics.max_predicted_right.z == metrics.max_measured_right.z);
  CHECK(metrics.max_predicted.value == Approx(metrics.max_measured.value).margin(1e-9));
  CHECK(metrics.min_predicted.y == metrics.min_measured.y);
}

TEST_CASE("conservation to 1e-8 when X_measured is not a solution; given w0", "[kt][fields]") {
  Synthetic s = make_synthetic();
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> U(-0.08, 0.08);
  for (Eigen::Index i = 0; i < s.X.size(); ++i)
    if (std::isfinite(s.X.data()[i])) s.X.data()[i] = std::clamp(0.7 * s.X.data()[i] + U(rng), -0.5, 0.5);
  kt::SegregationModel model;
  model.r_S = kRS;
  model.r_L = kRL;
  for (auto coeffs : {Coefficients::paper, Coefficients::exact}) {
    model.coefficients = coeffs;
    const auto pred = kt::predict_segregation(s.grid, s.w, s.c, s.n, s.X, model);
    double NL_meas = 0, NL_pred = 0;
    for (Eigen::Index i = 0; i < s.X.size(); ++i)
      if (s.c.data()[i] > 0.5) {
        NL_meas += s.n.data()[i] * (0.5 + s.X.data()[i]);
        NL_pred += s.n.data()[i] * (0.5 + pred.X.data()[i]);
      }
    CHECK(std::abs(NL_pred / NL_meas - 1) < 1e-8);
    CHECK(std::abs(pred.residual) < 1e-8);
    const auto metrics = kt::compare_segregation(s.grid, s.X, pred.X, pred.region);
    CHECK(metrics.rms > 0.01);
    CHECK(metrics.correlation > 0.5);
    CHECK(metrics.correlation < 1.0);
  }
  // w0 given: X is (5.23) with that w0, written out here
  model.coefficients = Coefficients::paper;
  const auto given = kt::predict_segregation(s.grid, s.w, s.c, s.n, s.X, model, 1.05);
  CHECK_FALSE(given.w0_solved);
  CHECK(given.w0 == Approx(1.05).epsilon(1e-14));
  const double a = 10.2 * 6.49 * (kRL / kRS - 1);
  CHECK(given.X(26, 18) == Approx(0.5 * (std::pow(1.05, a) - std::pow(s.w(26, 18), a)) /
                                  (std::pow(1.05, a) + std::pow(s.w(26, 18), a))).margin(1e-13));
  // the span overload gives the same result
  std::vector<double> wv(s.w.data(), s.w.data() + s.w.size()), cv(s.c.data(), s.c.data() + s.c.size()),
      nv(s.n.data(), s.n.data() + s.n.size()), Xv(s.X.data(), s.X.data() + s.X.size());
  const auto viaspan = kt::predict_segregation(s.grid.y, s.grid.z, wv, cv, nv, Xv, model, 1.05);
  CHECK(viaspan.X(26, 18) == given.X(26, 18));
}

TEST_CASE("different materials: (5.21) integrated along z against a closed form", "[kt][fields]") {
  // w = 1 + 0.02 z on every vertical line, c uniform 0.6 -> int_{z_ref}^z dz/w^2 =
  // (1/w(z_ref) - 1/w(z))/0.02; atanh(2X) = F0 - bG ln w - beta cos(theta) I.
  kt::Grid grid;
  for (int i = 0; i <= 10; ++i) grid.y.push_back(i * 1.0);
  for (int k = 0; k <= 200; ++k) grid.z.push_back(2.0 + 0.05 * k);
  const Eigen::Index ny = 11, nz = 201;
  kt::Field w(ny, nz), c = kt::Field::Constant(ny, nz, 0.6), n = kt::Field::Constant(ny, nz, 1.0);
  for (Eigen::Index i = 0; i < ny; ++i)
    for (Eigen::Index k = 0; k < nz; ++k) w(i, k) = 1.0 + 0.02 * grid.z[static_cast<std::size_t>(k)];
  kt::SegregationModel model;
  model.r_S = 0.45;
  model.r_L = 0.55;
  model.m_S = 1.0;
  model.m_L = 3.0;
  model.same_material = false;
  model.cos_theta = std::cos(30.0 * pi / 180.0);
  const double dr = 0.55 / 0.45 - 1, dm = 0.5;
  const double bG = 6.49 * (6.2 * dm - 4.2 * dr), beta = dm - 1.5 * dr;
  const kt::Field X0 = kt::Field::Zero(ny, nz);
  const auto pred = kt::predict_segregation(grid, w, c, n, X0, model, 1.1);
  CHECK(pred.bG == Approx(bG).epsilon(1e-12));
  CHECK(pred.beta == Approx(beta).epsilon(1e-12));
  CHECK(pred.z_ref == 2.0);
  const double F0 = bG * std::log(1.1);
  for (Eigen::Index k = 0; k < nz; k += 20) {
    const double z = grid.z[static_cast<std::size_t>(k)], wz = 1 + 0.02 * z;
    const double I = (1.0 / 1.04 - 1.0 / wz) / 0.02;
    const double expected = 0.5 * std::tanh(F0 - bG * std::log(wz) - beta * model.cos_theta * I);
    CHECK(pred.X(5, k) == Approx(expected).margin(1e-6));
  }
  // heavier large grains (beta > 0 here) are pushed down by gravity relative to (5.23)
  CHECK(beta > 0);
  // with delta_m = 1.5 delta_r exactly, the general path reduces to (5.23)
  model.m_L = (1 + 1.5 * dr) / (1 - 1.5 * dr);  // (m_L - m_S)/(m_L + m_S) = 1.5 dr
  model.m_S = 1.0;
  REQUIRE(kt::delta_m(model.m_S, model.m_L) == Approx(1.5 * dr).epsilon(1e-12));
  const auto same = kt::predict_segregation(grid, w, c, n, X0, model, 1.1);
  CHECK(std::abs(same.beta) < 1e-12);
  for (Eigen::Index k = 0; k < nz; k += 25)
    CHECK(same.X(3, k) == Approx(kt::segregation_index(w(3, k), 1.1, 2 * 5.1 * 6.49 * dr)).margin(1e-10));
  // and conservation by bisection in the general path
  model.m_L = 3.0;
  kt::Field Xm = kt::Field::Constant(ny, nz, 0.1);
  const auto solved = kt::predict_segregation(grid, w, c, n, Xm, model);
  CHECK(std::abs(solved.residual) < 1e-8);
  CHECK((mean_of(solved.X) - 0.1) == Approx(0.0).margin(2e-3));  // n uniform; edge cells weigh half
}

TEST_CASE("finite-difference gradients and the diffusion-velocity field", "[kt][fields]") {
  kt::Grid grid;
  for (int i = 0; i <= 60; ++i) grid.y.push_back(0.25 * i);
  for (int k = 0; k <= 60; ++k) grid.z.push_back(0.25 * k);
  const Eigen::Index N = 61;
  SECTION("gradient of a quadratic is exact in the interior") {
    kt::Field f(N, N);
    for (Eigen::Index i = 0; i < N; ++i)
      for (Eigen::Index k = 0; k < N; ++k) {
        const double y = grid.y[static_cast<std::size_t>(i)], z = grid.z[static_cast<std::size_t>(k)];
        f(i, k) = 3 * y * y - 2 * y * z + z;
      }
    const auto g = kt::gradient(grid, f);
    CHECK(g.d_dy(30, 20) == Approx(6 * 7.5 - 2 * 5.0).epsilon(1e-12));
    CHECK(g.d_dz(30, 20) == Approx(-2 * 7.5 + 1).epsilon(1e-12));
    CHECK(g.d_dz(30, 0) == Approx(-2 * 7.5 + 1).epsilon(1e-12));  // one-sided, linear in z
  }
  SECTION("v_L - v_S vanishes on the steady solution (5.23), exact coefficients") {
    // same material, c uniform = 0.59, X from (5.23) with the exact exponent: the three
    // terms of (5.20) cancel; finite differences leave O(h^2).
    kt::SegregationModel model;  // r_S = 0.425, r_L = 0.575
    model.coefficients = Coefficients::exact;
    const double dr = 0.575 / 0.425 - 1;
    const double a = 2 * 5.0686035705551 * 6.49 * dr;
    kt::Field T(N, N), X(N, N), c = kt::Field::Constant(N, N, 0.59);
    const double m = model.m_S + model.m_L;
    for (Eigen::Index i = 0; i < N; ++i)
      for (Eigen::Index k = 0; k < N; ++k) {
        const double y = grid.y[static_cast<std::size_t>(i)], z = grid.z[static_cast<std::size_t>(k)];
        const double w = 1.0 + 0.04 * std::sin(0.3 * y) * std::cos(0.2 * z);
        T(i, k) = 0.5 * m * w * w;
        X(i, k) = 0.5 * (1 - std::pow(w, a)) / (1 + std::pow(w, a));
      }
    auto max_interior = [&](const kt::DiffusionVelocityField& f) {
      double vmax = 0;
      for (Eigen::Index i = 2; i < N - 2; ++i)
        for (Eigen::Index k = 2; k < N - 2; ++k) vmax = std::max({vmax, std::abs(f.vy(i, k)), std::abs(f.vz(i, k))});
      return vmax;
    };
    const auto v = kt::diffusion_velocity(grid, T, c, X, model, 0.6);
    CHECK(v.skipped_cells == 0);
    // scale: the temperature-gradient term alone (X uniform)
    const double scale = max_interior(kt::diffusion_velocity(grid, T, c, kt::Field::Zero(N, N), model, 0.6));
    CHECK(scale > 0);
    CHECK(max_interior(v) < 2e-3 * scale);  // O(h^2) finite-difference residue (5e-4 seen)
    // the rounded coefficients (5.1 vs 5.069) leave a residue of ~0.6 %: the test discriminates
    model.coefficients = Coefficients::paper;
    CHECK(max_interior(kt::diffusion_velocity(grid, T, c, X, model, 0.6)) > 3e-3 * scale);
    // streamwise component: gravity only, (3 dr - 2 dm) = 0 for the same material
    CHECK(std::abs(v.vx(30, 30)) < 1e-15);
  }
  SECTION("cells where (5.20) is undefined are NaN and counted") {
    kt::SegregationModel model;
    kt::Field T = kt::Field::Constant(N, N, 0.5), X = kt::Field::Zero(N, N), c = kt::Field::Constant(N, N, 0.55);
    X(10, 10) = 0.5;   // only large grains
    c(20, 20) = 0.70;  // above c_M
    T(30, 30) = 0.0;   // empty
    c(30, 30) = 0.0;
    const auto v = kt::diffusion_velocity(grid, T, c, X, model, 0.5);
    CHECK(std::isnan(v.vz(10, 10)));
    CHECK(std::isnan(v.vz(20, 20)));
    CHECK(std::isnan(v.vz(30, 30)));
    CHECK(v.skipped_cells == 2);
    CHECK(v.vz(40, 40) == Approx(0.0).margin(1e-15));
  }
}

// =======================================================================================
// CSV reader
// =======================================================================================

TEST_CASE("fields CSV reader: comments, column order, row order, NaN values", "[kt][csv]") {
  const auto t = parse("# comment\n\nz,X,y,T\n# inside\n0,0.1,0,1\n1,0.2,0,2\n0,nan,2.5,3\n1,-0.4,2.5,4\n");
  REQUIRE(t.grid.ny() == 2);
  REQUIRE(t.grid.nz() == 2);
  CHECK(t.grid.y[1] == 2.5);
  CHECK(t.field("T")(0, 1) == 2.0);
  CHECK(t.field("T")(1, 0) == 3.0);
  CHECK(std::isnan(t.field("X")(1, 0)));
  CHECK(t.field("X")(1, 1) == -0.4);
  // rows in any order rebuild the same grid
  const auto u = parse("y,z,T\n2.5,1,4\n0,0,1\n2.5,0,3\n0,1,2\n");
  CHECK(u.field("T")(1, 1) == 4.0);
  CHECK(u.field("T")(0, 1) == 2.0);
  CHECK(u.has("T"));
  CHECK_FALSE(u.has("X"));
}

TEST_CASE("fields CSV reader rejects malformed files with file name and line number", "[kt][csv]") {
  using E = std::runtime_error;
  check_throws<E>([] { parse("# only comments\n", "a.csv"); }, {"a.csv:1", "no header"});
  check_throws<E>([] { parse("y,z,T\n", "b.csv"); }, {"b.csv:1", "no data rows"});
  check_throws<E>([] { parse("y,T\n0,1\n", "c.csv"); }, {"c.csv:1", "'z' is missing"});
  check_throws<E>([] { parse("y,z,T,T\n0,0,1,1\n", "d.csv"); }, {"d.csv:1", "duplicate column 'T'"});
  check_throws<E>([] { parse("#\ny,z,T\n0,0,1\n0,1\n", "e.csv"); }, {"e.csv:4", "expected 3", "found 2"});
  check_throws<E>([] { parse("y,z,T\n0,0,1\n0,1,abc\n", "f.csv"); }, {"f.csv:3", "column 'T'", "'abc'"});
  check_throws<E>([] { parse("y,z,T\n0,0,1\n0,1,1.5x\n", "g.csv"); }, {"g.csv:3", "'1.5x'"});
  check_throws<E>([] { parse("y,z,T\n0,0,1\n0,nan,1\n", "h.csv"); }, {"h.csv:3", "'z' must be finite"});
  check_throws<E>([] { parse("y,z,T\n0,0,1\n0,1,1\n1,0,1\n1,0,2\n", "i.csv"); }, {"i.csv:5", "duplicate grid point", "line 4"});
  check_throws<E>([] { parse("y,z,T\n0,0,1\n0,1,1\n1,0,1\n", "j.csv"); }, {"j.csv:4", "full grid", "4 rows expected"});
  check_throws<E>([] { parse("y,z,T\n0,0,\n", "k.csv"); }, {"k.csv:2", "'' is not a number"});
  check_throws<E>([] { parse("y,,T\n0,0,1\n", "l.csv"); }, {"l.csv:1", "empty name"});
  check_throws<E>([] { parse("y,z\n0,0\n", "m.csv").field("T"); }, {"m.csv", "'T' is missing"});
  check_throws<E>([] { kt::read_fields_csv("/nonexistent/dir/fields.csv"); }, {"/nonexistent/dir/fields.csv", "cannot open"});
}
