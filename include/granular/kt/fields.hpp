// granular/kt/fields.hpp -- field-level predictions of section 5 on a (y, z) grid of the
// chute cross-section: predicted segregation index from measured temperature and
// concentration fields (5.21)-(5.23), w0 from conservation of the large grains, diffusion
// velocity (5.20) with finite-difference gradients, and comparison metrics.
//
// Fields are plain arrays on a rectilinear grid: a Field is an ny x nz row-major Eigen array,
// element (iy, iz) at iy*nz + iz (z varying fastest, as in the fields CSV). std::span
// overloads take the same layout. Grid coordinates need not be uniform but must be strictly
// increasing. Lengths in D, T in m* g D, velocities in sqrt(g D) (the paper's units), unless
// the caller uses another consistent system.
//
// Cells with no data (T or w not finite or <= 0, c not finite) are 'empty': predictions
// there are NaN and they are never part of the region where the theory is applied.
//
// Standard library and Eigen only.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formulas.hpp"
#include "validation.hpp"

namespace granular::kinetic_theory {

/// ny x nz field, row-major: (iy, iz) at iy*nz + iz, z fastest.
using Field = Eigen::Array<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Boolean mask on the same grid.
using Mask = Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Rectilinear grid: the unique y and z coordinates, strictly increasing.
struct Grid {
  std::vector<double> y;
  std::vector<double> z;
  std::size_t ny() const { return y.size(); }
  std::size_t nz() const { return z.size(); }
  std::size_t size() const { return y.size() * z.size(); }
};

namespace detail {

inline void check_grid(std::string_view where, const Grid& g) {
  if (g.y.empty() || g.z.empty())
    throw_invalid(where, "grid has ny = " + std::to_string(g.ny()) + ", nz = " +
                             std::to_string(g.nz()) + "; both must be >= 1");
  for (std::size_t i = 0; i < g.y.size(); ++i) {
    require_finite(where, "grid.y[" + std::to_string(i) + "]", g.y[i]);
    if (i > 0 && !(g.y[i] > g.y[i - 1]))
      throw_invalid(where, "grid.y must be strictly increasing (y[" + std::to_string(i) +
                               "] = " + format_number(g.y[i]) + " <= y[" +
                               std::to_string(i - 1) + "] = " + format_number(g.y[i - 1]) + ")");
  }
  for (std::size_t i = 0; i < g.z.size(); ++i) {
    require_finite(where, "grid.z[" + std::to_string(i) + "]", g.z[i]);
    if (i > 0 && !(g.z[i] > g.z[i - 1]))
      throw_invalid(where, "grid.z must be strictly increasing (z[" + std::to_string(i) +
                               "] = " + format_number(g.z[i]) + " <= z[" +
                               std::to_string(i - 1) + "] = " + format_number(g.z[i - 1]) + ")");
  }
}

template <class A>
inline void check_shape(std::string_view where, std::string_view name, const A& f,
                        const Grid& g) {
  if (static_cast<std::size_t>(f.rows()) != g.ny() ||
      static_cast<std::size_t>(f.cols()) != g.nz())
    throw_invalid(where, std::string(name) + " is " + std::to_string(f.rows()) + " x " +
                             std::to_string(f.cols()) + " but the grid is " +
                             std::to_string(g.ny()) + " x " + std::to_string(g.nz()) +
                             " (mismatched array sizes)");
}

inline Field from_span(std::string_view where, std::string_view name,
                       std::span<const double> s, const Grid& g) {
  require_same_size(where, name, s.size(), g.size());
  return Eigen::Map<const Field>(s.data(), static_cast<Eigen::Index>(g.ny()),
                                 static_cast<Eigen::Index>(g.nz()));
}

/// Cell widths for the integrals: half the distance to each neighbour (the full spacing
/// for a single-point axis is taken as 1).
inline std::vector<double> cell_widths(const std::vector<double>& x) {
  std::vector<double> h(x.size(), 1.0);
  if (x.size() < 2) return h;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double lo = i == 0 ? x[0] : 0.5 * (x[i] + x[i - 1]);
    const double hi = i + 1 == x.size() ? x[i] : 0.5 * (x[i] + x[i + 1]);
    h[i] = hi - lo;
  }
  return h;
}

inline std::string cell_name(const Grid& g, Eigen::Index iy, Eigen::Index iz) {
  return "cell (iy = " + std::to_string(iy) + ", iz = " + std::to_string(iz) + "; y = " +
         format_number(g.y[static_cast<std::size_t>(iy)]) +
         ", z = " + format_number(g.z[static_cast<std::size_t>(iz)]) + ")";
}

}  // namespace detail

