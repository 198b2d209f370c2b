#pragma once
// granular/cg/chute.hpp — derived quantities of the chute cross-section (YZ fields):
//   * stream function ψ of the transverse mass flux:  ∂ψ/∂z = ρ V_y,  ∂ψ/∂y = −ρ V_z,
//     obtained as ψ(y, z) = ∫_0^z ρ V_y(y, z') dz' (trapezoid; ψ = 0 on the impermeable floor).
//     Iso-lines of ψ are streamlines of (ρV_y, ρV_z); for a steady x-averaged flow that flux is
//     divergence free.  Units M L^-1 T^-1.
//   The stream function needs fields ρ and V_y (BinaryMixtureFields, MomentumFields, or any policy
//   whose Values have members rho and Vy); the mass flow rate per species needs BinaryMixtureFields.
//   * vertical profile of every field at a given y (linear interpolation between grid columns;
//     the paper uses y = 10 D);
//   * mass flow rate per species through the section, Q_I = ∫∫ ρ_I V_{I,x} dy dz (trapezoid) [M T^-1],
//     which equals Σ_I m v_x / L over the particles when no kernel mass is lost at walls.

#include <Eigen/Dense>

#include <cmath>
#include <concepts>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "granular/cg/particles.hpp"
#include "granular/cg/time_average.hpp"
#include "granular/cg/validation.hpp"

