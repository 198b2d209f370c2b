#pragma once
// granular/cg/kernel.hpp — the kernel (weighting function) policy of the coarse graining.
//
// A kernel is a radial function φ(r) of compact support r < c (c = cutoff), normalised to unit
// integral in the resolved dimension d = 1, 2, 3:  ∫ φ(|r|) d^d r = 1.  It is written as
//     φ_d(r) = A_d(c) f(r / c),
// with the dimensionless shape f(s) (s = r/c ∈ [0, 1)) and the normalisation A_d(c) [L^-d].
// The radial cumulative mass F_d(s) = ∫_{|r| < s c} φ_d is used for the wall treatment.
//
// Kernels provided:
//   Lucy       f(s) = (1 + 3s)(1 − s)^3      (Lucy 1977; used for DEM fields by Weinhart et al. 2012)
//              A_3 = 105/(16π c³),  A_2 = 5/(π c²),  A_1 = 5/(4c).
//              MercuryCG's "width" w of the Lucy function equals its cutoff: c = w.
//   Gaussian   f(s) = exp(−s²c²/(2w²)) with width w = c/3 (MercuryCG's default cutoff = 3 w),
//              truncated at c and renormalised over the truncated support.
//   Heaviside  f(s) = 1 (uniform weight over the d-ball of radius c).

#include <cmath>
#include <concepts>
#include <numbers>
#include <string_view>