/// Dimensionless temperature field w = (2T/(m g D))^{1/2} (after 5.21), m = m_L + m_S.
/// Empty cells (T not finite or <= 0) give NaN; T < 0 somewhere throws (corrupt data).
inline Field dimensionless_temperature(const Field& T, double m, double g = 1.0, double D = 1.0) {
  constexpr std::string_view where = "dimensionless_temperature(Field)";
  detail::require_positive(where, "m", m);
  detail::require_positive(where, "g", g);
  detail::require_positive(where, "D", D);
  Field w(T.rows(), T.cols());
  for (Eigen::Index i = 0; i < T.rows(); ++i)
    for (Eigen::Index k = 0; k < T.cols(); ++k) {
      const double t = T(i, k);
      if (t < 0.0)
        detail::throw_out_of_range(where, "T(" + std::to_string(i) + ", " + std::to_string(k) + ")",
                                   t, "[0, inf) (0 or NaN marks an empty cell)");
      w(i, k) = (std::isfinite(t) && t > 0.0) ? std::sqrt(2.0 * t / (m * g * D))
                                               : std::numeric_limits<double>::quiet_NaN();
    }
  return w;
}

/// Region where the theory is applied: finite c > threshold (threshold in [0, 1]).
inline Mask theory_region(const Field& c, double threshold = 0.5) {
  detail::require_closed("theory_region", "threshold", threshold, 0.0, 1.0);
  Mask m(c.rows(), c.cols());
  for (Eigen::Index i = 0; i < c.size(); ++i) {
    const double v = c.data()[i];
    m.data()[i] = std::isfinite(v) && v > threshold;
  }
  return m;
}

/// Parameters of the prediction.
struct SegregationModel {
  double r_S = 0.425;  ///< small radius (D); default: the paper's 2 r_S = 0.85 D
  double r_L = 0.575;  ///< large radius (D); default: the paper's 2 r_L = 1.15 D
  /// Masses (m*); used for delta_m when same_material is false.
  double m_S = 8.0 * 0.425 * 0.425 * 0.425;
  double m_L = 8.0 * 0.575 * 0.575 * 0.575;
  /// Same material: delta_m := 1.5 delta_r, the closed form (5.23). Otherwise (5.21) is
  /// integrated along z with delta_m from the masses.
  bool same_material = true;
  double c_uniform = paper_concentration;  ///< uniform core concentration (G, lambda), 0.59
  double c_M = default_c_M;                ///< critical volume fraction of G
  Coefficients coefficients = Coefficients::paper;
  double cos_theta = std::cos(35.0 * std::numbers::pi / 180.0);  ///< g cos(theta)/g, (0, 1]
  double threshold = 0.5;  ///< region c > threshold, in [0, 1]
  /// Reference height of the z integration (different materials); default: the lowest z
  /// of the region. Snapped to the nearest grid z.
  std::optional<double> z_ref{};
};

/// Result of predict_segregation().
struct SegregationPrediction {
  Field X;                  ///< predicted X (NaN in empty cells)
  Mask region;              ///< cells of the region (c > threshold and w valid)
  double w0 = 0;            ///< w at which X = 0 (on the reference height z_ref for the
                            ///< different-materials case); NaN if b G = 0
  double potential = 0;     ///< F0 = b G ln w0, the constant of (5.21)/(5.22)
  double exponent = 0;      ///< 2 b G: the exponent a of (5.23) in the same-material case
  double bG = 0;            ///< coefficient of ln w in the potential
  double beta = 0;          ///< gravity factor delta_m - 1.5 delta_r
  double z_ref = 0;         ///< reference height used (different materials)
  bool w0_solved = false;   ///< true if w0 was chosen by conservation
  double N_L_measured = 0;  ///< sum over the region of n (1/2 + X_measured) dA
  double N_L_predicted = 0; ///< sum over the region of n (1/2 + X_predicted) dA
  double residual = 0;      ///< (N_L_predicted - N_L_measured)/N_L_measured
  int iterations = 0;       ///< bisection iterations
  std::size_t region_cells = 0;
};

