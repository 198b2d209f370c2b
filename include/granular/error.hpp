#pragma once
// Exceptions and parameter validation helpers.
//
// Every user-facing parameter is checked with one of the require_* helpers; the
// message always names the parameter, the value given and the allowed range, e.g.
//   "normal_restitution = 1.2 is outside the allowed range (0, 1]".
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>

#include <fmt/format.h>

namespace granular {

/// A user-supplied parameter is out of its allowed range.
class parameter_error : public std::invalid_argument {
public:
    using std::invalid_argument::invalid_argument;
};

/// The simulation went wrong at run time (NaN, escape through a wall, ...).
class simulation_error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// A file could not be read: the message names the file and the line.
class file_error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

enum class bound { open, closed };

/// Check lo (<|<=) value (<|<=) hi; infinite bounds print as "inf".
inline void require_range(std::string_view name, double value, double lo, bound lo_kind, double hi,
                          bound hi_kind) {
    const bool ok_lo = lo_kind == bound::closed ? value >= lo : value > lo;
    const bool ok_hi = hi_kind == bound::closed ? value <= hi : value < hi;
    if (std::isfinite(value) && ok_lo && ok_hi) return;
    auto fmt_bound = [](double b) {
        return std::isinf(b) ? std::string(b > 0 ? "inf" : "-inf") : fmt::format("{:g}", b);
    };
    throw parameter_error(fmt::format("{} = {:g} is outside the allowed range {}{}, {}{}", name, value,
                                      lo_kind == bound::closed ? "[" : "(", fmt_bound(lo), fmt_bound(hi),
                                      hi_kind == bound::closed ? "]" : ")"));
}

/// value > 0 and finite.
inline void require_positive(std::string_view name, double value) {
    require_range(name, value, 0.0, bound::open, std::numeric_limits<double>::infinity(), bound::open);
}

/// value >= 0 and finite.
inline void require_non_negative(std::string_view name, double value) {
    require_range(name, value, 0.0, bound::closed, std::numeric_limits<double>::infinity(), bound::open);
}

/// value finite (any sign).
inline void require_finite(std::string_view name, double value) {
    require_range(name, value, -std::numeric_limits<double>::infinity(), bound::open,
                  std::numeric_limits<double>::infinity(), bound::open);
}

} // namespace granular