namespace granular::cg {

/// The kernel policy: a shape f(s), the normalisation A_d(c) and the radial mass F_d(s), d = 1,2,3.
template <class K>
concept CoarseGrainingKernel = requires(double s, double c) {
  { K::name } -> std::convertible_to<std::string_view>;
  { K::profile(s) } -> std::same_as<double>;
  { K::template normalisation<1>(c) } -> std::same_as<double>;
  { K::template normalisation<2>(c) } -> std::same_as<double>;
  { K::template normalisation<3>(c) } -> std::same_as<double>;
  { K::template radial_cdf<1>(s) } -> std::same_as<double>;
  { K::template radial_cdf<2>(s) } -> std::same_as<double>;
  { K::template radial_cdf<3>(s) } -> std::same_as<double>;
};

// ---------------------------------------------------------------- Lucy (Weinhart et al. 2012)

/// Lucy shape f(s) = (1 + 3s)(1 − s)^3 for 0 <= s < 1, 0 otherwise (dimensionless).
[[nodiscard]] inline double lucy_profile(double s) noexcept {
  if (s >= 1.0) return 0.0;
  const double t = 1.0 - s;
  return (1.0 + 3.0 * s) * t * t * t;
}

/// Lucy normalisation A_d(c) [L^-d]: 3-D 105/(16π c³), 2-D 5/(π c²), 1-D 5/(4c).
[[nodiscard]] inline double lucy_normalisation(int dimension, double cutoff) noexcept {
  using std::numbers::pi;
  switch (dimension) {
    case 1: return 5.0 / (4.0 * cutoff);
    case 2: return 5.0 / (pi * cutoff * cutoff);
    default: return 105.0 / (16.0 * pi * cutoff * cutoff * cutoff);
  }
}

/// 3-D Lucy kernel φ₃(r) = 105/(16π c³) (1 + 3r/c)(1 − r/c)^3 [L^-3].
[[nodiscard]] inline double lucy_kernel_3d(double r, double cutoff) noexcept {
  return lucy_normalisation(3, cutoff) * lucy_profile(r / cutoff);
}
/// 2-D Lucy kernel φ₂(r) = 5/(π c²) (1 + 3r/c)(1 − r/c)^3 [L^-2] (3-D kernel integrated along one axis).
[[nodiscard]] inline double lucy_kernel_2d(double r, double cutoff) noexcept {
  return lucy_normalisation(2, cutoff) * lucy_profile(r / cutoff);
}
/// 1-D Lucy kernel φ₁(r) = 5/(4c) (1 + 3|r|/c)(1 − |r|/c)^3 [L^-1].
[[nodiscard]] inline double lucy_kernel_1d(double r, double cutoff) noexcept {
  return lucy_normalisation(1, cutoff) * lucy_profile(std::abs(r) / cutoff);
}

/// Fraction of the d-dimensional Lucy mass within radius s·c (closed-form polynomials):
///   1-D 2.5 (s − 2s³ + 2s⁴ − 0.6s⁵), 2-D 10 (s²/2 − 1.5s⁴ + 1.6s⁵ − 0.5s⁶),
///   3-D 26.25 (s³/3 − 1.2s⁵ + 4s⁶/3 − 3s⁷/7).
[[nodiscard]] inline double lucy_radial_cdf(int dimension, double s) noexcept {
  if (s <= 0.0) return 0.0;
  if (s >= 1.0) return 1.0;
  const double s2 = s * s;
  switch (dimension) {
    case 1: return 2.5 * s * (1.0 + s2 * (-2.0 + s * (2.0 - 0.6 * s)));
    case 2: return 10.0 * s2 * (0.5 + s2 * (-1.5 + s * (1.6 - 0.5 * s)));
    default: return 26.25 * s2 * s * (1.0 / 3.0 + s2 * (-1.2 + s * (4.0 / 3.0 - 3.0 / 7.0 * s)));
  }
}

struct Lucy {
  static constexpr std::string_view name = "Lucy";
  static double profile(double s) noexcept { return lucy_profile(s); }
  template <int D> static double normalisation(double cutoff) noexcept { return lucy_normalisation(D, cutoff); }
  template <int D> static double radial_cdf(double s) noexcept { return lucy_radial_cdf(D, s); }
};

// ---------------------------------------------------------------- truncated Gaussian

/// Gaussian of width w = c/3 truncated at the cutoff c: f(s) = exp(−9 s²/2).
struct Gaussian {
  static constexpr std::string_view name = "Gaussian";
  static constexpr double widths_per_cutoff = 3.0;  // c = 3 w
  static double profile(double s) noexcept { return s < 1.0 ? std::exp(-4.5 * s * s) : 0.0; }
  /// Truncated normalisation: 1 / ∫_{|r|<c} exp(−r²/(2w²)) d^d r, w = c/3.
  template <int D> static double normalisation(double cutoff) noexcept {
    using std::numbers::pi;
    const double w = cutoff / widths_per_cutoff;
    const double e = std::erf(widths_per_cutoff / std::numbers::sqrt2);
    if constexpr (D == 1) return 1.0 / (std::sqrt(2.0 * pi) * w * e);
    else if constexpr (D == 2) return 1.0 / (2.0 * pi * w * w * (1.0 - std::exp(-4.5)));
    else return 1.0 / (4.0 * pi * w * w * w * (std::sqrt(pi / 2.0) * e - 3.0 * std::exp(-4.5)));
  }
  template <int D> static double radial_cdf(double s) noexcept {
    using std::numbers::pi;
    if (s <= 0.0) return 0.0;
    if (s >= 1.0) return 1.0;
    const double a = widths_per_cutoff / std::numbers::sqrt2;
    if constexpr (D == 1) return std::erf(a * s) / std::erf(a);
    else if constexpr (D == 2) return (1.0 - std::exp(-4.5 * s * s)) / (1.0 - std::exp(-4.5));
    else {
      const double g = [](double x) { return std::sqrt(pi / 2.0) * std::erf(3.0 * x / std::numbers::sqrt2) - 3.0 * x * std::exp(-4.5 * x * x); }(s);
      return g / (std::sqrt(pi / 2.0) * std::erf(a) - 3.0 * std::exp(-4.5));
    }
  }
};

// ---------------------------------------------------------------- Heaviside

/// Uniform weight over the ball of radius c: A_1 = 1/(2c), A_2 = 1/(π c²), A_3 = 3/(4π c³).
struct Heaviside {
  static constexpr std::string_view name = "Heaviside";
  static double profile(double s) noexcept { return s < 1.0 ? 1.0 : 0.0; }
  template <int D> static double normalisation(double cutoff) noexcept {
    using std::numbers::pi;
    if constexpr (D == 1) return 1.0 / (2.0 * cutoff);
    else if constexpr (D == 2) return 1.0 / (pi * cutoff * cutoff);
    else return 3.0 / (4.0 * pi * cutoff * cutoff * cutoff);
  }
  template <int D> static double radial_cdf(double s) noexcept {
    if (s <= 0.0) return 0.0;
    if (s >= 1.0) return 1.0;
    return D == 1 ? s : (D == 2 ? s * s : s * s * s);
  }
};

static_assert(CoarseGrainingKernel<Lucy>);
static_assert(CoarseGrainingKernel<Gaussian>);
static_assert(CoarseGrainingKernel<Heaviside>);

/// 1-D wall loss: fraction of a 1-D kernel's mass beyond a plane at signed distance d from the
/// particle centre (d > 0: centre inside the domain).  For Lucy, d = 0.25c → 0.217529, d = 0.5c →
/// 0.0546875; 0 for d >= c.
template <CoarseGrainingKernel K>
[[nodiscard]] double lost_mass_fraction_1d(double distance, double cutoff) noexcept {
  if (distance >= 0.0) return 0.5 * (1.0 - K::template radial_cdf<1>(distance / cutoff));
  return 0.5 * (1.0 + K::template radial_cdf<1>(-distance / cutoff));
}

}  // namespace granular::cg