namespace detail {

struct PreparedModel {
  double dr, dm, G, bG, beta;
};

inline PreparedModel prepare(std::string_view where, const SegregationModel& m) {
  require_positive(where, "r_S", m.r_S);
  require_positive(where, "r_L", m.r_L);
  require_positive(where, "m_S", m.m_S);
  require_positive(where, "m_L", m.m_L);
  check_c(where, m.c_uniform, m.c_M);
  require_closed(where, "threshold", m.threshold, 0.0, 1.0);
  if (!m.same_material) require_open(where, "cos_theta", m.cos_theta, 0.0, 1.0 + 1e-15);
  PreparedModel p{};
  p.dr = m.r_L / m.r_S - 1.0;
  p.dm = m.same_material ? same_material_delta_m(p.dr) : (m.m_L - m.m_S) / (m.m_L + m.m_S);
  p.G = radial_distribution(m.c_uniform, m.c_M);
  const double b = m.same_material ? same_material_coefficient(m.c_uniform, m.coefficients) * p.dr
                                   : log_w_coefficient(m.c_uniform, p.dr, p.dm, m.coefficients);
  p.bG = b * p.G;
  p.beta = m.same_material ? 0.0 : gravity_factor(p.dr, p.dm);
  return p;
}

}  // namespace detail

/// Integral I(y, z) = int_{z_ref}^{z} dz'/w(y, z')^2 on each vertical line (trapezoid
/// rule on the grid), the integral of the right-hand side of (5.21). NaN beyond any empty
/// cell met on the way from z_ref. iz_ref is the grid index of z_ref.
inline Field inverse_square_w_integral(const Grid& grid, const Field& w, Eigen::Index iz_ref) {
  constexpr std::string_view where = "inverse_square_w_integral";
  detail::check_grid(where, grid);
  detail::check_shape(where, "w", w, grid);
  if (iz_ref < 0 || iz_ref >= w.cols())
    detail::throw_out_of_range(where, "iz_ref", static_cast<double>(iz_ref),
                               "[0, nz - 1] = [0, " + std::to_string(w.cols() - 1) + "]");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Field I = Field::Constant(w.rows(), w.cols(), nan);
  auto f = [&](Eigen::Index iy, Eigen::Index iz) {
    const double v = w(iy, iz);
    return (std::isfinite(v) && v > 0.0) ? 1.0 / (v * v) : nan;
  };
  for (Eigen::Index iy = 0; iy < w.rows(); ++iy) {
    if (!std::isfinite(f(iy, iz_ref))) continue;
    I(iy, iz_ref) = 0.0;
    for (Eigen::Index iz = iz_ref + 1; iz < w.cols(); ++iz) {
      const double dz = grid.z[static_cast<std::size_t>(iz)] - grid.z[static_cast<std::size_t>(iz - 1)];
      I(iy, iz) = I(iy, iz - 1) + 0.5 * (f(iy, iz - 1) + f(iy, iz)) * dz;  // NaN propagates
    }
    for (Eigen::Index iz = iz_ref - 1; iz >= 0; --iz) {
      const double dz = grid.z[static_cast<std::size_t>(iz + 1)] - grid.z[static_cast<std::size_t>(iz)];
      I(iy, iz) = I(iy, iz + 1) - 0.5 * (f(iy, iz + 1) + f(iy, iz)) * dz;
    }
  }
  return I;
}

