#pragma once
// Reductions of Eigen arrays for the tests, as plain loops over the coefficients.
//
// Why not Eigen's own (.mean(), .maxCoeff()): in builds with -march=native on AVX-512 machines,
// Eigen 3.4's reduction packets (redux_impl) draw GCC 12's false -Wmaybe-uninitialized from
// its intrinsics headers (16 lines in the sanitize build of test_coarse_graining and
// test_kinetic_theory, docs/performance.md). And Eigen leaves maxCoeff's result undefined
// when a coefficient is NaN; here a NaN is the result, so a tolerance check on it fails.
#include <Eigen/Core>

#include <cmath>
#include <limits>

namespace granular::testing {

/// Largest a_i (-inf for an empty array); NaN if any coefficient is NaN.
template <class Derived>
double max_of(const Eigen::DenseBase<Derived>& a) {
    const auto e = a.derived().eval();
    double m = -std::numeric_limits<double>::infinity();
    for (Eigen::Index j = 0; j < e.cols(); ++j)
        for (Eigen::Index i = 0; i < e.rows(); ++i) {
            const auto v = static_cast<double>(e(i, j));
            if (std::isnan(v)) return v;
            if (v > m) m = v;
        }
    return m;
}

/// Largest |a_i| (0 for an empty array); NaN if any coefficient is NaN.
template <class Derived>
double max_abs(const Eigen::DenseBase<Derived>& a) {
    return a.size() == 0 ? 0.0 : max_of(a.derived().array().abs());
}

/// Arithmetic mean of the coefficients, summed in storage order (NaN for an empty array).
template <class Derived>
double mean_of(const Eigen::DenseBase<Derived>& a) {
    const auto e = a.derived().eval();
    double s = 0.0;
    for (Eigen::Index j = 0; j < e.cols(); ++j)
        for (Eigen::Index i = 0; i < e.rows(); ++i) s += static_cast<double>(e(i, j));
    return e.size() > 0 ? s / static_cast<double>(e.size()) : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace granular::testing
