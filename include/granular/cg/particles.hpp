#pragma once
// granular/cg/particles.hpp — the particle data the coarse graining reads: plain spans, so any
// code's arrays (or a dump read from disk) can be used without copying.
//
// Species ids: 0 = small (S), 1 = large (L).  A set containing a single species is valid; the
// fields of the absent species are then zero.  Units are those of the input: length L, mass M,
// time T (the paper uses D, m* and sqrt(D/g)).

#include <cmath>
#include <cstddef>
#include <span>
#include <string>

#include "granular/cg/validation.hpp"

namespace granular::cg {

/// Species id of a small grain.
inline constexpr int species_small = 0;
/// Species id of a large grain.
inline constexpr int species_large = 1;

struct ParticleSpans {
  std::span<const double> x, y, z;     ///< centre positions [L]
  std::span<const double> vx, vy, vz;  ///< velocities [L T^-1]
  std::span<const double> radius;      ///< radii [L], >= 0 (volume 4π r³/3 enters c)
  std::span<const double> mass;        ///< masses [M], >= 0
  std::span<const int> species;        ///< 0 = small, 1 = large

  [[nodiscard]] std::size_t size() const noexcept { return x.size(); }

  /// Throws std::invalid_argument on mismatched lengths, non-finite data, negative radius or mass,
  /// or a species id other than 0/1.
  void validate() const {
    const std::size_t n = x.size();
    auto check_size = [n](const char* name, std::size_t m) {
      if (m != n)
        throw_invalid_argument(std::string(name) + ".size()", m, "equal to x.size() = " + std::to_string(n));
    };
    check_size("y", y.size());
    check_size("z", z.size());
    check_size("vx", vx.size());
    check_size("vy", vy.size());
    check_size("vz", vz.size());
    check_size("radius", radius.size());
    check_size("mass", mass.size());
    check_size("species", species.size());
    auto element = [](const char* name, std::size_t i) { return std::string(name) + "[" + std::to_string(i) + "]"; };
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(x[i])) throw_invalid_argument(element("x", i), x[i], "finite");
      if (!std::isfinite(y[i])) throw_invalid_argument(element("y", i), y[i], "finite");
      if (!std::isfinite(z[i])) throw_invalid_argument(element("z", i), z[i], "finite");
      if (!std::isfinite(vx[i])) throw_invalid_argument(element("vx", i), vx[i], "finite");
      if (!std::isfinite(vy[i])) throw_invalid_argument(element("vy", i), vy[i], "finite");
      if (!std::isfinite(vz[i])) throw_invalid_argument(element("vz", i), vz[i], "finite");
      if (!(std::isfinite(radius[i]) && radius[i] >= 0.0))
        throw_invalid_argument(element("radius", i), radius[i], "finite, >= 0");
      if (!(std::isfinite(mass[i]) && mass[i] >= 0.0))
        throw_invalid_argument(element("mass", i), mass[i], "finite, >= 0");
      if (species[i] != species_small && species[i] != species_large)
        throw_invalid_argument(element("species", i), species[i], "0 (small) or 1 (large)");
    }
  }
};

}  // namespace granular::cg