/// Predicted segregation index field (5.21)-(5.23).
///
/// Same material (model.same_material): X = -(1/2) tanh((a/2) ln(w/w0)), a = 2 b G,
/// b = 5.1 delta_r (paper) or 5.069 delta_r (exact at c = 0.59), G = G(c_uniform) -- the
/// closed form (5.23), with the uniform core concentration of section 5.
///
/// Different materials: (5.21) is integrated along z on each vertical line, assuming w
/// varies along the line and the constant of integration F0 is the same on all lines:
///   atanh(2X) + bG ln w = F0 - beta cos(theta) int_{z_ref}^{z} dz'/w^2,
///   beta = delta_m - 1.5 delta_r,  F0 = bG ln w0,
/// with b = 6.2 delta_m - 4.2 delta_r (paper) or the exact value. The y component of
/// (5.21) holds exactly only where int dz/w^2 does not depend on y (see the docs).
///
/// w0: if given it is used; otherwise F0 (hence w0) is chosen by bisection so that the
/// number of large grains in the region is conserved,
///   sum_region n (1/2 + X_pred) dA = sum_region n (1/2 + X_measured) dA,
/// where the region is c > threshold with valid w. n is the measured mixture number
/// density (any unit; only its shape matters). X_pred is computed in all non-empty cells.
///
/// Throws std::invalid_argument for bad parameters, mismatched sizes, a region with empty
/// cells or non-finite n / X_measured, an empty region, or a measured mean X outside
/// (-1/2, 1/2) (no w0 can conserve it).
inline SegregationPrediction predict_segregation(const Grid& grid, const Field& w, const Field& c,
                                                 const Field& n, const Field& X_measured,
                                                 const SegregationModel& model,
                                                 std::optional<double> w0 = std::nullopt) {
  constexpr std::string_view where = "predict_segregation";
  detail::check_grid(where, grid);
  detail::check_shape(where, "w", w, grid);
  detail::check_shape(where, "c", c, grid);
  detail::check_shape(where, "n", n, grid);
  detail::check_shape(where, "X_measured", X_measured, grid);
  const auto p = detail::prepare(where, model);
  if (w0) detail::require_positive(where, "w0", *w0);

  SegregationPrediction out;
  out.bG = p.bG;
  out.beta = p.beta;
  out.exponent = 2.0 * p.bG;
  const Eigen::Index ny = w.rows(), nz = w.cols();
  const double nan = std::numeric_limits<double>::quiet_NaN();

  auto valid_w = [&](Eigen::Index iy, Eigen::Index iz) {
    const double v = w(iy, iz);
    return std::isfinite(v) && v > 0.0;
  };
  out.region = theory_region(c, model.threshold);
  for (Eigen::Index iy = 0; iy < ny; ++iy)
    for (Eigen::Index iz = 0; iz < nz; ++iz) {
      const double cv = c(iy, iz);
      if (std::isfinite(cv) && (cv < 0.0 || cv > 1.0))
        detail::throw_out_of_range(where, "c at " + detail::cell_name(grid, iy, iz), cv, "[0, 1]");
      if (!out.region(iy, iz)) continue;
      if (!valid_w(iy, iz))
        detail::throw_invalid(where, "w = " + detail::format_number(w(iy, iz)) + " at " +
                                         detail::cell_name(grid, iy, iz) +
                                         " inside the region c > threshold; allowed (0, inf)");
      if (!(std::isfinite(n(iy, iz)) && n(iy, iz) >= 0.0))
        detail::throw_out_of_range(where, "n at " + detail::cell_name(grid, iy, iz), n(iy, iz),
                                   "[0, inf)");
      if (!(std::isfinite(X_measured(iy, iz)) && std::abs(X_measured(iy, iz)) <= 0.5))
        detail::throw_out_of_range(where, "X_measured at " + detail::cell_name(grid, iy, iz),
                                   X_measured(iy, iz), "[-0.5, 0.5]");
      ++out.region_cells;
    }
  if (out.region_cells == 0)
    detail::throw_invalid(where, "the region c > threshold = " +
                                     detail::format_number(model.threshold) +
                                     " contains no cell");

  // The part of the potential that does not depend on F0: u = bG ln w + beta cos I.
  Field u = Field::Constant(ny, nz, nan);
  out.z_ref = nan;
  if (p.beta != 0.0) {
    double zr = std::numeric_limits<double>::infinity();
    if (model.z_ref) {
      detail::require_finite(where, "z_ref", *model.z_ref);
      zr = *model.z_ref;
    } else {
      for (Eigen::Index iy = 0; iy < ny; ++iy)
        for (Eigen::Index iz = 0; iz < nz; ++iz)
          if (out.region(iy, iz)) zr = std::min(zr, grid.z[static_cast<std::size_t>(iz)]);
    }
    Eigen::Index iz_ref = 0;
    for (Eigen::Index iz = 1; iz < nz; ++iz)
      if (std::abs(grid.z[static_cast<std::size_t>(iz)] - zr) <
          std::abs(grid.z[static_cast<std::size_t>(iz_ref)] - zr))
        iz_ref = iz;
    out.z_ref = grid.z[static_cast<std::size_t>(iz_ref)];
    const Field I = inverse_square_w_integral(grid, w, iz_ref);
    for (Eigen::Index iy = 0; iy < ny; ++iy)
      for (Eigen::Index iz = 0; iz < nz; ++iz)
        if (valid_w(iy, iz)) u(iy, iz) = p.bG * std::log(w(iy, iz)) + p.beta * model.cos_theta * I(iy, iz);
  } else {
    for (Eigen::Index iy = 0; iy < ny; ++iy)
      for (Eigen::Index iz = 0; iz < nz; ++iz)
        if (valid_w(iy, iz)) u(iy, iz) = p.bG * std::log(w(iy, iz));
  }
  for (Eigen::Index iy = 0; iy < ny; ++iy)
    for (Eigen::Index iz = 0; iz < nz; ++iz)
      if (out.region(iy, iz) && !std::isfinite(u(iy, iz)))
        detail::throw_invalid(where, "the z integral of 1/w^2 from z_ref = " +
                                         detail::format_number(out.z_ref) + " crosses an empty cell "
                                         "before reaching the region " +
                                         detail::cell_name(grid, iy, iz) +
                                         "; choose z_ref inside the flow");

  // Weights n dA over the region, and the measured large-grain number.
  const auto hy = detail::cell_widths(grid.y), hz = detail::cell_widths(grid.z);
  double N = 0, N_L = 0;
  for (Eigen::Index iy = 0; iy < ny; ++iy)
    for (Eigen::Index iz = 0; iz < nz; ++iz)
      if (out.region(iy, iz)) {
        const double wt = n(iy, iz) * hy[static_cast<std::size_t>(iy)] * hz[static_cast<std::size_t>(iz)];
        N += wt;
        N_L += wt * (0.5 + X_measured(iy, iz));
      }
  if (!(N > 0.0)) detail::throw_invalid(where, "the number density n is zero over the whole region");
  out.N_L_measured = N_L;

  auto predicted_N_L = [&](double F0) {
    double s = 0;
    for (Eigen::Index iy = 0; iy < ny; ++iy)
      for (Eigen::Index iz = 0; iz < nz; ++iz)
        if (out.region(iy, iz)) {
          const double wt = n(iy, iz) * hy[static_cast<std::size_t>(iy)] * hz[static_cast<std::size_t>(iz)];
          s += wt * (0.5 + 0.5 * std::tanh(F0 - u(iy, iz)));
        }
    return s;
  };

  double F0;
  if (w0) {
    F0 = p.bG * std::log(*w0);
  } else {
    const double mean_X = N_L / N - 0.5;
    if (!(mean_X > -0.5 && mean_X < 0.5))
      detail::throw_out_of_range(where, "mean X_measured over the region (n-weighted)", mean_X,
                                 "(-0.5, 0.5) (the region must hold both species to fix w0)");
    double umin = std::numeric_limits<double>::infinity(), umax = -umin;
    for (Eigen::Index iy = 0; iy < ny; ++iy)
      for (Eigen::Index iz = 0; iz < nz; ++iz)
        if (out.region(iy, iz)) {
          umin = std::min(umin, u(iy, iz));
          umax = std::max(umax, u(iy, iz));
        }
    // predicted_N_L is increasing in F0; at umin - 40 every tanh is -1 to 1e-34.
    double lo = umin - 40.0, hi = umax + 40.0;
    int it = 0;
    for (; it < 400; ++it) {
      const double mid = 0.5 * (lo + hi);
      if (mid <= lo || mid >= hi) break;
      (predicted_N_L(mid) < N_L ? lo : hi) = mid;
    }
    out.iterations = it;
    // pick the end of the final bracket with the smaller residual
    F0 = std::abs(predicted_N_L(lo) - N_L) <= std::abs(predicted_N_L(hi) - N_L) ? lo : hi;
    out.w0_solved = true;
  }
  out.potential = F0;
  out.w0 = p.bG != 0.0 ? std::exp(F0 / p.bG) : (w0 ? *w0 : nan);

  out.X = Field::Constant(ny, nz, nan);
  for (Eigen::Index iy = 0; iy < ny; ++iy)
    for (Eigen::Index iz = 0; iz < nz; ++iz)
      if (std::isfinite(u(iy, iz))) out.X(iy, iz) = 0.5 * std::tanh(F0 - u(iy, iz));
  out.N_L_predicted = predicted_N_L(F0);
  out.residual = N_L > 0.0 ? (out.N_L_predicted - N_L) / N_L : out.N_L_predicted - N_L;
  return out;
}

