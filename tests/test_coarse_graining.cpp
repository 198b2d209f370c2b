// Tests of granular/coarse_graining.hpp.  Every expected value is independent of the code under
// test: analytic kernel integrals, lattice packing fractions, hand-computed temperatures, exact
// piecewise Gauss–Legendre quadratures of the (piecewise polynomial) 1-D Lucy field.
#include <catch2/catch.hpp>

#include "granular/coarse_graining.hpp"

#include <algorithm>
#include <cmath>
#include <concepts>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <span>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "support/array_reductions.hpp"

using namespace granular::cg;
using Catch::Matchers::Contains;
using granular::testing::max_abs;
using granular::testing::max_of;
using granular::testing::mean_of;
constexpr double pi = std::numbers::pi;

namespace {

/// Gauss–Legendre nodes and weights on [a, b] (Newton iteration on P_n; independent of the library).
struct GaussLegendre {
  std::vector<double> x, w;
  explicit GaussLegendre(int n) : x(static_cast<std::size_t>(n)), w(static_cast<std::size_t>(n)) {
    for (int i = 0; i < n; ++i) {
      double t = std::cos(pi * (i + 0.75) / (n + 0.5)), dp = 0;
      for (int it = 0; it < 100; ++it) {
        double p0 = 1, p1 = t;
        for (int k = 2; k <= n; ++k) {
          const double p2 = ((2 * k - 1) * t * p1 - (k - 1) * p0) / k;
          p0 = p1;
          p1 = p2;
        }
        dp = n * (t * p1 - p0) / (t * t - 1);
        const double dt = p1 / dp;
        t -= dt;
        if (std::abs(dt) < 1e-15) break;
      }
      x[static_cast<std::size_t>(i)] = t;
      w[static_cast<std::size_t>(i)] = 2.0 / ((1 - t * t) * dp * dp);
    }
  }
  template <class F> double integrate(F&& f, double a, double b) const {
    double s = 0;
    for (std::size_t i = 0; i < x.size(); ++i) s += w[i] * f(0.5 * (a + b) + 0.5 * (b - a) * x[i]);
    return 0.5 * (b - a) * s;
  }
};

/// Owning particle arrays that hand out ParticleSpans.
struct Particles {
  std::vector<double> x, y, z, vx, vy, vz, r, m;
  std::vector<int> s;
  void add(double px, double py, double pz, double ux, double uy, double uz, double rad, double mass, int sp) {
    x.push_back(px); y.push_back(py); z.push_back(pz);
    vx.push_back(ux); vy.push_back(uy); vz.push_back(uz);
    r.push_back(rad); m.push_back(mass); s.push_back(sp);
  }
  [[nodiscard]] ParticleSpans spans() const { return {x, y, z, vx, vy, vz, r, m, s}; }
  [[nodiscard]] std::size_t size() const { return x.size(); }
};

double sphere_volume(double r) { return 4.0 / 3.0 * pi * r * r * r; }

/// Exact quadrature over [0, Lz) of a periodic 1-D Lucy field of particles at heights z (cutoff c):
/// the field is a polynomial of degree 4 between the breakpoints z_p, z_p ± c (mod Lz), so
/// 3-point Gauss–Legendre on every piece is exact.  Returns the points and weights.
std::pair<std::vector<std::array<double, 1>>, std::vector<double>> periodic_z_quadrature(const std::vector<double>& z, double c, double Lz) {
  std::vector<double> bp{0, Lz};
  for (double zp : z)
    for (double b : {zp, zp - c, zp + c}) bp.push_back(b - Lz * std::floor(b / Lz));
  std::sort(bp.begin(), bp.end());
  const GaussLegendre gl(3);
  std::vector<std::array<double, 1>> pts;
  std::vector<double> wts;
  for (std::size_t k = 0; k + 1 < bp.size(); ++k) {
    const double lo = bp[k], hi = bp[k + 1];
    if (hi - lo < 1e-14) continue;
    for (std::size_t q = 0; q < gl.x.size(); ++q) {
      pts.push_back({0.5 * (lo + hi) + 0.5 * (hi - lo) * gl.x[q]});
      wts.push_back(0.5 * (hi - lo) * gl.w[q]);
    }
  }
  return {pts, wts};
}

/// Max |f/expected − 1| over the grid points accepted by `keep`.
template <class Keep>
double max_relative_deviation(const Grid& g, const Eigen::ArrayXd& f, double expected, Keep keep) {
  double worst = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    const auto idx = g.unflatten(i);
    std::array<double, 3> p{};
    for (int d = 0; d < g.dimension; ++d) p[static_cast<std::size_t>(d)] = g.coordinate(d, idx[static_cast<std::size_t>(d)]);
    if (!keep(p)) continue;
    worst = std::max(worst, std::abs(f(static_cast<Eigen::Index>(i)) / expected - 1.0));
  }
  return worst;
}

}  // namespace

// ------------------------------------------------------------------------------------------ kernels

TEST_CASE("Lucy kernel integrates to one in 3-D, 2-D and 1-D", "[cg][kernel]") {
  const GaussLegendre gl(8);  // radial integrands are polynomials of degree <= 6: exact
  for (double c : {0.7, 2.0, 2.25}) {
    const double i3 = gl.integrate([&](double r) { return lucy_kernel_3d(r, c) * 4 * pi * r * r; }, 0, c);
    const double i2 = gl.integrate([&](double r) { return lucy_kernel_2d(r, c) * 2 * pi * r; }, 0, c);
    const double i1 = gl.integrate([&](double r) { return lucy_kernel_1d(r, c); }, -c, 0) +
                      gl.integrate([&](double r) { return lucy_kernel_1d(r, c); }, 0, c);
    CHECK(i3 == Approx(1.0).margin(1e-8));
    CHECK(i2 == Approx(1.0).margin(1e-8));
    CHECK(i1 == Approx(1.0).margin(1e-8));
    // the policy form A_d(c) f(s) is the same function
    CHECK(Lucy::normalisation<3>(c) * Lucy::profile(0.3) == Approx(lucy_kernel_3d(0.3 * c, c)).epsilon(1e-14));
  }
}

TEST_CASE("Lucy peak values and per-axis variances", "[cg][kernel]") {
  const double c = 1.7;
  CHECK(lucy_kernel_3d(0, c) * c * c * c == Approx(2.088909).epsilon(1e-6));
  CHECK(lucy_kernel_2d(0, c) * c * c == Approx(1.591549).epsilon(1e-6));
  CHECK(lucy_kernel_1d(0, c) * c == Approx(1.25).epsilon(1e-14));
  const GaussLegendre gl(10);
  // <x²> = (1/3) ∫ r² φ₃ 4π r² dr ;  <y²> = (1/2) ∫ r² φ₂ 2π r dr
  const double var3 = gl.integrate([&](double r) { return r * r / 3 * lucy_kernel_3d(r, c) * 4 * pi * r * r; }, 0, c);
  const double var2 = gl.integrate([&](double r) { return r * r / 2 * lucy_kernel_2d(r, c) * 2 * pi * r; }, 0, c);
  CHECK(var3 == Approx(c * c / 12).epsilon(1e-10));
  CHECK(var2 == Approx(5 * c * c / 56).epsilon(1e-10));
}

TEST_CASE("Gaussian and Heaviside kernels are normalised; radial CDFs match quadrature", "[cg][kernel]") {
  const GaussLegendre gl(40);
  const double c = 1.3;
  auto check = [&](auto kernel_tag) {
    using K = decltype(kernel_tag);
    auto phi = [&](int d, double r) {
      const double s = r / c;
      return (d == 1 ? K::template normalisation<1>(c) : d == 2 ? K::template normalisation<2>(c) : K::template normalisation<3>(c)) * K::profile(s);
    };
    const double i3 = gl.integrate([&](double r) { return phi(3, r) * 4 * pi * r * r; }, 0, c);
    const double i2 = gl.integrate([&](double r) { return phi(2, r) * 2 * pi * r; }, 0, c);
    const double i1 = 2 * gl.integrate([&](double r) { return phi(1, r); }, 0, c);
    CHECK(i3 == Approx(1.0).margin(1e-10));
    CHECK(i2 == Approx(1.0).margin(1e-10));
    CHECK(i1 == Approx(1.0).margin(1e-10));
    const double s = 0.37;
    CHECK(K::template radial_cdf<3>(s) == Approx(gl.integrate([&](double r) { return phi(3, r) * 4 * pi * r * r; }, 0, s * c)).margin(1e-10));
    CHECK(K::template radial_cdf<2>(s) == Approx(gl.integrate([&](double r) { return phi(2, r) * 2 * pi * r; }, 0, s * c)).margin(1e-10));
    CHECK(K::template radial_cdf<1>(s) == Approx(2 * gl.integrate([&](double r) { return phi(1, r); }, 0, s * c)).margin(1e-10));
  };
  check(Lucy{});
  check(Gaussian{});
  check(Heaviside{});
}

