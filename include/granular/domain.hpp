#pragma once
// The simulation box as the neighbour search sees it: per-axis periodicity.
#include <array>
#include <concepts>
#include <cmath>

#include "granular/vec3.hpp"

namespace granular {

struct Domain {
    std::array<double, 3> lower{0, 0, 0};
    std::array<double, 3> upper{1, 1, 1};
    std::array<bool, 3> periodic{false, false, false};

    [[nodiscard]] double length(int axis) const noexcept { return upper[axis] - lower[axis]; }

    /// 1/L on periodic axes, 0 elsewhere: minimum image becomes branch-free,
    /// d -= L * round(d / L), which is a no-op where inv_length = 0.
    [[nodiscard]] std::array<double, 3> inverse_periods() const noexcept {
        std::array<double, 3> r{};
        for (int a = 0; a < 3; ++a) r[a] = periodic[a] ? 1.0 / length(a) : 0.0;
        return r;
    }
    [[nodiscard]] std::array<double, 3> periods() const noexcept {
        std::array<double, 3> r{};
        for (int a = 0; a < 3; ++a) r[a] = periodic[a] ? length(a) : 0.0;
        return r;
    }
};

/// Minimum-image separation along one axis: L = period (0 if not periodic), inv = 1/L (or 0).
[[gnu::always_inline]] inline double minimum_image(double d, double period, double inv_period) noexcept {
    return d - period * std::nearbyint(d * inv_period);
}

/// Minimum image for coordinates already wrapped into one period (|d| < L): one compare and
/// add per direction instead of a rounding. Identical to minimum_image() for such d. A no-op
/// when the axis is not periodic (compile-time), which is how the hot pair loop uses it.
/// Any floating-point type: the cell list's candidate test uses it in single precision.
template <bool Periodic, std::floating_point T>
[[gnu::always_inline]] inline T wrapped_difference(T d, T period, T half_period) noexcept {
    if constexpr (Periodic) {
        d -= d > half_period ? period : T{0};
        d += d < -half_period ? period : T{0};
    }
    return d;
}

} // namespace granular