/// std::span overload: fields of ny*nz values, z fastest (index iy*nz + iz).
inline SegregationPrediction predict_segregation(std::span<const double> y, std::span<const double> z,
                                                 std::span<const double> w, std::span<const double> c,
                                                 std::span<const double> n,
                                                 std::span<const double> X_measured,
                                                 const SegregationModel& model,
                                                 std::optional<double> w0 = std::nullopt) {
  constexpr std::string_view where = "predict_segregation";
  Grid g{{y.begin(), y.end()}, {z.begin(), z.end()}};
  detail::check_grid(where, g);
  return predict_segregation(g, detail::from_span(where, "w", w, g), detail::from_span(where, "c", c, g),
                             detail::from_span(where, "n", n, g),
                             detail::from_span(where, "X_measured", X_measured, g), model, w0);
}

// ---------------------------------------------------------------------------------------
// Gradients and the diffusion velocity (5.20)
// ---------------------------------------------------------------------------------------

/// Partial derivatives of f on the grid: second-order central differences
/// (f[i+1] - f[i-1])/(x[i+1] - x[i-1]) in the interior, one-sided where a neighbour is
/// outside the grid or empty (non-finite), NaN where both are, 0 along an axis with one point.
struct Gradient {
  Field d_dy;
  Field d_dz;
};