TEST_CASE("A single particle's grid field is the kernel divided by the averaged length", "[cg][kernel]") {
  Particles P;
  P.add(3.3, 10.1, 5.05, 0, 0, 0, 0.5, 1.0, 0);
  const double L = 20, c = 2.0;
  CoarseGrainer<YZ, Lucy> cg(Domain::chute(L, 40, 20), {c, 0.25});
  const Fields f = derive_fields(cg.moments(P.spans()));
  const Grid& g = cg.grid();
  for (std::size_t i = 0; i < g.size(); i += 37) {
    const auto idx = g.unflatten(i);
    const double dy = g.coordinate(0, idx[0]) - 10.1, dz = g.coordinate(1, idx[1]) - 5.05;
    CHECK(f.n(static_cast<Eigen::Index>(i)) == Approx(lucy_kernel_2d(std::hypot(dy, dz), c) / L).margin(1e-15));
  }
}

// ------------------------------------------------------------------------------ lattice packings

TEST_CASE("Simple cubic lattice: volume fraction pi/6 within 1.6 % away from walls (3-D Lucy, c = 2D)", "[cg][lattice]") {
  const double D = 1.0, expected = pi / 6;  // 0.523599
  SECTION("fully periodic box") {
    Particles P;
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 8; ++j)
        for (int k = 0; k < 8; ++k) P.add(i * D, j * D, k * D, 0, 0, 0, D / 2, 1, 0);
    CoarseGrainer<XYZ, Lucy> cg(Domain::periodic_box(8, 8, 8), {2 * D, 0.25});  // grid hits sites and cube centres
    const Fields f = derive_fields(cg.moments(P.spans()));
    CHECK(expected == Approx(0.523599).epsilon(1e-6));
    CHECK(max_relative_deviation(cg.grid(), f.c, expected, [](auto&) { return true; }) <= 0.016);
  }
  SECTION("chute box with walls, points at least c from the walls") {
    Particles P;
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 10; ++j)
        for (int k = 0; k < 10; ++k) P.add(i * D, (j + 0.5) * D, (k + 0.5) * D, 0, 0, 0, D / 2, 1, 1);
    CoarseGrainer<XYZ, Lucy> cg(Domain::chute(8, 10, 10), {2 * D, 0.25});
    const Fields f = derive_fields(cg.moments(P.spans()));
    const double dev = max_relative_deviation(cg.grid(), f.c, expected, [](const std::array<double, 3>& p) {
      return p[1] >= 2 && p[1] <= 8 && p[2] >= 2 && p[2] <= 8;
    });
    CHECK(dev <= 0.016);
  }
}

namespace {

/// The four-site basis of the FCC conventional cell (units of the cubic lattice constant a).
constexpr double fcc_basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};

/// Independent reference (no library code): the 3-D Lucy kernel written out,
/// 105/(16π c³) (1 + 3s)(1 − s)³, s = r/c < 1.
double lucy3_reference(double r, double c) {
  const double s = r / c;
  return s < 1 ? 105.0 / (16.0 * pi * c * c * c) * (1 + 3 * s) * (1 - s) * (1 - s) * (1 - s) : 0.0;
}

/// Direct sum over the *infinite* FCC lattice (constant a): calls f(site, φ(|p − site|)) for
/// every site within c of p.
template <class F>
void fcc_lattice_sum(const std::array<double, 3>& p, double a, double c, F&& f) {
  const int n = static_cast<int>(std::ceil(c / a)) + 2;
  const int i0 = static_cast<int>(std::floor(p[0] / a)), j0 = static_cast<int>(std::floor(p[1] / a)),
            k0 = static_cast<int>(std::floor(p[2] / a));
  for (int i = i0 - n; i <= i0 + n; ++i)
    for (int j = j0 - n; j <= j0 + n; ++j)
      for (int k = k0 - n; k <= k0 + n; ++k)
        for (const auto& b : fcc_basis) {
          const std::array<double, 3> s{(i + b[0]) * a, (j + b[1]) * a, (k + b[2]) * a};
          const double r = std::hypot(s[0] - p[0], s[1] - p[1], s[2] - p[2]);
          if (r < c) f(s, lucy3_reference(r, c));
        }
}

/// Volume fraction of an infinite FCC lattice of spheres of diameter D at p (direct lattice sum).
double fcc_volume_fraction_reference(const std::array<double, 3>& p, double a, double D, double c) {
  double sum = 0;
  fcc_lattice_sum(p, a, c, [&](const auto&, double phi) { sum += phi; });
  return sum * pi * D * D * D / 6;
}

/// T per unit mass tr σ/(3ρ) at p for v_x = γ z on an infinite FCC lattice of equal masses (direct sum).
double fcc_shear_temperature_reference(const std::array<double, 3>& p, double a, double c, double gamma) {
  double w = 0, wv = 0, wvv = 0;
  fcc_lattice_sum(p, a, c, [&](const std::array<double, 3>& s, double phi) {
    const double v = gamma * s[2];
    w += phi;
    wv += phi * v;
    wvv += phi * v * v;
  });
  const double V = wv / w;
  return (wvv - 2 * V * wv + V * V * w) / (3 * w);
}

/// FCC lattice of `nx` × `ny` × `nz` conventional cells of constant a, spheres of diameter D, v_x = γ z.
Particles fcc_lattice(int nx, int ny, int nz, double a, double D, double gamma = 0) {
  Particles P;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k)
        for (const auto& b : fcc_basis) {
          const double z = (k + b[2]) * a;
          P.add((i + b[0]) * a, (j + b[1]) * a, z, gamma * z, 0, 0, D / 2, 1, 0);
        }
  return P;
}

/// Named sample points of the FCC cell (units of a): site, octahedral hole, tetrahedral hole,
/// nearest-neighbour bond midpoint, and a generic point.
constexpr double fcc_named_points[5][3] = {{0, 0, 0}, {0.5, 0, 0}, {0.25, 0.25, 0.25}, {0.25, 0.25, 0}, {0.137, 0.291, 0.433}};

}  // namespace

TEST_CASE("FCC lattice of touching spheres: volume fraction 0.740480 within 0.2 % at c = 3D", "[cg][lattice]") {
  // The issue leaves the cutoff of this test open.  An independent direct lattice sum
  // (fcc_volume_fraction_reference, and a numpy script, docs/coarse_graining.md) gives the largest
  // error over the cell: c = 2D 0.224 % (site), 2.25D 0.275 %, 2.5D 0.208 %, 2.75D 0.119 %,
  // 3D 0.085 % (octahedral hole).  So the issue's ±0.2 % is tested at c = 3D.
  const double D = 1.0, a = std::sqrt(2.0) * D, expected = pi / (3 * std::sqrt(2.0));  // 0.740480
  const int cells = 6;
  const Particles P = fcc_lattice(cells, cells, cells, a, D);
  const Domain box = Domain::periodic_box(cells * a, cells * a, cells * a);
  CHECK(expected == Approx(0.740480).epsilon(1e-6));
  SECTION("c = 3D: every grid point, random points and the named points within 0.2 %") {
    const double c = 3 * D;
    CoarseGrainer<XYZ, Lucy> cg(box, {c, a / 8});  // grid contains sites, octahedral and tetrahedral holes, bond midpoints
    const Fields f = derive_fields(cg.moments(P.spans()));
    const double grid_dev = max_relative_deviation(cg.grid(), f.c, expected, [](auto&) { return true; });
    CHECK(grid_dev <= 0.002);
    CHECK(grid_dev == Approx(0.000849).margin(0.00001));  // the lattice sum's maximum, at the octahedral hole
    std::mt19937 rng(31);
    std::uniform_real_distribution<double> u(0, cells * a);
    std::vector<std::array<double, 3>> pts;
    for (int k = 0; k < 200; ++k) pts.push_back({u(rng), u(rng), u(rng)});
    for (const auto& q : fcc_named_points) pts.push_back({(2 + q[0]) * a, (3 + q[1]) * a, (1 + q[2]) * a});
    const Fields g = derive_fields(cg.moments_at(P.spans(), pts));
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const auto e = static_cast<Eigen::Index>(k);
      CHECK(std::abs(g.c(e) / expected - 1) <= 0.002);
      CHECK(g.c(e) == Approx(fcc_volume_fraction_reference(pts[k], a, D, c)).epsilon(1e-12));
    }
  }
  SECTION("c = 2D (documented check): +0.224 % at the sites, within 0.2 % away from them") {
    CoarseGrainer<XYZ, Lucy> cg(box, {2 * D, a / 8});
    const Fields f = derive_fields(cg.moments(P.spans()));
    // the lattice sum gives +0.2241 % at a lattice site and −0.1984 % at an octahedral hole
    CHECK(max_relative_deviation(cg.grid(), f.c, expected, [](auto&) { return true; }) <= 0.0025);
    CHECK(f.c(0) / expected - 1 == Approx(0.002241).margin(0.000001));  // grid point 0 is a site
    const double dev_off_site = max_relative_deviation(cg.grid(), f.c, expected, [&](const std::array<double, 3>& p) {
      for (int i = 0; i < cells; ++i)
        for (int j = 0; j < cells; ++j)
          for (int k = 0; k < cells; ++k)
            for (const auto& b : fcc_basis) {
              const double dx = p[0] - (i + b[0]) * a, dy = p[1] - (j + b[1]) * a, dz = p[2] - (k + b[2]) * a;
              if (dx * dx + dy * dy + dz * dz < 0.01) return false;
            }
      return true;
    });
    CHECK(dev_off_site <= 0.002);
  }
}

