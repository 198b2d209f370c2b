#pragma once
// granular/cg/coarse_grainer.hpp — the coarse-graining engine: particles → raw moments on a grid
// (or at arbitrary points) for a coordinates policy C and a kernel policy K.
//
// Weight of particle p at sample point r (resolved dimension d, averaged lengths ℓ_k):
//     w_p(r) = A_d(c) f(|r − r_p|_resolved / c) / Π_k ℓ_k  [× 1/M_in,p with renormalise_at_walls]
// where |·|_resolved is the distance in the resolved coordinates including periodic images, and
// M_in,p ∈ (0, 1] is the fraction of the particle's kernel lying between the walls.
//
// Cost: O(N_particles × (2c/h)^d) for the grid; each particle visits only the grid points within c.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "granular/cg/coordinates.hpp"
#include "granular/cg/domain.hpp"
#include "granular/cg/fields.hpp"
#include "granular/cg/kernel.hpp"
#include "granular/cg/particles.hpp"
#include "granular/cg/validation.hpp"

namespace granular::cg {

/// The paper's window for chute fields: twice the mean particle diameter, c = 2 (r_L + r_S) [L].
[[nodiscard]] inline double default_cutoff(double radius_small, double radius_large) {
  require_positive("radius_small", radius_small);
  require_positive("radius_large", radius_large);
  return 2.0 * (radius_small + radius_large);
}

struct CoarseGrainingParameters {
  double cutoff = 2.25;        ///< kernel cutoff c [L] (Lucy: = MercuryCG width); paper: 2(r_L + r_S)
  double grid_spacing = 0.25;  ///< requested grid spacing h [L]
  bool renormalise_at_walls = false;  ///< divide each weight by the kernel mass inside the walls
};

/// What produced a set of fields (written into the CSV/VTK headers).
struct CoarseGrainingMetadata {
  std::string coordinates;
  std::string kernel;
  CoarseGrainingParameters parameters;
  Domain domain;
};

namespace detail {
/// Parametric interval [t0, t1] of the ray r_p + t u inside the walls along one axis.
inline void clip_ray(double pos, double u, const AxisExtent& ax, double& t0, double& t1) noexcept {
  if (ax.periodic) return;
  const double lo = ax.wall_at_lower ? 0.0 : -INFINITY;
  const double hi = ax.wall_at_upper ? ax.length : INFINITY;
  if (u == 0.0) {
    if (pos < lo || pos > hi) t1 = -1.0;
    return;
  }
  double a = (lo - pos) / u, b = (hi - pos) / u;
  if (a > b) std::swap(a, b);
  t0 = std::max(t0, a);
  t1 = std::min(t1, b);
}
}  // namespace detail

template <CoarseGrainingCoordinates C, CoarseGrainingKernel K>
class CoarseGrainer {
 public:
  static constexpr int dimension = C::dimension;
  using Coordinates = C;
  using Kernel = K;
  using Point = std::array<double, static_cast<std::size_t>(C::dimension)>;

  /// Throws std::invalid_argument for a non-positive cutoff, grid spacing or domain extent.
  CoarseGrainer(const Domain& domain, const CoarseGrainingParameters& parameters)
      : domain_(domain), params_(parameters) {
    require_positive("cutoff", parameters.cutoff);
    require_positive("grid_spacing", parameters.grid_spacing);
    domain_.validate();
    grid_ = make_grid<C>(domain_, parameters.grid_spacing);
    norm_ = K::template normalisation<C::dimension>(parameters.cutoff);
    double averaged = 1.0;
    for (int a : C::averaged_axes) averaged *= domain_.axis(a).length;
    inv_averaged_length_ = 1.0 / averaged;
  }

  [[nodiscard]] const Grid& grid() const noexcept { return grid_; }
  [[nodiscard]] const Domain& domain() const noexcept { return domain_; }
  [[nodiscard]] const CoarseGrainingParameters& parameters() const noexcept { return params_; }
  [[nodiscard]] CoarseGrainingMetadata metadata() const {
    return {std::string(C::name), std::string(K::name), params_, domain_};
  }

