#pragma once
// granular/cg/coarse_grainer.hpp — the coarse-graining engine: particles → raw moments on a grid
// (or at arbitrary points) for a coordinates policy C, a kernel policy K and a fields policy F
// (CoarseGrainer<C, K, F>, MercuryCG's CG<Coordinates, Kernel, Fields>; F defaults to the full
// per-species set BinaryMixtureFields).
//
// The grid loop: every particle p gets its weight factor w_p and its charge q_p = F::charge(p, w_p)
// once; then F::deposit(q_p, φ, slots) adds its share at each grid point within the cutoff (a
// static call, inlined: no virtual call and no allocation inside the loop).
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
#include <cstdint>
#include <numbers>
#include <span>
#include <string>
#include <string_view>
#include <utility>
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
  std::string fields = std::string(BinaryMixtureFields::name);  ///< name of the fields policy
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

template <CoarseGrainingCoordinates C, CoarseGrainingKernel K, CoarseGrainingFields F = BinaryMixtureFields>
class CoarseGrainer {
 public:
  static constexpr int dimension = C::dimension;
  using Coordinates = C;
  using Kernel = K;
  using FieldsPolicy = F;
  using Moments = BasicRawMoments<F>;
  using Values = typename F::Values;
  using Point = std::array<double, static_cast<std::size_t>(C::dimension)>;

  /// Throws std::invalid_argument for a non-positive cutoff, grid spacing or domain extent.
  /// `fields` is the fields policy object (only needed for policies that carry data).
  CoarseGrainer(const Domain& domain, const CoarseGrainingParameters& parameters, F fields = F{})
      : domain_(domain), params_(parameters), fields_(std::move(fields)) {
    require_positive("cutoff", parameters.cutoff);
    require_positive("grid_spacing", parameters.grid_spacing);
    domain_.validate();
    grid_ = make_grid<C>(domain_, parameters.grid_spacing);
    norm_ = K::template normalisation<C::dimension>(parameters.cutoff);
    double averaged = 1.0;
    for (int a : C::averaged_axes) averaged *= domain_.axis(a).length;
    inv_averaged_length_ = 1.0 / averaged;
    build_wall_tables();
  }

  [[nodiscard]] const Grid& grid() const noexcept { return grid_; }
  [[nodiscard]] const Domain& domain() const noexcept { return domain_; }
  [[nodiscard]] const CoarseGrainingParameters& parameters() const noexcept { return params_; }
  [[nodiscard]] const F& fields_policy() const noexcept { return fields_; }
  [[nodiscard]] CoarseGrainingMetadata metadata() const {
    return {std::string(C::name), std::string(K::name), params_, domain_, std::string(F::name)};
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
    // signed distances (positive: centre inside) to the walls within c
    std::array<double, 6> dist{};
    int walls = 0;
    for (int d = 0; d < C::dimension; ++d) {
      const int a = C::resolved_axes[static_cast<std::size_t>(d)];
      const AxisExtent& ax = domain_.axis(a);
      if (ax.periodic) continue;
      const double p = position[static_cast<std::size_t>(a)];
      if (ax.wall_at_lower && p < c) dist[static_cast<std::size_t>(walls++)] = p;
      if (ax.wall_at_upper && ax.length - p < c) dist[static_cast<std::size_t>(walls++)] = ax.length - p;
    }
    if constexpr (C::dimension == 1) {
      double inside = 1.0;  // the two lost tails lie on opposite sides: they never overlap
      for (int w = 0; w < walls; ++w) inside -= lost_mass_fraction_1d<K>(dist[static_cast<std::size_t>(w)], c);
      return std::max(inside, 0.0);
    } else {
      if (walls == 1) return 1.0 - half_space_loss(dist[0] / c);
      double sum = 0.0;  // several walls (a corner): angular quadrature of the radial mass
      for (const auto& u : directions_) sum += ray_mass(position, u);
      return sum / static_cast<double>(directions_.size());
    }
  }

