#pragma once
// granular/cg/coordinates.hpp — the coordinates policy: which Cartesian axes are resolved on the
// grid and which are averaged over (MercuryCG's "O", "Z", "YZ", "XYZ" coordinates).
//
// Averaging over an axis of length ℓ means integrating the 3-D kernel along it over the whole
// line and dividing by ℓ.  For a kernel normalised in 3-D this yields the (3 − k)-D kernel of the
// resolved coordinates divided by the product of the k averaged lengths, so every field remains a
// 3-D density (n in L^-3, ρ in M L^-3).  The identity is exact for a periodic averaged axis (the
// chute's streamwise x); for a walled averaged axis (y in `Z`) each particle still counts fully.

#include <array>
#include <concepts>
#include <cstddef>
#include <string_view>

namespace granular::cg {

/// Cartesian axis ids: 0 = x (streamwise), 1 = y (transverse), 2 = z (normal to the floor).
enum class Axis : int { x = 0, y = 1, z = 2 };

/// The coordinates policy: a name, the number of resolved dimensions, the resolved and averaged axes.
template <class C>
concept CoarseGrainingCoordinates = requires {
  { C::name } -> std::convertible_to<std::string_view>;
  { C::dimension } -> std::convertible_to<int>;
  { C::resolved_axes[0] } -> std::convertible_to<int>;
  { C::averaged_axes.size() } -> std::convertible_to<std::size_t>;
} && (C::dimension >= 1 && C::dimension <= 3) &&
    (C::resolved_axes.size() == static_cast<std::size_t>(C::dimension)) &&
    (C::averaged_axes.size() == static_cast<std::size_t>(3 - C::dimension));

/// Nothing averaged: 3-D fields on an (x, y, z) grid, 3-D kernel.
struct XYZ {
  static constexpr std::string_view name = "XYZ";
  static constexpr int dimension = 3;
  static constexpr std::array<int, 3> resolved_axes{0, 1, 2};
  static constexpr std::array<int, 0> averaged_axes{};
};

/// Averaged over the streamwise x: fields of the chute cross-section on a (y, z) grid, 2-D kernel / L.
struct YZ {
  static constexpr std::string_view name = "YZ";
  static constexpr int dimension = 2;
  static constexpr std::array<int, 2> resolved_axes{1, 2};
  static constexpr std::array<int, 1> averaged_axes{0};
};

/// Averaged over x and y: depth profiles on a z grid, 1-D kernel / (L W).
struct Z {
  static constexpr std::string_view name = "Z";
  static constexpr int dimension = 1;
  static constexpr std::array<int, 1> resolved_axes{2};
  static constexpr std::array<int, 2> averaged_axes{0, 1};
};

static_assert(CoarseGrainingCoordinates<XYZ>);
static_assert(CoarseGrainingCoordinates<YZ>);
static_assert(CoarseGrainingCoordinates<Z>);

/// Column name of an axis in the CSV/VTK output.
[[nodiscard]] constexpr std::string_view axis_name(int axis) noexcept {
  return axis == 0 ? "x" : (axis == 1 ? "y" : "z");
}

}  // namespace granular::cg
