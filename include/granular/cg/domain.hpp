#pragma once
// granular/cg/domain.hpp — the box the particles live in and the grid the fields are sampled on.
//
// Each axis spans [0, length].  An axis is either periodic (images are summed; grid points at
// i·length/n, i = 0..n−1) or bounded, with an optional wall at either end (grid points at
// i·length/(n−1), i = 0..n−1, so the grid spans the extent exactly).  The chute of the paper is
// Domain::chute(L, W, Zmax): x periodic of length L, y ∈ [0, W] between two side walls, z ∈ [0, Zmax]
// above the floor at z = 0 with an open top (no wall at Zmax; the grid simply stops there).
//
// Wall treatment: the part of a particle's kernel that lies beyond a wall is lost (the default, as in
// MercuryCG); CoarseGrainingParameters::renormalise_at_walls divides each particle's weight by its
// kernel mass inside the walls instead.  Open ends never renormalise.

#include <array>
#include <cmath>
#include <cstddef>
#include <string>

#include "granular/cg/coordinates.hpp"
#include "granular/cg/validation.hpp"

namespace granular::cg {

struct AxisExtent {
  double length = 1.0;         ///< extent of the axis [L]; the axis is [0, length]
  bool periodic = false;       ///< periodic images along this axis
  bool wall_at_lower = false;  ///< a wall at coordinate 0 (ignored when periodic)
  bool wall_at_upper = false;  ///< a wall at coordinate `length` (ignored when periodic)
};

struct Domain {
  std::array<AxisExtent, 3> axes{};  ///< x, y, z

  /// The paper's chute: x periodic (length L), side walls at y = 0 and y = W, floor at z = 0, open top at Zmax.
  [[nodiscard]] static Domain chute(double L, double W, double Zmax) {
    Domain d;
    d.axes[0] = {L, true, false, false};
    d.axes[1] = {W, false, true, true};
    d.axes[2] = {Zmax, false, true, false};
    d.validate();
    return d;
  }
  /// A fully periodic box.
  [[nodiscard]] static Domain periodic_box(double Lx, double Ly, double Lz) {
    Domain d;
    d.axes[0] = {Lx, true, false, false};
    d.axes[1] = {Ly, true, false, false};
    d.axes[2] = {Lz, true, false, false};
    d.validate();
    return d;
  }
  void validate() const {
    static constexpr std::array<const char*, 3> names{"domain length along x", "domain length along y",
                                                      "domain length along z"};
    for (int a = 0; a < 3; ++a) require_positive(names[static_cast<std::size_t>(a)], axes[static_cast<std::size_t>(a)].length);
  }
  [[nodiscard]] const AxisExtent& axis(int a) const noexcept { return axes[static_cast<std::size_t>(a)]; }
};

/// Regular grid over the resolved axes; the flat index runs with the last resolved axis fastest
/// (z fastest for YZ, i.e. index = iy * nz + iz).
struct Grid {
  int dimension = 0;
  std::array<int, 3> axes{};           ///< Cartesian axis id of resolved dimension d
  std::array<std::size_t, 3> count{1, 1, 1};
  std::array<double, 3> spacing{1, 1, 1};  ///< actual spacing [L] (may differ slightly from the request)
  std::array<bool, 3> periodic{};

  [[nodiscard]] std::size_t size() const noexcept { return count[0] * count[1] * count[2]; }
  /// Coordinate [L] of point i along resolved dimension d.
  [[nodiscard]] double coordinate(int d, std::size_t i) const noexcept {
    return static_cast<double>(i) * spacing[static_cast<std::size_t>(d)];
  }
  /// Stride of resolved dimension d in the flat index.
  [[nodiscard]] std::size_t stride(int d) const noexcept {
    std::size_t s = 1;
    for (int e = dimension - 1; e > d; --e) s *= count[static_cast<std::size_t>(e)];
    return s;
  }
  /// Multi-index of flat index g.
  [[nodiscard]] std::array<std::size_t, 3> unflatten(std::size_t g) const noexcept {
    std::array<std::size_t, 3> idx{};
    for (int d = dimension - 1; d >= 0; --d) {
      const auto n = count[static_cast<std::size_t>(d)];
      idx[static_cast<std::size_t>(d)] = g % n;
      g /= n;
    }
    return idx;
  }
};

/// Largest grid the module agrees to allocate (guards against a mistyped grid spacing).
inline constexpr double max_grid_points = 2.0e8;

/// Build the grid of coordinates C over `domain` with the requested spacing h [L].
template <CoarseGrainingCoordinates C>
[[nodiscard]] Grid make_grid(const Domain& domain, double grid_spacing) {
  require_positive("grid_spacing", grid_spacing);
  domain.validate();
  Grid g;
  g.dimension = C::dimension;
  double total = 1.0;
  for (int d = 0; d < C::dimension; ++d) {
    const auto ud = static_cast<std::size_t>(d);
    const int a = C::resolved_axes[ud];
    const AxisExtent& ax = domain.axis(a);
    g.axes[ud] = a;
    g.periodic[ud] = ax.periodic;
    const double intervals = std::round(ax.length / grid_spacing);
    total *= intervals + 1.0;
    if (total > max_grid_points)
      throw_invalid_argument("grid_spacing", grid_spacing,
                             "a spacing giving at most 2e8 grid points for this domain");
    if (ax.periodic) {
      const auto n = static_cast<std::size_t>(std::max(1.0, intervals));
      g.count[ud] = n;
      g.spacing[ud] = ax.length / static_cast<double>(n);
    } else {
      const auto n = static_cast<std::size_t>(std::max(1.0, intervals)) + 1;
      g.count[ud] = n;
      g.spacing[ud] = ax.length / static_cast<double>(n - 1);
    }
  }
  return g;
}

}  // namespace granular::cg