// ------------------------------------------------------------------------------- periodic box

TEST_CASE("Periodic box: box average of the volume fraction equals N V_p / V_box", "[cg][periodic]") {
  const double Lx = 5, Ly = 6, Lz = 7;
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(0, 1);
  Particles P;
  double total_volume = 0;
  for (int i = 0; i < 40; ++i) {
    const double r = 0.3 + 0.3 * u(rng);
    P.add(Lx * u(rng), Ly * u(rng), Lz * u(rng), u(rng), u(rng), u(rng), r, 1, i % 2);
    total_volume += sphere_volume(r);
  }
  const double expected = total_volume / (Lx * Ly * Lz);
  const Domain box = Domain::periodic_box(Lx, Ly, Lz);
  SECTION("Z coordinates, exact piecewise Gauss-Legendre quadrature of the field (1e-10)") {
    for (double c : {2.0, 4.5}) {  // 4.5 > Lz/2: several images of a particle overlap
      CoarseGrainer<Z, Lucy> cg(box, {c, 0.1});
      const auto [pts, wts] = periodic_z_quadrature(P.z, c, Lz);
      const Fields f = derive_fields(cg.moments_at(P.spans(), pts));
      double integral = 0;
      for (std::size_t q = 0; q < pts.size(); ++q) integral += wts[q] * f.c(static_cast<Eigen::Index>(q));
      CHECK(integral / Lz == Approx(expected).epsilon(1e-10));
    }
  }
  SECTION("YZ and XYZ grids: grid average (trapezoid on a periodic grid, c/h = 8)") {
    CoarseGrainer<YZ, Lucy> yz(box, {2.0, 0.25});
    CHECK(mean_of(derive_fields(yz.moments(P.spans())).c) == Approx(expected).epsilon(1e-4));
    CoarseGrainer<XYZ, Lucy> xyz(box, {2.0, 0.25});
    CHECK(mean_of(derive_fields(xyz.moments(P.spans())).c) == Approx(expected).epsilon(1e-4));
  }
}

// ---------------------------------------------------------------------------------- temperature

TEST_CASE("Rigid translation gives zero temperature", "[cg][temperature]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  Particles P;
  const double v[3] = {23.7, -1.2, 0.4};
  for (int i = 0; i < 500; ++i) {
    const int sp = i % 3 == 0;
    const double r = sp ? 0.75 : 0.375;
    P.add(20 * u(rng), r + (40 - 2 * r) * u(rng), r + 8 * u(rng), v[0], v[1], v[2], r, 8 * r * r * r, sp);
  }
  CoarseGrainer<YZ, Lucy> cg(Domain::chute(20, 40, 12), {2.25, 0.25});
  const Fields f = derive_fields(cg.moments(P.spans()));
  const double scale = 0.5 * 3.4 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);  // ½ m_L |v|²
  CHECK(max_abs(f.T) <= 1e-13 * scale);
  CHECK(max_abs(f.T_S) <= 1e-13 * scale);
  CHECK(max_abs(f.T_L) <= 1e-13 * scale);
  CHECK(max_abs(f.T_per_mass) <= 1e-13 * scale);
  for (Eigen::Index i = 0; i < f.rho.size(); ++i)
    if (f.rho(i) > 0) {
      REQUIRE(f.Vx(i) == Approx(v[0]).epsilon(1e-13));
      REQUIRE(f.Vz(i) == Approx(v[2]).epsilon(1e-12));
    }
}

TEST_CASE("Uniform shear v_x = gamma z on FCC: T per unit mass = gamma^2 c^2 / 36 within 2 % at c = 2", "[cg][temperature]") {
  // The issue fixes c = 2 but not the lattice.  The independent direct lattice sum gives the
  // largest pointwise error at c = 2 for nearest-neighbour distance d_nn = 1 (touching D = 1):
  // 2.10 % (sites); 0.9: 1.09 %; 0.8: 0.62 %; 0.7: 0.354 %; 0.5: 0.033 %.  The 2 % is
  // tested at d_nn = 0.7 at every sample point; d_nn = 1 is kept as a documented check.
  const double gamma = 0.8, c = 2.0, expected = gamma * gamma * c * c / 36;
  auto run = [&](double dnn, int cx, int cz) {
    const double a = std::sqrt(2.0) * dnn;
    const Particles P = fcc_lattice(cx, cx, cz, a, dnn, gamma);
    Domain dom = Domain::periodic_box(cx * a, cx * a, cz * a);
    dom.axes[2].periodic = false;  // no wrap of the velocity profile along z (open ends, no walls)
    return std::tuple{P, dom, a};
  };
  SECTION("d_nn = 0.7: every interior grid point, random points and the named points within 2 %") {
    const auto [P, dom, a] = run(0.7, 5, 9);
    CoarseGrainer<XYZ, Lucy> cg(dom, {c, a / 8});
    const Fields f = derive_fields(cg.moments(P.spans()));
    const Grid& g = cg.grid();
    const double zlo = c, zhi = (9 - 0.5) * a - c;  // every lattice site within c of the point exists
    double worst = 0;
    int count = 0;
    for (std::size_t i = 0; i < g.size(); ++i) {
      const double z = g.coordinate(2, g.unflatten(i)[2]);
      if (z < zlo || z > zhi) continue;
      worst = std::max(worst, std::abs(f.T_per_mass(static_cast<Eigen::Index>(i)) / expected - 1));
      ++count;
    }
    REQUIRE(count > 10000);
    CHECK(worst <= 0.02);
    CHECK(worst == Approx(0.003544).margin(0.00002));  // the lattice sum's maximum (octahedral hole)
    std::mt19937 rng(17);
    std::uniform_real_distribution<double> ux(0, 5 * a), uz(zlo, zhi);
    std::vector<std::array<double, 3>> pts;
    for (int k = 0; k < 200; ++k) pts.push_back({ux(rng), ux(rng), uz(rng)});
    for (const auto& q : fcc_named_points) pts.push_back({(1 + q[0]) * a, (2 + q[1]) * a, (4 + q[2]) * a});
    const Fields h = derive_fields(cg.moments_at(P.spans(), pts));
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const double t = h.T_per_mass(static_cast<Eigen::Index>(k));
      CHECK(std::abs(t / expected - 1) <= 0.02);
      CHECK(t == Approx(fcc_shear_temperature_reference(pts[k], a, c, gamma)).epsilon(1e-9));
    }
  }
  SECTION("d_nn = 1, touching spheres (documented check): mean within 2 %, -2.10 % at the sites") {
    const auto [P, dom, a] = run(1.0, 4, 8);
    CoarseGrainer<XYZ, Lucy> cg(dom, {c, a / 8});
    const Fields f = derive_fields(cg.moments(P.spans()));
    const Grid& g = cg.grid();
    double worst = 0, sum = 0;
    int count = 0;
    for (std::size_t i = 0; i < g.size(); ++i) {
      const double z = g.coordinate(2, g.unflatten(i)[2]);
      if (z < 2 * a || z >= 4 * a) continue;  // two full lattice periods in the interior
      const double t = f.T_per_mass(static_cast<Eigen::Index>(i));
      worst = std::max(worst, std::abs(t / expected - 1));
      sum += t;
      ++count;
    }
    // the lattice sum gives −2.10 % at the sites and +1.96 % at the octahedral holes
    CHECK(sum / count == Approx(expected).epsilon(0.02));
    CHECK(worst <= 0.022);
    CHECK(worst == Approx(0.021024).margin(0.00002));
    const std::array<double, 3> site{2 * a, 2 * a, 3 * a};
    CHECK(fcc_shear_temperature_reference(site, a, c, gamma) / expected - 1 == Approx(-0.021024).margin(0.000002));
  }
}