  /// Kernel weight [L^-d] at resolved distance² r2 (without the averaged lengths).
  [[nodiscard]] double kernel(double r2) const noexcept {
    const double c = params_.cutoff;
    return r2 < c * c ? norm_ * K::profile(std::sqrt(r2) / c) : 0.0;
  }

  /// Fraction of the kernel of a particle at `position` (x, y, z) lying between the walls of the
  /// resolved axes: exact for d = 1, angular quadrature of the radial mass F_d for d = 2, 3
  /// (accuracy ~1e-5). Equals 1 far from walls.
  [[nodiscard]] double kernel_mass_inside(const std::array<double, 3>& position) const {
    const double c = params_.cutoff;
    bool near = false;
    for (int d = 0; d < C::dimension; ++d) {
      const int a = C::resolved_axes[static_cast<std::size_t>(d)];
      const AxisExtent& ax = domain_.axis(a);
      if (ax.periodic) continue;
      const double p = position[static_cast<std::size_t>(a)];
      if ((ax.wall_at_lower && p < c) || (ax.wall_at_upper && ax.length - p < c)) near = true;
    }
    if (!near) return 1.0;
    if constexpr (C::dimension == 1) {
      const AxisExtent& ax = domain_.axis(C::resolved_axes[0]);
      const double p = position[static_cast<std::size_t>(C::resolved_axes[0])];
      double inside = 1.0;
      if (ax.wall_at_lower) inside -= lost_mass_fraction_1d<K>(p, c);
      if (ax.wall_at_upper) inside -= lost_mass_fraction_1d<K>(ax.length - p, c);
      return std::max(inside, 0.0);
    } else if constexpr (C::dimension == 2) {
      constexpr int n_angles = 1024;
      double sum = 0.0;
      for (int k = 0; k < n_angles; ++k) {
        const double th = 2.0 * std::numbers::pi * (k + 0.5) / n_angles;
        sum += ray_mass(position, {std::cos(th), std::sin(th), 0.0});
      }
      return sum / n_angles;
    } else {
      constexpr int n_mu = 64, n_phi = 128;
      double sum = 0.0;
      for (int i = 0; i < n_mu; ++i) {
        const double mu = -1.0 + 2.0 * (i + 0.5) / n_mu;
        const double st = std::sqrt(1.0 - mu * mu);
        for (int k = 0; k < n_phi; ++k) {
          const double ph = 2.0 * std::numbers::pi * (k + 0.5) / n_phi;
          sum += ray_mass(position, {st * std::cos(ph), st * std::sin(ph), mu});
        }
      }
      return sum / (n_mu * n_phi);
    }
  }