inline Gradient gradient(const Grid& grid, const Field& f) {
  constexpr std::string_view where = "gradient";
  detail::check_grid(where, grid);
  detail::check_shape(where, "f", f, grid);
  const Eigen::Index ny = f.rows(), nz = f.cols();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Gradient g{Field::Constant(ny, nz, nan), Field::Constant(ny, nz, nan)};
  auto ok = [&](Eigen::Index i, Eigen::Index k) {
    return i >= 0 && k >= 0 && i < ny && k < nz && std::isfinite(f(i, k));
  };
  for (Eigen::Index i = 0; i < ny; ++i)
    for (Eigen::Index k = 0; k < nz; ++k) {
      if (!ok(i, k)) continue;
      // y
      if (ny == 1) {
        g.d_dy(i, k) = 0.0;
      } else {
        const bool m = ok(i - 1, k), pl = ok(i + 1, k);
        const auto yy = [&](Eigen::Index j) { return grid.y[static_cast<std::size_t>(j)]; };
        if (m && pl) g.d_dy(i, k) = (f(i + 1, k) - f(i - 1, k)) / (yy(i + 1) - yy(i - 1));
        else if (pl) g.d_dy(i, k) = (f(i + 1, k) - f(i, k)) / (yy(i + 1) - yy(i));
        else if (m) g.d_dy(i, k) = (f(i, k) - f(i - 1, k)) / (yy(i) - yy(i - 1));
      }
      // z
      if (nz == 1) {
        g.d_dz(i, k) = 0.0;
      } else {
        const bool m = ok(i, k - 1), pl = ok(i, k + 1);
        const auto zz = [&](Eigen::Index j) { return grid.z[static_cast<std::size_t>(j)]; };
        if (m && pl) g.d_dz(i, k) = (f(i, k + 1) - f(i, k - 1)) / (zz(k + 1) - zz(k - 1));
        else if (pl) g.d_dz(i, k) = (f(i, k + 1) - f(i, k)) / (zz(k + 1) - zz(k));
        else if (m) g.d_dz(i, k) = (f(i, k) - f(i, k - 1)) / (zz(k) - zz(k - 1));
      }
    }
  return g;
}