TEST_CASE("Two species with known velocities: T_S, T_L and the mixture T by hand", "[cg][temperature][species]") {
  // small m = 1: v = (2,0,0), (0,2,0); large m = 8: v = (1,0,0), (1,-1,0); all at one point.
  // V = (18, -6, 0)/18 = (1, -1/3, 0)
  // T_S = ½·1·(|(1,1/3)|² + |(-1,7/3)|²)/2 = 17/9;  T_L = ½·8·(1/9 + 4/9)/2 = 10/9
  // T = (2·17/9 + 2·10/9)/4 = 3/2;  T per unit mass = Σ m|v-V|²/(3ρ) = 12/54 = 2/9
  // c_L/c = 2·(4π/3)/(2·(4π/3) + 2·(π/6)) = 8/9 (r_S = 0.5, r_L = 1);  X = 0
  const double y0 = 10, z0 = 5, L = 20;
  Particles P;
  P.add(1, y0, z0, 2, 0, 0, 0.5, 1, species_small);
  P.add(7, y0, z0, 0, 2, 0, 0.5, 1, species_small);
  P.add(3, y0, z0, 1, 0, 0, 1.0, 8, species_large);
  P.add(9, y0, z0, 1, -1, 0, 1.0, 8, species_large);
  auto check_hand_values = [&](const Fields& f, Eigen::Index i) {
    CHECK(f.Vx(i) == Approx(1.0).epsilon(1e-12));
    CHECK(f.Vy(i) == Approx(-1.0 / 3).epsilon(1e-12));
    CHECK(f.Vx_S(i) == Approx(1.0).epsilon(1e-12));
    CHECK(f.Vy_S(i) == Approx(1.0).epsilon(1e-12));
    CHECK(f.Vy_L(i) == Approx(-0.5).epsilon(1e-12));
    CHECK(f.T_S(i) == Approx(17.0 / 9).epsilon(1e-12));
    CHECK(f.T_L(i) == Approx(10.0 / 9).epsilon(1e-12));
    CHECK(f.T(i) == Approx(1.5).epsilon(1e-12));
    CHECK(f.T(i) == Approx((f.n_S(i) * f.T_S(i) + f.n_L(i) * f.T_L(i)) / f.n(i)).epsilon(1e-12));
    CHECK(f.T_per_mass(i) == Approx(2.0 / 9).epsilon(1e-12));
    CHECK(f.cL_over_c(i) == Approx(8.0 / 9).epsilon(1e-12));
    CHECK(f.X(i) == Approx(0.0).margin(1e-14));
  };
  SECTION("Lucy, YZ grid point on the particles") {
    const double c = 2.0;
    CoarseGrainer<YZ, Lucy> cg(Domain::chute(L, 40, 10), {c, 0.25});
    const Fields f = derive_fields(cg.moments(P.spans()));
    const auto i = static_cast<Eigen::Index>(40 * cg.grid().count[1] + 20);  // (y, z) = (10, 5)
    CHECK(f.n(i) == Approx(4 * 5 / (pi * c * c) / L).epsilon(1e-12));
    check_hand_values(f, i);
  }
  SECTION("Heaviside, particles spread inside the window, arbitrary point") {
    Particles Q = P;
    Q.y = {10.3, 9.5, 10.0, 10.6};
    Q.z = {5.2, 4.4, 5.9, 4.9};
    CoarseGrainer<YZ, Heaviside> cg(Domain::chute(L, 40, 10), {1.5, 0.25});
    const std::vector<std::array<double, 2>> pts{{10.0, 5.0}};
    check_hand_values(derive_fields(cg.moments_at(Q.spans(), pts)), 0);
  }
  SECTION("unequal counts and a single species") {
    Particles Q;  // 3 small at rest relative to each other + 1 large
    Q.add(0, y0, z0, 0, 0, 0, 0.5, 1, 0);
    Q.add(0, y0, z0, 0, 0, 0, 0.5, 1, 0);
    Q.add(0, y0, z0, 0, 0, 0, 0.5, 1, 0);
    Q.add(0, y0, z0, 0, 0, 0, 1.0, 8, 1);
    CoarseGrainer<YZ, Lucy> cg(Domain::chute(L, 40, 10), {2.0, 0.25});
    const std::vector<std::array<double, 2>> pts{{y0, z0}};
    const Fields f = derive_fields(cg.moments_at(Q.spans(), pts));
    CHECK(f.X(0) == Approx((1.0 - 3.0) / (2 * 4)).epsilon(1e-12));          // -1/4
    CHECK(f.cL_over_c(0) == Approx((4.0 / 3) / (4.0 / 3 + 3.0 / 6)).epsilon(1e-12));  // 8/11
    Particles S;  // small only: v = ±1 along y, m = 2 → T_S = ½·2·1 = 1
    S.add(0, y0, z0, 5, 1, 0, 0.5, 2, 0);
    S.add(0, y0, z0, 5, -1, 0, 0.5, 2, 0);
    const Fields g = derive_fields(cg.moments_at(S.spans(), pts));
    CHECK(g.T_S(0) == Approx(1.0).epsilon(1e-12));
    CHECK(g.T(0) == Approx(1.0).epsilon(1e-12));
    CHECK(g.T_L(0) == 0.0);
    CHECK(g.n_L(0) == 0.0);
    CHECK(g.cL_over_c(0) == 0.0);
    CHECK(g.X(0) == Approx(-0.5).epsilon(1e-12));
    CHECK(g.Vx(0) == Approx(5.0).epsilon(1e-12));
  }
}

// ------------------------------------------------------------------------------------------ walls

TEST_CASE("Wall: 1-D Lucy loses 0.217529 at d = 0.25c and 0.0546875 at d = 0.5c", "[cg][wall]") {
  const double c = 2.0, L = 3, W = 4, Zmax = 10;
  CHECK(lost_mass_fraction_1d<Lucy>(0.25 * c, c) == Approx(0.217529).epsilon(2e-6));
  CHECK(lost_mass_fraction_1d<Lucy>(0.5 * c, c) == Approx(0.0546875).epsilon(1e-12));
  CHECK(lost_mass_fraction_1d<Lucy>(1.5 * c, c) == 0.0);
  for (auto [frac, lost] : {std::pair{0.25, 0.217529}, std::pair{0.5, 0.0546875}}) {
    const double zp = frac * c, r = 0.5;
    Particles P;
    P.add(1, 2, zp, 0, 0, 0, r, 1, 0);
    // exact quadrature: the field is a polynomial on [0, zp] and [zp, zp + c]
    const GaussLegendre gl(4);
    std::vector<std::array<double, 1>> pts;
    std::vector<double> wts;
    for (auto [a, b] : {std::pair{0.0, zp}, std::pair{zp, zp + c}})
      for (std::size_t q = 0; q < gl.x.size(); ++q) {
        pts.push_back({0.5 * (a + b) + 0.5 * (b - a) * gl.x[q]});
        wts.push_back(0.5 * (b - a) * gl.w[q]);
      }
    for (bool renormalise : {false, true}) {
      CoarseGrainer<Z, Lucy> cg(Domain::chute(L, W, Zmax), {c, 0.1, renormalise});
      const Fields f = derive_fields(cg.moments_at(P.spans(), pts));
      double integral = 0;
      for (std::size_t q = 0; q < pts.size(); ++q) integral += wts[q] * f.c(static_cast<Eigen::Index>(q));
      const double kept = integral * L * W / sphere_volume(r);
      if (!renormalise)
        CHECK(kept == Approx(1.0 - lost).margin(2e-6));
      else
        CHECK(kept == Approx(1.0).margin(1e-12));
    }
  }
}

TEST_CASE("Wall: 2-D and 3-D kernel mass inside the walls matches direct quadrature", "[cg][wall]") {
  const double c = 2.0;
  const GaussLegendre gl(60);
  // mass of the 2-D Lucy kernel centred at the origin inside {u > -d1, v > -d2}
  auto inside_2d = [&](double d1, double d2) {
    return gl.integrate([&](double u) {
      const double h = std::sqrt(std::max(0.0, c * c - u * u));
      const double lo = std::max(-h, -d2);
      return lo >= h ? 0.0 : gl.integrate([&](double v) { return lucy_kernel_2d(std::hypot(u, v), c); }, lo, h);
    }, std::max(-c, -d1), c);
  };
  CoarseGrainer<YZ, Lucy> cg(Domain::chute(20, 40, 20), {c, 0.25, true});
  CHECK(cg.kernel_mass_inside({0, 0.5, 10}) == Approx(inside_2d(0.5, 10)).margin(2e-5));   // one side wall
  CHECK(cg.kernel_mass_inside({0, 20, 1.2}) == Approx(inside_2d(1.2, 10)).margin(2e-5));   // floor
  CHECK(cg.kernel_mass_inside({0, 0.7, 0.4}) == Approx(inside_2d(0.7, 0.4)).margin(2e-5));  // corner
  CHECK(cg.kernel_mass_inside({0, 20, 10}) == 1.0);
  CHECK(cg.kernel_mass_inside({0, 20, 19.5}) == 1.0);  // open top: nothing lost
  // 3-D, one wall at distance d: the lost mass is the 1-D marginal tail ∫_d^c ∫∫ φ₃ = ∫_d^c π ∫_u^c ... ;
  // direct: ∫_d^c du ∫_0^{sqrt(c²-u²)} 2π ρ φ₃(sqrt(u²+ρ²)) dρ
  CoarseGrainer<XYZ, Lucy> cg3(Domain::chute(20, 40, 20), {c, 0.5, true});
  const double d = 0.6;
  const double lost3 = gl.integrate([&](double u) {
    return gl.integrate([&](double rho) { return 2 * pi * rho * lucy_kernel_3d(std::hypot(u, rho), c); }, 0, std::sqrt(c * c - u * u));
  }, d, c);
  CHECK(cg3.kernel_mass_inside({5, 20, d}) == Approx(1 - lost3).margin(1e-4));
}

