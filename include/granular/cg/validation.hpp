#pragma once
// granular/cg/validation.hpp — argument checking for the coarse-graining module.
//
// Every user parameter is checked on entry; a violation throws std::invalid_argument whose
// message names the parameter, the value that was given and the allowed range, e.g.
//   "granular::cg: cutoff = -1 is invalid; allowed: finite, > 0"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace granular::cg {

/// Throw std::invalid_argument naming `parameter`, the `value` given and the `allowed` range.
template <class Value>
[[noreturn]] inline void throw_invalid_argument(std::string_view parameter, const Value& value,
                                                std::string_view allowed) {
  std::ostringstream os;
  os.precision(12);
  os << "granular::cg: " << parameter << " = " << value << " is invalid; allowed: " << allowed;
  throw std::invalid_argument(os.str());
}

/// Require a finite, strictly positive value.
inline void require_positive(std::string_view parameter, double value) {
  if (!(std::isfinite(value) && value > 0.0)) throw_invalid_argument(parameter, value, "finite, > 0");
}

/// Require a finite, non-negative value.
inline void require_non_negative(std::string_view parameter, double value) {
  if (!(std::isfinite(value) && value >= 0.0)) throw_invalid_argument(parameter, value, "finite, >= 0");
}

/// Require a finite value.
inline void require_finite(std::string_view parameter, double value) {
  if (!std::isfinite(value)) throw_invalid_argument(parameter, value, "finite");
}

}  // namespace granular::cg