/// v_L - v_S field (units sqrt(g D) in the paper's units).
struct DiffusionVelocityField {
  Field vx;  ///< streamwise component (gravity term only: fields do not vary along x)
  Field vy;  ///< transverse component
  Field vz;  ///< component normal to the base (upward)
  std::size_t skipped_cells = 0;  ///< non-empty cells where (5.20) is not defined (NaN)
};

/// Diffusion velocity v_L - v_S from (5.20), cell by cell, with the local c (for G,
/// lambda, g_LS = G/c), n = 3c/(4 pi r^3) (eq. 5.17), n_L = n (1/2 + X), n_S = n (1/2 - X),
/// D_LS from the consistent (5.5), and finite-difference gradients of T and X
/// (gradient()). Gravity g = g (sin theta, 0, -cos theta) in the chute frame (x downslope,
/// z normal to the base, upward). In the paper's units pass g = 1, lengths in D, masses in
/// m*, T in m* g D; the velocity is then in sqrt(g D).
/// delta_m: 1.5 delta_r if model.same_material, otherwise from the masses; coefficients:
/// model.coefficients. Cells with c outside (0, c_M), |X| >= 1/2, T <= 0 or non-finite
/// inputs give NaN and are counted in skipped_cells.
inline DiffusionVelocityField diffusion_velocity(const Grid& grid, const Field& T, const Field& c,
                                                 const Field& X, const SegregationModel& model,
                                                 double theta_radians, double g = 1.0) {
  constexpr std::string_view where = "diffusion_velocity(Field)";
  detail::check_grid(where, grid);
  detail::check_shape(where, "T", T, grid);
  detail::check_shape(where, "c", c, grid);
  detail::check_shape(where, "X", X, grid);
  const auto p = detail::prepare(where, model);
  detail::require_closed(where, "theta (rad)", theta_radians, -std::numbers::pi / 2, std::numbers::pi / 2);
  detail::require_positive(where, "g", g);
  const Eigen::Index ny = T.rows(), nz = T.cols();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  DiffusionVelocityField out{Field::Constant(ny, nz, nan), Field::Constant(ny, nz, nan),
                             Field::Constant(ny, nz, nan), 0};
  Field Tc = T;
  for (Eigen::Index i = 0; i < Tc.size(); ++i)
    if (!(Tc.data()[i] > 0.0)) Tc.data()[i] = nan;
  const Gradient gT = gradient(grid, Tc), gX = gradient(grid, X);
  const double r = 0.5 * (model.r_S + model.r_L);
  // For the same material only delta_m = 1.5 delta_r and the total mass m = m_L + m_S
  // matter: keep m and use the linearised mass ratio.
  SpherePair pr{model.r_S, model.r_L, model.m_S, model.m_L};
  if (model.same_material) {
    const double m = model.m_S + model.m_L;
    pr.m_S = 0.5 * m * (1.0 - p.dm);
    pr.m_L = 0.5 * m * (1.0 + p.dm);
  }
  const Eigen::Vector3d gv(g * std::sin(theta_radians), 0.0, -g * std::cos(theta_radians));
  for (Eigen::Index i = 0; i < ny; ++i)
    for (Eigen::Index k = 0; k < nz; ++k) {
      const double cv = c(i, k), Tv = Tc(i, k), Xv = X(i, k);
      const bool empty = !std::isfinite(Tv) || !std::isfinite(cv) || !(cv > 0.0);
      if (empty) continue;
      if (!(cv < model.c_M) || !(std::abs(Xv) < 0.5) || !std::isfinite(gT.d_dy(i, k)) ||
          !std::isfinite(gT.d_dz(i, k)) || !std::isfinite(gX.d_dy(i, k)) ||
          !std::isfinite(gX.d_dz(i, k))) {
        ++out.skipped_cells;
        continue;
      }
      const double n = 3.0 * cv / (4.0 * std::numbers::pi * r * r * r);
      LocalState s{n * (0.5 + Xv), n * (0.5 - Xv), cv, Tv,
                   Eigen::Vector3d(0.0, gT.d_dy(i, k), gT.d_dz(i, k)),
                   Eigen::Vector3d(0.0, gX.d_dy(i, k), gX.d_dz(i, k))};
      const Eigen::Vector3d v = kinetic_theory::diffusion_velocity(s, pr, gv, p.dm, model.coefficients, model.c_M);
      out.vx(i, k) = v.x();
      out.vy(i, k) = v.y();
      out.vz(i, k) = v.z();
    }
  return out;
}