// ------------------------------------------------------------------------------------ mass flow

TEST_CASE("Section-integrated mass flow equals sum m v_x / L from the particles", "[cg][chute]") {
  const double L = 10, W = 12, Zmax = 10, c = 2.25;
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> u(0, 1);
  auto make = [&](double margin_wall) {
    Particles P;
    for (int i = 0; i < 600; ++i) {
      const int sp = i % 2;
      const double r = sp ? 0.75 : 0.375;
      P.add(L * u(rng), margin_wall + (W - 2 * margin_wall) * u(rng), margin_wall + (Zmax - c - margin_wall) * u(rng),
            10 + 5 * u(rng), u(rng) - 0.5, u(rng) - 0.5, r, 8 * r * r * r, sp);
    }
    return P;
  };
  auto particle_sums = [&](const Particles& P) {
    double qs = 0, ql = 0;
    for (std::size_t i = 0; i < P.size(); ++i) (P.s[i] ? ql : qs) += P.m[i] * P.vx[i] / L;
    return std::pair{qs, ql};
  };
  SECTION("particles at least c from the walls") {
    const Particles P = make(c);
    CoarseGrainer<YZ, Lucy> cg(Domain::chute(L, W, Zmax), {c, 0.25});
    const MassFlowRate q = mass_flow_rate(snapshot_fields(cg, P.spans()));
    const auto [qs, ql] = particle_sums(P);
    CHECK(q.small == Approx(qs).epsilon(1e-4));
    CHECK(q.large == Approx(ql).epsilon(1e-4));
    CHECK(q.total() == Approx(qs + ql).epsilon(1e-4));
    const MassFlowRate qp = particle_mass_flow_rate(P.spans(), L);
    CHECK(qp.small == Approx(qs).epsilon(1e-13));
  }
  SECTION("particles touching the walls, kernel renormalised inside the walls") {
    const Particles P = make(0.375);
    const auto [qs, ql] = particle_sums(P);
    CoarseGrainer<YZ, Lucy> cg(Domain::chute(L, W, Zmax), {c, 0.25, true});
    const MassFlowRate q = mass_flow_rate(snapshot_fields(cg, P.spans()));
    CHECK(q.small == Approx(qs).epsilon(2e-3));
    CHECK(q.large == Approx(ql).epsilon(2e-3));
    CoarseGrainer<YZ, Lucy> lossy(Domain::chute(L, W, Zmax), {c, 0.25, false});
    CHECK(mass_flow_rate(snapshot_fields(lossy, P.spans())).total() < 0.97 * (qs + ql));  // mass lost at walls
  }
}

// ------------------------------------------------------------------------- chute helpers, output

TEST_CASE("Stream function of an analytic cellular flow", "[cg][chute]") {
  // ψ = sin(πy/W) sin(πz/H):  ρV_y = ∂ψ/∂z,  ρV_z = −∂ψ/∂y, with ρ = 1
  const double W = 8, H = 4;
  Domain dom = Domain::chute(10, W, H);
  const Grid g = make_grid<YZ>(dom, 0.05);
  Fields f = make_fields(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) {
    const auto idx = g.unflatten(i);
    const double y = g.coordinate(0, idx[0]), z = g.coordinate(1, idx[1]);
    const auto e = static_cast<Eigen::Index>(i);
    f.rho(e) = 1;
    f.Vy(e) = pi / H * std::sin(pi * y / W) * std::cos(pi * z / H);
    f.Vz(e) = -pi / W * std::cos(pi * y / W) * std::sin(pi * z / H);
  }
  const Eigen::ArrayXd psi = stream_function(g, f);
  double worst = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    const auto idx = g.unflatten(i);
    worst = std::max(worst, std::abs(psi(static_cast<Eigen::Index>(i)) -
                                     std::sin(pi * g.coordinate(0, idx[0]) / W) * std::sin(pi * g.coordinate(1, idx[1]) / H)));
  }
  CHECK(worst < 1e-3);
  CHECK_THROWS_AS(stream_function(make_grid<Z>(dom, 0.1), make_fields(make_grid<Z>(dom, 0.1).size())), std::invalid_argument);
}

TEST_CASE("Time average: mean and block-averaged standard error", "[cg][time]") {
  Particles P;
  for (int i = 0; i < 30; ++i) P.add(0.3 * i, 5 + 0.1 * i, 3 + 0.05 * i, 0, 0, 0, 0.5, 1, i % 2);
  CoarseGrainer<YZ, Lucy> cg(Domain::chute(10, 12, 8), {2.0, 0.5});
  TimeAverage avg(cg, 2);
  const double u[8] = {1, 3, 2, 2, 5, 5, 0, 4};  // rigid translation along x, speed u_t
  for (double ut : u) {
    std::fill(P.vx.begin(), P.vx.end(), ut);
    avg.add(cg, P.spans());
  }
  const CoarseGrainedFields r = avg.result();
  CHECK(r.snapshots == 8);
  CHECK(r.blocks == 4);
  // block means 2, 2, 5, 2 → mean 2.75; se = sqrt(Σ(b − 2.75)²/(4·3)) = sqrt(6.75/12) = 0.75
  // T per unit mass about the time-mean velocity: (⟨u²⟩ − ⟨u⟩²)/3 = (10.5 − 7.5625)/3
  const auto i = static_cast<Eigen::Index>(r.grid.size() / 2 + 3);
  REQUIRE(r.mean.rho(i) > 0);
  CHECK(r.mean.Vx(i) == Approx(2.75).epsilon(1e-12));
  // exactly: 6.75/12 = 0.5625 is exact and its square root is 0.75 (a correctly rounded sqrt;
  // Eigen's AVX-512 fast-math .sqrt() gave 0.75000000000000011)
  CHECK(r.se.Vx(i) == 0.75);
  CHECK(r.se.c(i) == Approx(0.0).margin(1e-14));
  CHECK(r.mean.T_per_mass(i) == Approx(2.9375 / 3).epsilon(1e-10));
  const Fields one = derive_fields(cg.moments(P.spans()));
  CHECK(r.mean.c(i) == Approx(one.c(i)).epsilon(1e-13));
  // fewer than two blocks: the error is unavailable
  TimeAverage short_avg(cg, 5);
  short_avg.add(cg, P.spans());
  CHECK(std::isnan(short_avg.result().se.Vx(i)));
}

TEST_CASE("Steady-state monitor: relative change below 1 % between successive windows", "[cg][time]") {
  SteadyStateMonitor mon(2, 3);
  // window means of quantity 0: 2, 1.5, 1.49 (changes 25 %, 0.67 %); quantity 1: 10, 10, 10
  const double q0[9] = {1, 2, 3, 1.5, 1.5, 1.5, 1.49, 1.48, 1.50};
  bool steady = false;
  for (int k = 0; k < 9; ++k) {
    const double v[2] = {q0[k], 10};
    steady = mon.add(v);
    if (k < 8) CHECK_FALSE(steady);
  }
  CHECK(steady);
  CHECK(mon.windows() == 3);
  CHECK(mon.last_relative_change()[0] == Approx(0.01 / 1.5).epsilon(1e-12));
  SteadyStateMonitor mon2(1, 1);
  for (double v : {1.0, 1.02}) mon2.add(std::span<const double>(&v, 1));
  CHECK_FALSE(mon2.steady());  // 2 % change
  CHECK(relative_change(0, 0) == 0);
}

TEST_CASE("Vertical profile at y interpolates the grid columns", "[cg][chute]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  Particles P;
  for (int i = 0; i < 400; ++i) P.add(20 * u(rng), 40 * u(rng), 6 * u(rng), 1 + u(rng), 0, 0, 0.5, 1, i % 2);
  CoarseGrainer<YZ, Lucy> cg(Domain::chute(20, 40, 10), {2.25, 0.25});
  const CoarseGrainedFields f = snapshot_fields(cg, P.spans());
  const std::size_t nz = cg.grid().count[1];
  const VerticalProfile at10 = vertical_profile(f, 10.0);
  REQUIRE(at10.z.size() == nz);
  const std::size_t j = 40;  // y = 10
  for (std::size_t k = 0; k < nz; k += 5)
    CHECK(at10.column("c")(static_cast<Eigen::Index>(k)) == Approx(f.mean.c(static_cast<Eigen::Index>(j * nz + k))).margin(1e-15));
  const VerticalProfile mid = vertical_profile(f, 10.125);
  for (std::size_t k = 0; k < nz; k += 5)
    CHECK(mid.mean.T(static_cast<Eigen::Index>(k)) ==
          Approx(0.5 * (f.mean.T(static_cast<Eigen::Index>(j * nz + k)) + f.mean.T(static_cast<Eigen::Index>((j + 1) * nz + k)))).margin(1e-14));
  CHECK_THROWS_WITH(vertical_profile(f, 41.0), Contains("y = 41") && Contains("0 <= y <= 40"));
  CHECK_THROWS_WITH(at10.column("nope"), Contains("field name = nope"));
}