namespace granular::cg {

namespace detail {
inline void require_yz(const Grid& g, std::string_view what) {
  if (!(g.dimension == 2 && g.axes[0] == 1 && g.axes[1] == 2))
    throw_invalid_argument(std::string(what) + ": grid dimension", g.dimension, "a YZ grid (coordinates YZ)");
}
/// Trapezoid weights along resolved dimension d (uniform for periodic axes).
inline std::vector<double> trapezoid_weights(const Grid& g, int d) {
  const auto ud = static_cast<std::size_t>(d);
  std::vector<double> w(g.count[ud], g.spacing[ud]);
  if (!g.periodic[ud] && w.size() > 1) w.front() = w.back() = 0.5 * g.spacing[ud];
  if (!g.periodic[ud] && w.size() == 1) w[0] = 0.0;
  return w;
}
}  // namespace detail

/// Field values with a mass density `rho` and a transverse velocity `Vy` (enough for ψ).
template <class V>
concept HasTransverseMassFlux = requires(const V& v) {
  { v.rho } -> std::convertible_to<const Eigen::ArrayXd&>;
  { v.Vy } -> std::convertible_to<const Eigen::ArrayXd&>;
};

/// Stream function ψ [M L^-1 T^-1] of the transverse mass flux (ρV_y, ρV_z) on a YZ grid.
template <HasTransverseMassFlux V>
[[nodiscard]] Eigen::ArrayXd stream_function(const Grid& grid, const V& f) {
  detail::require_yz(grid, "stream_function");
  const std::size_t ny = grid.count[0], nz = grid.count[1];
  const double hz = grid.spacing[1];
  Eigen::ArrayXd psi = Eigen::ArrayXd::Zero(static_cast<Eigen::Index>(grid.size()));
  for (std::size_t j = 0; j < ny; ++j) {
    double acc = 0.0;
    for (std::size_t k = 1; k < nz; ++k) {
      const auto a = static_cast<Eigen::Index>(j * nz + k - 1), b = static_cast<Eigen::Index>(j * nz + k);
      acc += 0.5 * hz * (f.rho(a) * f.Vy(a) + f.rho(b) * f.Vy(b));
      psi(b) = acc;
    }
  }
  return psi;
}

/// Every field of policy F (and its standard error) along z at one y.
template <CoarseGrainingFields F>
struct BasicVerticalProfile {
  double y = 0.0;
  std::vector<double> z;
  typename F::Values mean, se;  ///< arrays of length z.size()
  /// Column by field name (throws std::invalid_argument for an unknown name).
  [[nodiscard]] const Eigen::ArrayXd& column(std::string_view name, bool standard_error = false) const {
    if (const auto* info = find_field<F>(name)) return (standard_error ? se : mean).*(info->member);
    throw_invalid_argument("field name", name, "one of the names in the table of the fields policy " + std::string(F::name));
  }
};

/// Vertical profile of the default policy's fields.
using VerticalProfile = BasicVerticalProfile<BinaryMixtureFields>;

/// Vertical profile at transverse position y ∈ [0, W] (linear interpolation in y).
template <CoarseGrainingFields F>
[[nodiscard]] BasicVerticalProfile<F> vertical_profile(const BasicCoarseGrainedFields<F>& fields, double y) {
  const Grid& g = fields.grid;
  detail::require_yz(g, "vertical_profile");
  const std::size_t ny = g.count[0], nz = g.count[1];
  const double ymax = g.coordinate(0, ny - 1);
  if (!(std::isfinite(y) && y >= 0.0 && y <= ymax))
    throw_invalid_argument("y", y, "0 <= y <= " + std::to_string(ymax));
  std::size_t j = static_cast<std::size_t>(std::floor(y / g.spacing[0]));
  if (j >= ny - 1) j = ny > 1 ? ny - 2 : 0;
  const double t = ny > 1 ? (y - g.coordinate(0, j)) / g.spacing[0] : 0.0;
  BasicVerticalProfile<F> p;
  p.y = y;
  p.mean = make_values<F>(nz);
  p.se = make_values<F>(nz);
  for (std::size_t k = 0; k < nz; ++k) p.z.push_back(g.coordinate(1, k));
  for (const auto& info : F::table)
    for (int which = 0; which < 2; ++which) {
      const Eigen::ArrayXd& src = (which == 0 ? fields.mean : fields.se).*(info.member);
      Eigen::ArrayXd& dst = (which == 0 ? p.mean : p.se).*(info.member);
      for (std::size_t k = 0; k < nz; ++k) {
        const double a = src(static_cast<Eigen::Index>(j * nz + k));
        const double b = ny > 1 ? src(static_cast<Eigen::Index>((j + 1) * nz + k)) : a;
        dst(static_cast<Eigen::Index>(k)) = (1.0 - t) * a + t * b;
      }
    }
  return p;
}

struct MassFlowRate {
  double small = 0.0;  ///< Q_S [M T^-1]
  double large = 0.0;  ///< Q_L [M T^-1]
  [[nodiscard]] double total() const noexcept { return small + large; }
};

/// Mass flow rate per species through the y–z section: Q_I = ∫ ρ_I V_{I,x} dA.
/// YZ: trapezoid over the (y, z) grid; Z: W ∫ dz; XYZ: (1/L) ∫ dx dy dz.
[[nodiscard]] inline MassFlowRate mass_flow_rate(const CoarseGrainedFields& fields) {
  const Grid& g = fields.grid;
  std::array<std::vector<double>, 3> w;
  for (int d = 0; d < g.dimension; ++d) w[static_cast<std::size_t>(d)] = detail::trapezoid_weights(g, d);
  double factor = 1.0;
  bool x_resolved = false;
  for (int d = 0; d < g.dimension; ++d) x_resolved = x_resolved || g.axes[static_cast<std::size_t>(d)] == 0;
  if (x_resolved) factor /= fields.metadata.domain.axis(0).length;
  bool y_resolved = false;
  for (int d = 0; d < g.dimension; ++d) y_resolved = y_resolved || g.axes[static_cast<std::size_t>(d)] == 1;
  if (!y_resolved) factor *= fields.metadata.domain.axis(1).length;
  MassFlowRate q;
  for (std::size_t i = 0; i < g.size(); ++i) {
    const auto idx = g.unflatten(i);
    double wi = factor;
    for (int d = 0; d < g.dimension; ++d) wi *= w[static_cast<std::size_t>(d)][idx[static_cast<std::size_t>(d)]];
    const auto e = static_cast<Eigen::Index>(i);
    q.small += wi * fields.mean.rho_S(e) * fields.mean.Vx_S(e);
    q.large += wi * fields.mean.rho_L(e) * fields.mean.Vx_L(e);
  }
  return q;
}

/// Mass flow rate from the particles directly: Q_I = Σ_I m v_x / L (periodic length L along x).
[[nodiscard]] inline MassFlowRate particle_mass_flow_rate(const ParticleSpans& particles, double L) {
  require_positive("L", L);
  particles.validate();
  MassFlowRate q;
  for (std::size_t i = 0; i < particles.size(); ++i)
    (particles.species[i] == species_small ? q.small : q.large) += particles.mass[i] * particles.vx[i] / L;
  return q;
}

}  // namespace granular::cg