// ---------------------------------------------------------------------------------------
// Comparison metrics
// ---------------------------------------------------------------------------------------

struct Extremum {
  double value = std::numeric_limits<double>::quiet_NaN();
  double y = std::numeric_limits<double>::quiet_NaN();
  double z = std::numeric_limits<double>::quiet_NaN();
};

struct ComparisonMetrics {
  std::size_t cells = 0;     ///< cells compared (mask true, both values finite)
  double rms = 0;            ///< sqrt(mean (X_pred - X_meas)^2)
  double bias = 0;           ///< mean (X_pred - X_meas)
  double correlation = 0;    ///< Pearson correlation (NaN if a field is constant)
  Extremum max_measured, min_measured, max_predicted, min_predicted;
  /// Maxima in each half y < y_mid and y >= y_mid, y_mid the centre of the grid: the
  /// centres of the two segregation spots the paper compares (figure 7).
  Extremum max_measured_left, max_measured_right, max_predicted_left, max_predicted_right;
};

/// Metrics of predicted vs measured X over the cells of mask (e.g. the theory region).
/// Unweighted (each grid cell counts once).
inline ComparisonMetrics compare_segregation(const Grid& grid, const Field& X_measured,
                                             const Field& X_predicted, const Mask& mask) {
  constexpr std::string_view where = "compare_segregation";
  detail::check_grid(where, grid);
  detail::check_shape(where, "X_measured", X_measured, grid);
  detail::check_shape(where, "X_predicted", X_predicted, grid);
  detail::check_shape(where, "mask", mask, grid);
  ComparisonMetrics m;
  const double y_mid = 0.5 * (grid.y.front() + grid.y.back());
  auto update_max = [](Extremum& e, double v, double y, double z) {
    if (!(e.value >= v)) e = {v, y, z};
  };
  auto update_min = [](Extremum& e, double v, double y, double z) {
    if (!(e.value <= v)) e = {v, y, z};
  };
  std::vector<double> va, vb;
  for (Eigen::Index i = 0; i < X_measured.rows(); ++i)
    for (Eigen::Index k = 0; k < X_measured.cols(); ++k) {
      const double a = X_measured(i, k), b = X_predicted(i, k);
      if (!mask(i, k) || !std::isfinite(a) || !std::isfinite(b)) continue;
      const double y = grid.y[static_cast<std::size_t>(i)], z = grid.z[static_cast<std::size_t>(k)];
      va.push_back(a);
      vb.push_back(b);
      update_max(m.max_measured, a, y, z);
      update_min(m.min_measured, a, y, z);
      update_max(m.max_predicted, b, y, z);
      update_min(m.min_predicted, b, y, z);
      update_max(y < y_mid ? m.max_measured_left : m.max_measured_right, a, y, z);
      update_max(y < y_mid ? m.max_predicted_left : m.max_predicted_right, b, y, z);
    }
  m.cells = va.size();
  if (m.cells == 0) detail::throw_invalid(where, "no cell to compare (mask empty or values not finite)");
  const double N = static_cast<double>(m.cells);
  double ma = 0, mb = 0, sd = 0, sdd = 0;
  for (std::size_t j = 0; j < va.size(); ++j) {
    ma += va[j];
    mb += vb[j];
    sd += vb[j] - va[j];
    sdd += (vb[j] - va[j]) * (vb[j] - va[j]);
  }
  ma /= N;
  mb /= N;
  double saa = 0, sbb = 0, sab = 0;
  for (std::size_t j = 0; j < va.size(); ++j) {
    saa += (va[j] - ma) * (va[j] - ma);
    sbb += (vb[j] - mb) * (vb[j] - mb);
    sab += (va[j] - ma) * (vb[j] - mb);
  }
  m.rms = std::sqrt(sdd / N);
  m.bias = sd / N;
  m.correlation = (saa > 0.0 && sbb > 0.0) ? sab / std::sqrt(saa * sbb)
                                           : std::numeric_limits<double>::quiet_NaN();
  return m;
}

}  // namespace granular::kinetic_theory