namespace {
/// A synthetic chute-like cross-section: dense core with large grains inside, dilute hot periphery,
/// a pair of counter-rotating rolls.  Written for scripts/plot_fields.py.
Particles synthetic_chute(bool two_species, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> g(0, 1);
  Particles P;
  const double L = 20, W = 40;
  for (int i = 0; i < 3000; ++i) {
    const double y = 0.5 + 39 * u(rng);
    const double core = std::exp(-std::pow((y - 20) / 12, 2));
    const double z = 0.5 + (2 + 6 * core) * u(rng) + (u(rng) < 0.15 ? 6 * u(rng) : 0);
    const bool large = two_species && u(rng) < 0.2 + 0.6 * core * std::exp(-std::pow((z - 4) / 2.5, 2));
    const double r = large ? 0.75 : 0.375;
    const double hot = 0.3 + 1.5 * (1 - core) + 0.3 * z;
    const double side = y < 20 ? -1 : 1, yy = std::fmod(y, 20) - 10;  // rolls centred at y = 10, 30
    P.add(L * u(rng), y, z, 15 * core + 3 + hot * g(rng), 0.3 * side * (z - 4) / 4 + 0.3 * hot * g(rng),
          -0.3 * side * yy / 10 + 0.3 * hot * g(rng), r, 8 * r * r * r, large ? 1 : 0);
  }
  (void)W;
  return P;
}
}  // namespace

TEST_CASE("CSV and VTI output: format contract", "[cg][io]") {
  CoarseGrainer<YZ, Lucy> cg(Domain::chute(20, 40, 16), {default_cutoff(0.375, 0.75), 0.25});
  CHECK(cg.parameters().cutoff == Approx(2.25));
  TimeAverage avg(cg, 2);
  for (std::uint32_t s = 0; s < 4; ++s) avg.add(cg, synthetic_chute(true, s).spans());
  const CoarseGrainedFields f = avg.result();
  std::ostringstream os;
  write_csv(f, os);
  std::istringstream is(os.str());
  std::string line, header;
  std::vector<std::string> comments;
  while (std::getline(is, line) && line.rfind('#', 0) == 0) comments.push_back(line);
  header = line;
  const std::string all = os.str();
  CHECK_THAT(all, Contains("# cutoff: 2.25") && Contains("# kernel: Lucy") && Contains("# snapshots: 4") && Contains("# units:"));
  // required columns, in this order, right after y,z
  CHECK(header.rfind("y,z,n,n_S,n_L,c,c_S,c_L,rho,", 0) == 0);
  for (const char* col : {",Vx,Vy,Vz,", ",T,T_S,T_L,", ",cL_over_c,X,rhoVx,psi,", ",c_se,", ",T_se,", ",Vx_se,", ",cL_over_c_se,"})
    CHECK_THAT(header, Contains(col));
  const auto columns = static_cast<std::size_t>(std::count(header.begin(), header.end(), ',') + 1);
  CHECK(columns == 2 + field_table.size() + 1 + field_table.size());
  std::size_t rows = 0;
  std::vector<std::string> first_rows;
  while (std::getline(is, line)) {
    if (rows < 2) first_rows.push_back(line);
    CHECK(static_cast<std::size_t>(std::count(line.begin(), line.end(), ',') + 1) == columns);
    ++rows;
  }
  CHECK(rows == f.grid.size());
  CHECK(first_rows[0].rfind("0,0,", 0) == 0);
  CHECK(first_rows[1].rfind("0,0.25,", 0) == 0);  // z fastest
  // files for scripts/plot_fields.py (two species and single species)
  const std::string dir = GRANULAR_BINARY_DIR;
  write_csv(f, dir + "/cg_synthetic_fields.csv");
  write_vti(f, dir + "/cg_synthetic_fields.vti");
  TimeAverage mono(cg, 1);
  for (std::uint32_t s = 0; s < 3; ++s) mono.add(cg, synthetic_chute(false, 10 + s).spans());
  write_csv(mono.result(), dir + "/cg_synthetic_fields_mono.csv");
  std::ifstream vti(dir + "/cg_synthetic_fields.vti");
  const std::string v((std::istreambuf_iterator<char>(vti)), std::istreambuf_iterator<char>());
  CHECK_THAT(v, Contains("<VTKFile type=\"ImageData\"") && Contains("WholeExtent=\"0 0 0 160 0 64\"") &&
                    Contains("Name=\"cL_over_c\"") && Contains("Name=\"psi\"") && Contains("</VTKFile>"));
  CHECK_THROWS_AS(write_csv(f, std::string("/nonexistent-dir/x.csv")), std::runtime_error);
}

// ------------------------------------------------------------------------------ fields policies

namespace {

/// A user-defined fields policy: coarse-grains a per-particle scalar `tag` held by the policy
/// object (a span over the user's array, indexed by ParticleRef::index) and the particle radius.
struct TagFields {
  static constexpr std::string_view name = "Tag";
  static constexpr std::size_t slots = 3;  // Σ φ, Σ tag φ, Σ r φ
  struct Values {
    Eigen::ArrayXd n, tag_density, tag_mean, radius_mean;
  };
  static constexpr std::array<FieldColumn<Values>, 4> table{{
      {"n", "L^-3", "number density", &Values::n},
      {"tag_density", "[tag] L^-3", "sum tag phi", &Values::tag_density},
      {"tag_mean", "[tag]", "kernel-weighted mean tag (0 where n = 0)", &Values::tag_mean},
      {"radius_mean", "L", "kernel-weighted mean radius (0 where n = 0)", &Values::radius_mean},
  }};
  std::span<const double> tag;  // one value per particle
  using Charge = std::array<double, slots>;
  [[nodiscard]] Charge charge(const ParticleRef& p, double w) const { return {w, w * tag[p.index], w * p.radius}; }
  void validate(const ParticleSpans& p) const {  // optional hook: called before every snapshot
    if (tag.size() != p.size()) throw_invalid_argument("tag.size()", tag.size(), "equal to the number of particles");
  }
  static void deposit(const Charge& q, double phi, double* slots_out) {
    for (std::size_t k = 0; k < slots; ++k) slots_out[k] += phi * q[k];
  }
  static void finalise(std::span<const double, slots> m, const std::array<double, 3>&, Values& v, Eigen::Index i) {
    v.n(i) = m[0];
    v.tag_density(i) = m[1];
    if (m[0] > 0) {
      v.tag_mean(i) = m[1] / m[0];
      v.radius_mean(i) = m[2] / m[0];
    }
  }
};
static_assert(CoarseGrainingFields<TagFields> && !ShiftsReferenceVelocity<TagFields> && ValidatesParticles<TagFields>);

// Types that are not fields policies: each misses or breaks one requirement of the concept.
struct NoFinalise {
  static constexpr std::string_view name = "bad";
  static constexpr std::size_t slots = 1;
  struct Values { Eigen::ArrayXd n; };
  static constexpr std::array<FieldColumn<Values>, 1> table{{{"n", "L^-3", "n", &Values::n}}};
  using Charge = double;
  static Charge charge(const ParticleRef&, double w) { return w; }
  static void deposit(const Charge& q, double phi, double* s) { s[0] += phi * q; }
};
struct ZeroSlots : NoFinalise {
  static constexpr std::size_t slots = 0;
  static void finalise(std::span<const double, 0>, const std::array<double, 3>&, Values&, Eigen::Index) {}
};
struct WrongDeposit : NoFinalise {  // deposit takes a std::vector instead of the slot pointer
  static void deposit(const Charge& q, double phi, std::vector<double>& s) { s[0] += phi * q; }
  static void finalise(std::span<const double, 1>, const std::array<double, 3>&, Values&, Eigen::Index) {}
};
struct TableOfOtherValues : NoFinalise {  // the table names columns of another struct
  static constexpr std::array<FieldColumn<Fields>, 1> table{{{"n", "L^-3", "n", &Fields::n}}};
  static void finalise(std::span<const double, 1>, const std::array<double, 3>&, Values&, Eigen::Index) {}
};
struct Complete : NoFinalise {  // the same with finalise: a valid policy
  static void finalise(std::span<const double, 1> m, const std::array<double, 3>&, Values& v, Eigen::Index i) { v.n(i) = m[0]; }
};
static_assert(!CoarseGrainingFields<NoFinalise>);
static_assert(!CoarseGrainingFields<ZeroSlots>);
static_assert(!CoarseGrainingFields<WrongDeposit>);
static_assert(!CoarseGrainingFields<TableOfOtherValues>);
static_assert(!CoarseGrainingFields<int>);
static_assert(!CoarseGrainingFields<Lucy>);
static_assert(CoarseGrainingFields<Complete>);
static_assert(CoarseGrainingFields<BinaryMixtureFields> && CoarseGrainingFields<DensityFields> && CoarseGrainingFields<MomentumFields>);

/// Two species, random positions in the chute (some touching the walls) and velocities.
Particles random_mixture(std::uint32_t seed, int count, double L, double W, double H, bool two_species = true) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  Particles P;
  for (int i = 0; i < count; ++i) {
    const int sp = two_species ? i % 2 : 0;
    const double r = sp ? 0.75 : 0.375;
    P.add(L * u(rng), r + (W - 2 * r) * u(rng), r + (H - 2 * r) * u(rng), 8 + 4 * u(rng), u(rng) - 0.5, u(rng) - 0.5, r,
          8 * r * r * r, sp);
  }
  return P;
}