  /// Raw moments of one snapshot on the grid.  Validates the particle spans.
  [[nodiscard]] RawMoments moments(const ParticleSpans& particles) const {
    particles.validate();
    RawMoments raw(grid_.size(), mean_velocity(particles));
    const double c = params_.cutoff, c2 = c * c, inv_c = 1.0 / c;
    std::array<std::vector<std::size_t>, 3> idx;
    std::array<std::vector<double>, 3> d2;
    for (std::size_t p = 0; p < particles.size(); ++p) {
      std::array<double, moments_per_point> q{};
      if (!particle_weights(particles, p, raw.reference_velocity, q)) continue;
      const std::array<double, 3> pos{particles.x[p], particles.y[p], particles.z[p]};
      bool empty = false;
      for (int d = 0; d < C::dimension; ++d) {
        const auto ud = static_cast<std::size_t>(d);
        support_1d(d, pos[static_cast<std::size_t>(C::resolved_axes[ud])], idx[ud], d2[ud]);
        if (idx[ud].empty()) empty = true;
      }
      if (empty) continue;
      double* base = raw.species[static_cast<std::size_t>(particles.species[p])].data();
      auto deposit = [&](std::size_t g, double r2) {
        if (r2 >= c2) return;
        const double phi = norm_ * K::profile(std::sqrt(r2) * inv_c);
        double* r = base + g * moments_per_point;
        for (std::size_t k = 0; k < moments_per_point; ++k) r[k] += phi * q[k];
      };
      if constexpr (C::dimension == 1) {
        for (std::size_t a = 0; a < idx[0].size(); ++a) deposit(idx[0][a], d2[0][a]);
      } else if constexpr (C::dimension == 2) {
        const std::size_t n1 = grid_.count[1];
        for (std::size_t a = 0; a < idx[0].size(); ++a) {
          const std::size_t row = idx[0][a] * n1;
          const double ra = d2[0][a];
          if (ra >= c2) continue;
          for (std::size_t b = 0; b < idx[1].size(); ++b) deposit(row + idx[1][b], ra + d2[1][b]);
        }
      } else {
        const std::size_t n1 = grid_.count[1], n2 = grid_.count[2];
        for (std::size_t a = 0; a < idx[0].size(); ++a) {
          const double ra = d2[0][a];
          if (ra >= c2) continue;
          for (std::size_t b = 0; b < idx[1].size(); ++b) {
            const double rab = ra + d2[1][b];
            if (rab >= c2) continue;
            const std::size_t row = (idx[0][a] * n1 + idx[1][b]) * n2;
            for (std::size_t e = 0; e < idx[2].size(); ++e) deposit(row + idx[2][e], rab + d2[2][e]);
          }
        }
      }
    }
    return raw;
  }

  /// Raw moments at arbitrary points (resolved coordinates, e.g. (y, z) for YZ); brute force over
  /// all particles and periodic images.  Used for exact quadratures and spot checks.
  [[nodiscard]] RawMoments moments_at(const ParticleSpans& particles, std::span<const Point> points) const {
    particles.validate();
    RawMoments raw(points.size(), mean_velocity(particles));
    const double c = params_.cutoff, c2 = c * c;
    for (std::size_t p = 0; p < particles.size(); ++p) {
      std::array<double, moments_per_point> q{};
      if (!particle_weights(particles, p, raw.reference_velocity, q)) continue;
      const std::array<double, 3> pos{particles.x[p], particles.y[p], particles.z[p]};
      double* base = raw.species[static_cast<std::size_t>(particles.species[p])].data();
      for (std::size_t g = 0; g < points.size(); ++g) {
        // images: per resolved axis, the displacements within c
        std::array<std::vector<double>, 3> disp;
        bool empty = false;
        for (int d = 0; d < C::dimension; ++d) {
          const auto ud = static_cast<std::size_t>(d);
          const AxisExtent& ax = domain_.axis(C::resolved_axes[ud]);
          const double delta = points[g][ud] - pos[static_cast<std::size_t>(C::resolved_axes[ud])];
          if (ax.periodic) {
            const double L = ax.length;
            const double k0 = std::ceil((delta - c) / L), k1 = std::floor((delta + c) / L);
            for (double k = k0; k <= k1; k += 1.0) disp[ud].push_back(delta - k * L);
          } else if (std::abs(delta) < c) {
            disp[ud].push_back(delta);
          }
          if (disp[ud].empty()) empty = true;
        }
        if (empty) continue;
        double* r = base + g * moments_per_point;
        auto deposit = [&](double r2) {
          if (r2 >= c2) return;
          const double phi = kernel(r2);
          for (std::size_t k = 0; k < moments_per_point; ++k) r[k] += phi * q[k];
        };
        if constexpr (C::dimension == 1) {
          for (double a : disp[0]) deposit(a * a);
        } else if constexpr (C::dimension == 2) {
          for (double a : disp[0])
            for (double b : disp[1]) deposit(a * a + b * b);
        } else {
          for (double a : disp[0])
            for (double b : disp[1])
              for (double e : disp[2]) deposit(a * a + b * b + e * e);
        }
      }
    }
    return raw;
  }