  /// Fraction of the d-dimensional kernel beyond one plane at signed distance δ·c from its centre
  /// (tabulated at construction from  ∫_δ^1 ρ_d(s) A_d(δ/s) ds,  ρ_d the radial mass density,
  /// A_2(x) = arccos(x)/π, A_3(x) = (1 − x)/2; linear interpolation, error < 1e-7).
  [[nodiscard]] double half_space_loss(double delta) const noexcept {
    if constexpr (C::dimension == 1) {
      return lost_mass_fraction_1d<K>(delta, 1.0);
    } else {
      if (delta < 0.0) return 1.0 - half_space_loss(-delta);
      if (delta >= 1.0) return 0.0;
      const double t = delta * static_cast<double>(loss_table_.size() - 1);
      const auto i = static_cast<std::size_t>(t);
      if (i + 1 >= loss_table_.size()) return loss_table_.back();
      const double f = t - static_cast<double>(i);
      return (1.0 - f) * loss_table_[i] + f * loss_table_[i + 1];
    }
  }

  /// Raw moments of one snapshot on the grid.  Validates the particle spans.
  [[nodiscard]] Moments moments(const ParticleSpans& particles) const {
    Moments raw;
    moments(particles, raw);
    return raw;
  }

  /// Same, into `raw` (its storage is reused: no allocation when called repeatedly).
  void moments(const ParticleSpans& particles, Moments& raw) const {
    particles.validate();
    if constexpr (ValidatesParticles<F>) fields_.validate(particles);
    raw.points = grid_.size();
    raw.reference_velocity = reference_velocity(particles);
    raw.data.assign(grid_.size() * F::slots, 0.0);
    const double c = params_.cutoff, c2 = c * c, inv_c = 1.0 / c;
    std::array<std::vector<std::size_t>, 3> idx;
    std::array<std::vector<double>, 3> d2;
    std::vector<double> phi_run;  // kernel values along one run of the fastest axis
    // visit the particles in spatial order (cells of size c in the resolved coordinates) so that
    // consecutive particles update the same grid rows while they are still in cache
    const std::vector<std::size_t> order = spatial_order(particles);
    for (const std::size_t p : order) {
      double wp = 0.0;
      if (!particle_weight(particles, p, wp)) continue;
      const std::array<double, 3> pos{particles.x[p], particles.y[p], particles.z[p]};
      bool empty = false;
      for (int d = 0; d < C::dimension; ++d) {
        const auto ud = static_cast<std::size_t>(d);
        support_1d(d, pos[static_cast<std::size_t>(C::resolved_axes[ud])], idx[ud], d2[ud]);
        if (idx[ud].empty()) empty = true;
      }
      if (empty) continue;
      const typename F::Charge q = fields_.charge(particle_ref(particles, p, raw.reference_velocity), wp);
      double* base = raw.data.data();
      const std::size_t last = static_cast<std::size_t>(C::dimension - 1);
      const auto& zi = idx[last];
      const auto& zd = d2[last];
      // deposit along the fastest axis, for the points with r² = r2_rest + zd[b] < c²
      auto deposit_run = [&](std::size_t offset, double r2_rest) {
        const double room = c2 - r2_rest;
        if (room <= 0.0) return;
        std::size_t b0 = 0, b1 = zd.size();
        while (b0 < b1 && zd[b0] >= room) ++b0;
        while (b1 > b0 && zd[b1 - 1] >= room) --b1;
        if (b0 == b1) return;
        for (std::size_t b = b0; b < b1; ++b) phi_run[b] = norm_ * K::profile(std::sqrt(r2_rest + zd[b]) * inv_c);
        const bool contiguous = zi[b1 - 1] - zi[b0] == b1 - 1 - b0;  // no periodic wrap inside the run
        for (std::size_t b = b0; b < b1; ++b) {
          F::deposit(q, phi_run[b], base + (offset + (contiguous ? zi[b0] + (b - b0) : zi[b])) * F::slots);
        }
      };
      if (phi_run.size() < zd.size()) phi_run.resize(zd.size());
      if constexpr (C::dimension == 1) {
        deposit_run(0, 0.0);
      } else if constexpr (C::dimension == 2) {
        const std::size_t n1 = grid_.count[1];
        for (std::size_t a = 0; a < idx[0].size(); ++a) deposit_run(idx[0][a] * n1, d2[0][a]);
      } else {
        const std::size_t n1 = grid_.count[1], n2 = grid_.count[2];
        for (std::size_t a = 0; a < idx[0].size(); ++a) {
          const double ra = d2[0][a];
          if (ra >= c2) continue;
          for (std::size_t b = 0; b < idx[1].size(); ++b) deposit_run((idx[0][a] * n1 + idx[1][b]) * n2, ra + d2[1][b]);
        }
      }
    }
  }