/// max |a − b| / max |b|.
double scaled_difference(const Eigen::ArrayXd& a, const Eigen::ArrayXd& b) {
  const double scale = max_abs(b), difference = max_abs(a - b);
  return scale > 0 ? difference / scale : difference;
}

}  // namespace

TEST_CASE("DensityFields: box average N V_p / V_box to 1e-10 and pi/6 on a simple cubic lattice", "[cg][fields]") {
  const double D = 1.0;
  const int n = 6;
  Particles P;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) P.add(i * D, j * D, k * D + 0.3, 0, 0, 0, D / 2, 1.7, 0);
  const Domain box = Domain::periodic_box(n * D, n * D, n * D);
  const double expected = static_cast<double>(P.size()) * sphere_volume(D / 2) / (n * n * n * D * D * D);  // = π/6
  SECTION("Z coordinates: exact piecewise Gauss-Legendre quadrature of the field over the box") {
    const double c = 2.0, Lz = n * D;
    CoarseGrainer<Z, Lucy, DensityFields> cg(box, {c, 0.1});
    const auto [pts, wts] = periodic_z_quadrature(P.z, c, Lz);
    const DensityFields::Values f = derive_fields(cg.moments_at(P.spans(), pts));
    double c_int = 0, rho_int = 0, n_int = 0;
    for (std::size_t q = 0; q < pts.size(); ++q) {
      const auto e = static_cast<Eigen::Index>(q);
      c_int += wts[q] * f.c(e);
      rho_int += wts[q] * f.rho(e);
      n_int += wts[q] * f.n(e);
    }
    CHECK(c_int / Lz == Approx(expected).epsilon(1e-10));
    CHECK(rho_int / Lz == Approx(1.7 * static_cast<double>(P.size()) / (n * n * n)).epsilon(1e-10));
    CHECK(n_int / Lz == Approx(static_cast<double>(P.size()) / (n * n * n)).epsilon(1e-10));
  }
  SECTION("XYZ grid: pi/6 within 1.6 % at every point (c = 2D), equal to the full policy's c") {
    CoarseGrainer<XYZ, Lucy, DensityFields> cg(box, {2 * D, 0.25});
    const auto f = derive_fields(cg.moments(P.spans()));
    CHECK(max_relative_deviation(cg.grid(), f.c, pi / 6, [](auto&) { return true; }) <= 0.016);
    CoarseGrainer<XYZ, Lucy> full(box, {2 * D, 0.25});
    const Fields g = derive_fields(full.moments(P.spans()));
    CHECK((f.c == g.c).all());  // one species: the same sums in the same order, bit for bit
    CHECK((f.n == g.n).all());
    CHECK((f.rho == g.rho).all());
  }
}

TEST_CASE("Reduced policies give the corresponding fields of the full policy", "[cg][fields]") {
  const double L = 10, W = 12, H = 8;
  const Particles P = random_mixture(4, 800, L, W, H);
  for (bool renormalise : {false, true}) {
    INFO("renormalise_at_walls = " << renormalise);
    const Domain dom = Domain::chute(L, W, H);
    const CoarseGrainingParameters par{2.25, 0.25, renormalise};
    CoarseGrainer<YZ, Lucy> full(dom, par);
    CoarseGrainer<YZ, Lucy, DensityFields> dens(dom, par);
    CoarseGrainer<YZ, Lucy, MomentumFields> mom(dom, par);
    const Fields f = derive_fields(full.moments(P.spans()));
    const DensityFields::Values d = derive_fields(dens.moments(P.spans()));
    const MomentumFields::Values m = derive_fields(mom.moments(P.spans()));
    REQUIRE(max_of(f.n) > 0);
    // S and L are summed separately by the full policy: equal up to round-off
    CHECK(scaled_difference(d.n, f.n) <= 1e-14);
    CHECK(scaled_difference(d.c, f.c) <= 1e-14);
    CHECK(scaled_difference(d.rho, f.rho) <= 1e-14);
    CHECK(scaled_difference(m.n, f.n) <= 1e-14);
    CHECK(scaled_difference(m.c, f.c) <= 1e-14);
    CHECK(scaled_difference(m.rho, f.rho) <= 1e-14);
    CHECK(scaled_difference(m.Vx, f.Vx) <= 1e-13);
    CHECK(scaled_difference(m.Vy, f.Vy) <= 1e-12);
    CHECK(scaled_difference(m.Vz, f.Vz) <= 1e-12);
    CHECK(scaled_difference(m.rhoVx, f.rhoVx) <= 1e-13);
    CHECK(scaled_difference(m.rhoVy, f.rho * f.Vy) <= 1e-12);
    CHECK(scaled_difference(m.rhoVz, f.rho * f.Vz) <= 1e-12);
    // arbitrary points (brute force path)
    const std::vector<std::array<double, 2>> pts{{3.1, 2.2}, {0.2, 0.4}, {11.5, 7.9}, {6, 4}};
    const Fields fp = derive_fields(full.moments_at(P.spans(), pts));
    const MomentumFields::Values mp = derive_fields(mom.moments_at(P.spans(), pts));
    CHECK(scaled_difference(mp.rho, fp.rho) <= 1e-14);
    CHECK(scaled_difference(mp.Vy, fp.Vy) <= 1e-12);
  }
  SECTION("time averages with a changing mean velocity (shift of the reference velocity)") {
    CoarseGrainer<YZ, Lucy> full(Domain::chute(L, W, H), {2.25, 0.5});
    CoarseGrainer<YZ, Lucy, MomentumFields> mom(Domain::chute(L, W, H), {2.25, 0.5});
    CoarseGrainer<YZ, Lucy, DensityFields> dens(Domain::chute(L, W, H), {2.25, 0.5});
    TimeAverage af(full, 2);
    BasicTimeAverage am(mom, 2);  // deduced: BasicTimeAverage<MomentumFields>
    BasicTimeAverage ad(dens, 2);
    static_assert(std::same_as<decltype(am), BasicTimeAverage<MomentumFields>>);
    for (std::uint32_t s = 0; s < 6; ++s) {
      Particles Q = random_mixture(10 + s, 400, L, W, H);
      for (double& v : Q.vx) v += 3.0 * s;  // each snapshot has another mean velocity
      af.add(full, Q.spans());
      am.add(mom, Q.spans());
      ad.add(dens, Q.spans());
    }
    const CoarseGrainedFields rf = af.result();
    const BasicCoarseGrainedFields<MomentumFields> rm = am.result();
    const auto rd = ad.result();
    CHECK(rm.blocks == 3);
    CHECK(scaled_difference(rm.mean.Vx, rf.mean.Vx) <= 1e-13);
    CHECK(scaled_difference(rm.mean.Vz, rf.mean.Vz) <= 1e-12);
    CHECK(scaled_difference(rm.se.Vx, rf.se.Vx) <= 1e-9);
    CHECK(scaled_difference(rd.mean.c, rf.mean.c) <= 1e-14);
    CHECK(scaled_difference(rd.se.rho, rf.se.rho) <= 1e-9);
    // save/load of a non-default policy continues identically; another policy's state is refused
    std::stringstream st(std::ios::in | std::ios::out | std::ios::binary);
    am.save(st);
    BasicTimeAverage<MomentumFields> back(mom, 2);
    back.load(st);
    CHECK((back.result().mean.Vx == rm.mean.Vx).all());
    std::stringstream other(std::ios::in | std::ios::out | std::ios::binary);
    af.save(other);
    CHECK_THROWS_WITH(back.load(other), Contains("another fields policy"));
  }
}

