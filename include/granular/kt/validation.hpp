// granular/kt/validation.hpp -- argument checks shared by the kinetic-theory functions.
//
// Every check throws std::invalid_argument whose message names the function, the
// parameter, the value given and the allowed range, e.g.
//   "granular::kinetic_theory::radial_distribution: c = 0.75 is outside the allowed
//    range (0, c_M) = (0, 0.697156)"
// Standard library only.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace granular::kinetic_theory::detail {

inline std::string format_number(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

[[noreturn]] inline void throw_out_of_range(std::string_view where, std::string_view name,
                                            double value, std::string_view range) {
  std::string msg = "granular::kinetic_theory::";
  msg += where;
  msg += ": ";
  msg += name;
  msg += " = ";
  msg += format_number(value);
  msg += " is outside the allowed range ";
  msg += range;
  throw std::invalid_argument(msg);
}

[[noreturn]] inline void throw_invalid(std::string_view where, std::string_view what) {
  std::string msg = "granular::kinetic_theory::";
  msg += where;
  msg += ": ";
  msg += what;
  throw std::invalid_argument(msg);
}

/// v must lie in the open interval (lo, hi); NaN fails.
inline void require_open(std::string_view where, std::string_view name, double v, double lo,
                         double hi, std::string_view range_text = {}) {
  if (!(v > lo && v < hi)) {
    std::string range;
    if (range_text.empty()) {
      // built by appending: GCC 12 warns falsely (-Wrestrict) on "(" + std::string
      range.append(1, '(').append(format_number(lo)).append(", ").append(format_number(hi)).append(1, ')');
    } else {
      range.assign(range_text);
    }
    throw_out_of_range(where, name, v, range);
  }
}

/// v must lie in the closed interval [lo, hi]; NaN fails.
inline void require_closed(std::string_view where, std::string_view name, double v, double lo,
                           double hi) {
  if (!(v >= lo && v <= hi)) {
    std::string range;
    range.append(1, '[').append(format_number(lo)).append(", ").append(format_number(hi)).append(1, ']');
    throw_out_of_range(where, name, v, range);
  }
}

/// v > 0 and finite.
inline void require_positive(std::string_view where, std::string_view name, double v) {
  if (!(v > 0.0 && std::isfinite(v))) throw_out_of_range(where, name, v, "(0, inf)");
}

/// v >= 0 and finite.
inline void require_non_negative(std::string_view where, std::string_view name, double v) {
  if (!(v >= 0.0 && std::isfinite(v))) throw_out_of_range(where, name, v, "[0, inf)");
}

/// v finite.
inline void require_finite(std::string_view where, std::string_view name, double v) {
  if (!std::isfinite(v)) throw_out_of_range(where, name, v, "(-inf, inf) (finite)");
}

/// Two array sizes must agree.
inline void require_same_size(std::string_view where, std::string_view name, std::size_t given,
                              std::size_t expected) {
  if (given != expected) {
    throw_invalid(where, std::string(name) + " has " + std::to_string(given) +
                             " elements but " + std::to_string(expected) +
                             " are required (mismatched array sizes)");
  }
}

}  // namespace granular::kinetic_theory::detail