  /// Raw moments at arbitrary points (resolved coordinates, e.g. (y, z) for YZ); brute force over
  /// all particles and periodic images.  Used for exact quadratures and spot checks.
  [[nodiscard]] Moments moments_at(const ParticleSpans& particles, std::span<const Point> points) const {
    particles.validate();
    if constexpr (ValidatesParticles<F>) fields_.validate(particles);
    Moments raw(points.size(), reference_velocity(particles));
    const double c = params_.cutoff, c2 = c * c;
    for (std::size_t p = 0; p < particles.size(); ++p) {
      double wp = 0.0;
      if (!particle_weight(particles, p, wp)) continue;
      const typename F::Charge q = fields_.charge(particle_ref(particles, p, raw.reference_velocity), wp);
      const std::array<double, 3> pos{particles.x[p], particles.y[p], particles.z[p]};
      double* base = raw.data.data();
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
        double* r = base + g * F::slots;
        auto deposit = [&](double r2) {
          if (r2 >= c2) return;
          F::deposit(q, kernel(r2), r);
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

  /// The reference velocity of a snapshot: mean_velocity for policies with shift_reference, else 0.
  [[nodiscard]] static std::array<double, 3> reference_velocity(const ParticleSpans& particles) noexcept {
    if constexpr (ShiftsReferenceVelocity<F>) return mean_velocity(particles);
    else return {0, 0, 0};
  }

  /// Mass-weighted mean velocity of the particles.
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

  /// The particle's weight factor w = 1/Πℓ [× 1/M_in with renormalise_at_walls]; false if it carries no weight.
  bool particle_weight(const ParticleSpans& P, std::size_t p, double& w) const {
    w = inv_averaged_length_;
    if (params_.renormalise_at_walls) {
      const double inside = kernel_mass_inside({P.x[p], P.y[p], P.z[p]});
      if (inside <= 1e-12) return false;
      w /= inside;
    }
    return true;
  }

  /// Particle p as the fields policy sees it.
  [[nodiscard]] static ParticleRef particle_ref(const ParticleSpans& P, std::size_t p, const std::array<double, 3>& vref) noexcept {
    return {p,
            {P.x[p], P.y[p], P.z[p]},
            {P.vx[p], P.vy[p], P.vz[p]},
            {P.vx[p] - vref[0], P.vy[p] - vref[1], P.vz[p] - vref[2]},
            P.radius[p],
            P.mass[p],
            P.species[p]};
  }

  /// Particle indices sorted by the cell (size c, resolved coordinates) that contains them.
  [[nodiscard]] std::vector<std::size_t> spatial_order(const ParticleSpans& P) const {
    const std::size_t n = P.size();
    std::vector<std::uint64_t> key(n);
    const double inv = 1.0 / params_.cutoff;
    for (std::size_t i = 0; i < n; ++i) {
      const std::array<double, 3> pos{P.x[i], P.y[i], P.z[i]};
      std::uint64_t k = 0;
      for (int d = 0; d < C::dimension; ++d) {
        const double v = pos[static_cast<std::size_t>(C::resolved_axes[static_cast<std::size_t>(d)])] * inv;
        const double clamped = std::clamp(v + 1048576.0, 0.0, 2097151.0);  // 21 bits per axis
        k = (k << 21) | static_cast<std::uint64_t>(clamped);
      }
      key[i] = k;
    }
    std::vector<std::size_t> order(n);
    for (std::size_t i = 0; i < n; ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key[a] < key[b] || (key[a] == key[b] && a < b); });
    return order;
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

  void build_wall_tables() {
    if constexpr (C::dimension >= 2) {
      using std::numbers::pi;
      // directions for the corner quadrature: 2-D 1024 angles; 3-D 64 (cos θ) × 128 (φ) cells
      if constexpr (C::dimension == 2) {
        constexpr int n = 1024;
        for (int k = 0; k < n; ++k) {
          const double th = 2.0 * pi * (k + 0.5) / n;
          directions_.push_back({std::cos(th), std::sin(th), 0.0});
        }
      } else {
        constexpr int n_mu = 64, n_phi = 128;
        for (int i = 0; i < n_mu; ++i) {
          const double mu = -1.0 + 2.0 * (i + 0.5) / n_mu, st = std::sqrt(1.0 - mu * mu);
          for (int k = 0; k < n_phi; ++k) {
            const double ph = 2.0 * pi * (k + 0.5) / n_phi;
            directions_.push_back({st * std::cos(ph), st * std::sin(ph), mu});
          }
        }
      }
      // half-space loss table: ∫_δ^1 ρ(s) A(δ/s) ds with s = δ + (1 − δ) t² (smooths s = δ), 48-point GL
      constexpr int n_gl = 48;
      std::array<double, n_gl> gx{}, gw{};
      for (int i = 0; i < n_gl; ++i) {  // Gauss–Legendre on [0, 1]
        double t = std::cos(pi * (i + 0.75) / (n_gl + 0.5)), dp = 0.0;
        for (int it = 0; it < 100; ++it) {
          double p0 = 1.0, p1 = t;
          for (int k = 2; k <= n_gl; ++k) {
            const double p2 = ((2.0 * k - 1.0) * t * p1 - (k - 1.0) * p0) / k;
            p0 = p1;
            p1 = p2;
          }
          dp = n_gl * (t * p1 - p0) / (t * t - 1.0);
          const double dt = p1 / dp;
          t -= dt;
          if (std::abs(dt) < 1e-15) break;
        }
        gx[static_cast<std::size_t>(i)] = 0.5 * (t + 1.0);
        gw[static_cast<std::size_t>(i)] = 1.0 / ((1.0 - t * t) * dp * dp);
      }
      const double surface = C::dimension == 2 ? 2.0 * pi : 4.0 * pi;
      const double nc = K::template normalisation<C::dimension>(1.0);  // A_d for c = 1
      constexpr std::size_t n_table = 2049;
      loss_table_.assign(n_table, 0.0);
      for (std::size_t i = 0; i + 1 < n_table; ++i) {
        const double delta = static_cast<double>(i) / static_cast<double>(n_table - 1);
        double sum = 0.0;
        for (int k = 0; k < n_gl; ++k) {
          const double t = gx[static_cast<std::size_t>(k)];
          const double s = delta + (1.0 - delta) * t * t, ds = 2.0 * (1.0 - delta) * t;
          const double rho = nc * K::profile(s) * surface * (C::dimension == 2 ? s : s * s);
          const double x = s > 0.0 ? std::min(1.0, delta / s) : 0.0;
          const double frac = C::dimension == 2 ? std::acos(x) / pi : 0.5 * (1.0 - x);
          sum += gw[static_cast<std::size_t>(k)] * rho * frac * ds;
        }
        loss_table_[i] = sum;
      }
    }
  }

  Domain domain_;
  CoarseGrainingParameters params_;
  F fields_;
  std::vector<std::array<double, 3>> directions_;
  std::vector<double> loss_table_;
  Grid grid_;
  double norm_ = 0.0;
  double inv_averaged_length_ = 1.0;
};

}  // namespace granular::cg