  /// Mass-weighted mean velocity of the particles (the reference velocity of a snapshot).
  [[nodiscard]] static std::array<double, 3> mean_velocity(const ParticleSpans& particles) noexcept {
    double m = 0.0;
    std::array<double, 3> p{0, 0, 0};
    for (std::size_t i = 0; i < particles.size(); ++i) {
      m += particles.mass[i];
      p[0] += particles.mass[i] * particles.vx[i];
      p[1] += particles.mass[i] * particles.vy[i];
      p[2] += particles.mass[i] * particles.vz[i];
    }
    if (m > 0.0)
      for (double& v : p) v /= m;
    else
      p = {0, 0, 0};
    return p;
  }

 private:
  /// Mass [0,1] of the kernel along one ray direction u (unit vector, Cartesian) inside the walls.
  [[nodiscard]] double ray_mass(const std::array<double, 3>& pos, const std::array<double, 3>& u_resolved) const {
    double t0 = 0.0, t1 = params_.cutoff;
    for (int d = 0; d < C::dimension; ++d) {
      const int a = C::resolved_axes[static_cast<std::size_t>(d)];
      detail::clip_ray(pos[static_cast<std::size_t>(a)], u_resolved[static_cast<std::size_t>(d)], domain_.axis(a), t0, t1);
    }
    if (t1 <= t0) return 0.0;
    const double c = params_.cutoff;
    return K::template radial_cdf<C::dimension>(t1 / c) - K::template radial_cdf<C::dimension>(t0 / c);
  }

  /// Per-particle moment weights q = w·(1, V_p, m, m u, m u⊗u); false if the particle carries no weight.
  bool particle_weights(const ParticleSpans& P, std::size_t p, const std::array<double, 3>& vref,
                        std::array<double, moments_per_point>& q) const {
    double w = inv_averaged_length_;
    if (params_.renormalise_at_walls) {
      const double inside = kernel_mass_inside({P.x[p], P.y[p], P.z[p]});
      if (inside <= 1e-12) return false;
      w /= inside;
    }
    const double r = P.radius[p], m = P.mass[p];
    const double ux = P.vx[p] - vref[0], uy = P.vy[p] - vref[1], uz = P.vz[p] - vref[2];
    const double wm = w * m;
    q = {w, w * (4.0 / 3.0) * std::numbers::pi * r * r * r, wm, wm * ux, wm * uy, wm * uz,
         wm * ux * ux, wm * ux * uy, wm * ux * uz, wm * uy * uy, wm * uy * uz, wm * uz * uz};
    return true;
  }

  /// Grid indices (wrapped for periodic axes) within c of `pos` along resolved dimension d, with
  /// the squared distances (periodic images appear as unwrapped indices).
  void support_1d(int d, double pos, std::vector<std::size_t>& idx, std::vector<double>& d2) const {
    idx.clear();
    d2.clear();
    const auto ud = static_cast<std::size_t>(d);
    const double h = grid_.spacing[ud], c = params_.cutoff;
    const auto n = static_cast<long long>(grid_.count[ud]);
    if (grid_.periodic[ud]) {
      const double L = domain_.axis(grid_.axes[ud]).length;
      pos -= L * std::floor(pos / L);
    }
    long long lo = static_cast<long long>(std::ceil((pos - c) / h));
    long long hi = static_cast<long long>(std::floor((pos + c) / h));
    if (!grid_.periodic[ud]) {
      lo = std::max(lo, 0LL);
      hi = std::min(hi, n - 1);
    }
    for (long long i = lo; i <= hi; ++i) {
      const double dist = static_cast<double>(i) * h - pos;
      if (dist * dist >= c * c) continue;
      const long long w = ((i % n) + n) % n;
      idx.push_back(static_cast<std::size_t>(w));
      d2.push_back(dist * dist);
    }
  }

  Domain domain_;
  CoarseGrainingParameters params_;
  Grid grid_;
  double norm_ = 0.0;
  double inv_averaged_length_ = 1.0;
};

}  // namespace granular::cg