TEST_CASE("A user-defined fields policy works through the same engine", "[cg][fields]") {
  const double L = 10, W = 12, H = 8, a = 3.7;
  const Particles P = random_mixture(8, 600, L, W, H, /*two_species=*/false);  // all r = 0.375
  const std::vector<double> constant(P.size(), a);
  const Domain dom = Domain::chute(L, W, H);
  CoarseGrainer<YZ, Lucy> full(dom, {2.0, 0.25});
  const Fields f = derive_fields(full.moments(P.spans()));
  SECTION("a constant scalar a gives a n; the radius gives r n") {
    CoarseGrainer<YZ, Lucy, TagFields> cg(dom, {2.0, 0.25}, TagFields{constant});
    const TagFields::Values t = derive_fields(cg.moments(P.spans()));
    CHECK((t.n == f.n).all());
    CHECK(scaled_difference(t.tag_density, a * f.n) <= 1e-14);
    CoarseGrainer<YZ, Lucy, TagFields> short_tags(dom, {2.0, 0.25}, TagFields{std::span<const double>(constant).first(10)});
    CHECK_THROWS_WITH(short_tags.moments(P.spans()), Contains("tag.size() = 10"));
    for (Eigen::Index i = 0; i < t.n.size(); ++i) {
      if (f.n(i) <= 0) continue;
      REQUIRE(t.tag_mean(i) == Approx(a).epsilon(1e-13));
      REQUIRE(t.radius_mean(i) == Approx(0.375).epsilon(1e-13));
    }
  }
  SECTION("a varying tag: a single particle's field is tag times the kernel divided by L") {
    Particles Q;
    Q.add(3.3, 6.1, 4.05, 0, 0, 0, 0.5, 1.0, 0);
    Q.add(7.0, 6.1, 4.05, 0, 0, 0, 0.5, 1.0, 0);  // same (y, z): the x-average adds the two tags
    const std::vector<double> tags{2.0, -0.5};
    CoarseGrainer<YZ, Lucy, TagFields> cg(dom, {2.0, 0.25}, TagFields{tags});
    const TagFields::Values t = derive_fields(cg.moments(Q.spans()));
    const Grid& g = cg.grid();
    for (std::size_t i = 0; i < g.size(); i += 13) {
      const auto idx = g.unflatten(i);
      const double r = std::hypot(g.coordinate(0, idx[0]) - 6.1, g.coordinate(1, idx[1]) - 4.05);
      const double phi = r < 2.0 ? 5 / (pi * 4.0) * (1 + 1.5 * r) * std::pow(1 - 0.5 * r, 3) : 0.0;  // 2-D Lucy, c = 2
      CHECK(t.tag_density(static_cast<Eigen::Index>(i)) == Approx(1.5 * phi / L).margin(1e-15));
      if (phi > 0) CHECK(t.tag_mean(static_cast<Eigen::Index>(i)) == Approx(0.75).epsilon(1e-13));
    }
  }
  SECTION("time average, profile, CSV and VTI of the user policy's fields") {
    CoarseGrainer<YZ, Lucy, TagFields> cg(dom, {2.0, 0.5}, TagFields{constant});
    BasicTimeAverage avg(cg, 1);
    avg.add(cg, P.spans());
    avg.add(cg, P.spans());
    const auto r = avg.result();
    const auto prof = vertical_profile(r, 6.0);
    CHECK(prof.column("tag_mean")(8) == Approx(a).epsilon(1e-13));
    CHECK(prof.column("tag_mean", true)(8) == Approx(0).margin(1e-12));
    CHECK_THROWS_WITH(prof.column("c"), Contains("field name = c") && Contains("Tag"));
    std::ostringstream os;
    write_csv(r, os);
    const std::string csv = os.str();
    CHECK_THAT(csv, Contains("# fields: Tag\n") && Contains("# column tag_mean [[tag]]: kernel-weighted mean tag"));
    CHECK_THAT(csv, Contains("\ny,z,n,tag_density,tag_mean,radius_mean,n_se,tag_density_se,tag_mean_se,radius_mean_se\n"));
    CHECK_THAT(csv, !Contains("psi") && !Contains("cL_over_c"));
    std::ostringstream vti;
    write_vti(r, vti);
    CHECK_THAT(vti.str(), Contains("Scalars=\"n\">") && Contains("Name=\"tag_mean\"") && Contains("Name=\"radius_mean_se\"") &&
                              !Contains("Name=\"V\"") && !Contains("psi"));
  }
  SECTION("reduced policies write their own columns; MomentumFields has psi and V") {
    CoarseGrainer<YZ, Lucy, DensityFields> dens(dom, {2.0, 0.5});
    std::ostringstream os;
    write_csv(snapshot_fields(dens, P.spans()), os);
    CHECK_THAT(os.str(), Contains("\ny,z,n,c,rho,n_se,c_se,rho_se\n") && Contains("# fields: Density\n"));
    CoarseGrainer<YZ, Lucy, MomentumFields> mom(dom, {2.0, 0.5});
    const auto sm = snapshot_fields(mom, P.spans());
    std::ostringstream om, vm;
    write_csv(sm, om);
    write_vti(sm, vm);
    CHECK_THAT(om.str(), Contains("\ny,z,n,c,rho,Vx,Vy,Vz,rhoVx,rhoVy,rhoVz,psi,n_se,"));
    CHECK_THAT(vm.str(), Contains("Scalars=\"c\" Vectors=\"V\"") && Contains("Name=\"psi\""));
    const CoarseGrainer<YZ, Lucy> fullc(dom, {2.0, 0.5});
    const auto sf = snapshot_fields(fullc, P.spans());
    CHECK(scaled_difference(stream_function(sm.grid, sm.mean), stream_function(sf.grid, sf.mean)) <= 1e-12);
  }
}

// ----------------------------------------------------------------------------------- validation

TEST_CASE("Invalid parameters throw std::invalid_argument naming parameter, value and range", "[cg][validation]") {
  const Domain chute = Domain::chute(20, 40, 20);
  CHECK_THROWS_WITH((CoarseGrainer<YZ, Lucy>(chute, {0.0, 0.25})), Contains("cutoff = 0") && Contains("> 0"));
  CHECK_THROWS_WITH((CoarseGrainer<YZ, Lucy>(chute, {-2.0, 0.25})), Contains("cutoff = -2") && Contains("> 0"));
  CHECK_THROWS_WITH((CoarseGrainer<YZ, Lucy>(chute, {std::nan(""), 0.25})), Contains("cutoff = nan") && Contains("finite"));
  CHECK_THROWS_WITH((CoarseGrainer<YZ, Lucy>(chute, {2.0, -0.1})), Contains("grid_spacing = -0.1") && Contains("> 0"));
  CHECK_THROWS_WITH((CoarseGrainer<XYZ, Lucy>(chute, {2.0, 1e-4})), Contains("grid_spacing = 0.0001") && Contains("2e8"));
  CHECK_THROWS_WITH(Domain::chute(0, 40, 20), Contains("domain length along x = 0") && Contains("> 0"));
  CHECK_THROWS_WITH(Domain::chute(20, -1, 20), Contains("domain length along y = -1"));
  CHECK_THROWS_WITH(Domain::chute(20, 40, 0), Contains("domain length along z = 0"));
  CHECK_THROWS_WITH(default_cutoff(-0.375, 0.75), Contains("radius_small = -0.375"));
  CoarseGrainer<YZ, Lucy> cg(chute, {2.0, 0.5});
  Particles P;
  P.add(1, 2, 3, 0, 0, 0, 0.5, 1, 0);
  P.add(1, 2, 3, 0, 0, 0, 0.5, 1, 1);
  {
    Particles Q = P;
    Q.vy.pop_back();
    CHECK_THROWS_WITH(cg.moments(Q.spans()), Contains("vy.size() = 1") && Contains("equal to x.size() = 2"));
  }
  {
    Particles Q = P;
    Q.s[1] = 2;
    CHECK_THROWS_WITH(cg.moments(Q.spans()), Contains("species[1] = 2") && Contains("0 (small) or 1 (large)"));
    Q.s[1] = -1;
    CHECK_THROWS_WITH(cg.moments(Q.spans()), Contains("species[1] = -1"));
  }
  {
    Particles Q = P;
    Q.r[0] = -0.5;
    CHECK_THROWS_WITH(cg.moments(Q.spans()), Contains("radius[0] = -0.5") && Contains(">= 0"));
  }
  {
    Particles Q = P;
    Q.m[1] = -1;
    CHECK_THROWS_WITH(cg.moments(Q.spans()), Contains("mass[1] = -1") && Contains(">= 0"));
  }
  {
    Particles Q = P;
    Q.z[0] = std::numeric_limits<double>::infinity();
    CHECK_THROWS_WITH(cg.moments(Q.spans()), Contains("z[0] = inf") && Contains("finite"));
  }
  CHECK_THROWS_WITH(TimeAverage(cg, 0), Contains("snapshots_per_block = 0") && Contains(">= 1"));
  CHECK_THROWS_WITH(SteadyStateMonitor(1, 10, 0.0), Contains("tolerance = 0"));
  CHECK_THROWS_WITH(SteadyStateMonitor(1, 0), Contains("window = 0"));
  CHECK_THROWS_WITH(particle_mass_flow_rate(P.spans(), 0.0), Contains("L = 0"));
  CHECK_THROWS_AS(TimeAverage(cg).result(), std::logic_error);
}

TEST_CASE("Test support: array reductions against hand values, NaN propagated", "[cg][support]") {
  Eigen::ArrayXXd a(2, 3);
  a << 1.0, -4.0, 2.0, 0.5, 3.0, -1.5;
  CHECK(max_abs(a) == 4.0);
  CHECK(max_of(a) == 3.0);
  CHECK(mean_of(a) == 1.0 / 6.0);  // (1 - 4 + 2 + 0.5 + 3 - 1.5) / 6, exact sums
  a(1, 2) = std::numeric_limits<double>::quiet_NaN();
  CHECK(std::isnan(max_abs(a)));  // so CHECK(max_abs(x) <= tol) fails on a NaN
  CHECK(std::isnan(max_of(a)));
  CHECK(std::isnan(mean_of(Eigen::ArrayXd())));
}
