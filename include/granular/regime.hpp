#pragma once
// Flow-regime classifier for time-averaged chute cross-section fields (YZ grid), the three
// regimes of the paper's section 3 (figure 2):
//
//   dense      unidirectional flow, the densest material at the bottom, no secondary flow;
//   rolls      a pair of counter-rotating longitudinal rolls (transverse flow), no dilute base;
//   supported  a dense core "floating" over a dilute, agitated basal layer (rolls may coexist,
//              see RegimeMetrics::rolls);
//   arrested   no flow (mean V_x below a threshold); not a regime of the paper's angle range.
//
// Criterion (all thresholds in RegimeCriteria):
//  1. Central profile: c(z) averaged over the central band |y - W/2| <= band W/2 (half the width).
//  2. Base height z_b = the kernel cutoff (the first height whose value is not lowered by the
//     kernel mass lost below the floor), unless given. Core: c_core = max c(z) over z >= z_b,
//     at z_core. Basal dilution  D_b = 1 - c(z_b) / c_core.
//     A dense or rolling flow is densest at its base, D_b ~ 0; a supported flow has D_b
//     approaching 1. Supported iff D_b >= support_dilution (default 0.3).
//  3. Roll strength R = sqrt(<V_y^2 + V_z^2>) / <V_x>, mass-weighted (rho) over the section.
//     Rolls iff R >= roll_ratio (default 0.02; noise of a 200-time-unit average is ~1e-3).
//  4. regime = arrested if <V_x> < arrested_velocity, else supported if (2), else rolls if (3),
//     else dense.
// The critical angle of the supported state is where D_b crosses support_dilution, by linear
// interpolation between the two bracketing angles (critical_angle()).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "granular/cg/chute.hpp"
#include "granular/cg/time_average.hpp"
#include "granular/error.hpp"

namespace granular {

enum class Regime { arrested, dense, rolls, supported };

inline const char* to_string(Regime r) noexcept {
    switch (r) {
    case Regime::arrested: return "arrested";
    case Regime::dense: return "dense";
    case Regime::rolls: return "rolls";
    case Regime::supported: return "supported";
    }
    return "?";
}

struct RegimeCriteria {
    double band = 0.5;                 ///< central band, fraction of the width, (0, 1]
    double base_height = -1;           ///< z_b [D]; < 0: the kernel cutoff of the fields
    double support_dilution = 0.3;     ///< D_b threshold of the supported state, (0, 1)
    double roll_ratio = 0.02;          ///< R threshold of the rolls, > 0
    double arrested_velocity = 0.05;   ///< <V_x> below this: arrested [sqrt(gD)]
    void validate() const {
        require_range("regime band", band, 0.0, bound::open, 1.0, bound::closed);
        require_range("regime support_dilution", support_dilution, 0.0, bound::open, 1.0, bound::open);
        require_positive("regime roll_ratio", roll_ratio);
        require_non_negative("regime arrested_velocity", arrested_velocity);
    }
};

struct RegimeMetrics {
    Regime regime = Regime::dense;
    bool rolls = false;            ///< R >= roll_ratio (also in supported flows)
    double basal_dilution = 0;     ///< D_b
    double c_base = 0, z_base = 0; ///< c(z_b), z_b
    double c_core = 0, z_core = 0; ///< max c(z >= z_b) and its height
    double roll_strength = 0;      ///< R
    double mean_vx = 0;            ///< mass-weighted <V_x>
    double psi_min = 0, psi_max = 0;  ///< extremes of the stream function of the transverse flow
    std::vector<double> z, c_profile; ///< the central profile c(z)
};

/// Step 4 of the criterion, from the measured D_b, R and <V_x> (the thresholds of k): the
/// regime, and whether the flow has rolls. A study re-decides with it when only the
/// thresholds changed (examples/regime_map).
struct RegimeDecision {
    Regime regime = Regime::dense;
    bool rolls = false;
};
[[nodiscard]] inline RegimeDecision decide_regime(double basal_dilution, double roll_strength, double mean_vx,
                                                  const RegimeCriteria& k) {
    k.validate();
    RegimeDecision d;
    d.rolls = roll_strength >= k.roll_ratio;
    if (std::abs(mean_vx) < k.arrested_velocity) d.regime = Regime::arrested;
    else if (basal_dilution >= k.support_dilution) d.regime = Regime::supported;
    else if (d.rolls) d.regime = Regime::rolls;
    else d.regime = Regime::dense;
    return d;
}

inline RegimeMetrics classify_regime(const cg::CoarseGrainedFields& f, const RegimeCriteria& k = {}) {
    k.validate();
    const cg::Grid& g = f.grid;
    if (!(g.dimension == 2 && g.axes[0] == 1 && g.axes[1] == 2))
        throw parameter_error("classify_regime: the fields must be on a YZ grid (CoarseGrainer<YZ, ...>)");
    const std::size_t ny = g.count[0], nz = g.count[1];
    const double W = f.metadata.domain.axis(1).length;
    RegimeMetrics m;
    // 1. central profile
    m.z.resize(nz);
    m.c_profile.assign(nz, 0.0);
    std::size_t cols = 0;
    for (std::size_t j = 0; j < ny; ++j) {
        if (std::abs(g.coordinate(0, j) - 0.5 * W) > 0.5 * k.band * W + 1e-12) continue;
        ++cols;
        for (std::size_t q = 0; q < nz; ++q) m.c_profile[q] += f.mean.c(static_cast<Eigen::Index>(j * nz + q));
    }
    if (cols == 0) throw parameter_error("classify_regime: no grid column inside the central band");
    for (std::size_t q = 0; q < nz; ++q) {
        m.z[q] = g.coordinate(1, q);
        m.c_profile[q] /= static_cast<double>(cols);
    }
    // 2. basal dilution
    const double zb = k.base_height >= 0 ? k.base_height : f.metadata.parameters.cutoff;
    std::size_t qb = 0;
    while (qb + 1 < nz && m.z[qb] < zb - 1e-12) ++qb;
    m.z_base = m.z[qb];
    m.c_base = m.c_profile[qb];
    m.c_core = m.c_base;
    m.z_core = m.z_base;
    for (std::size_t q = qb; q < nz; ++q)
        if (m.c_profile[q] > m.c_core) { m.c_core = m.c_profile[q]; m.z_core = m.z[q]; }
    m.basal_dilution = m.c_core > 0 ? 1.0 - m.c_base / m.c_core : 0.0;
    // 3. roll strength and mean velocity
    double mass = 0, px = 0, tr = 0;
    for (std::size_t i = 0; i < g.size(); ++i) {
        const auto e = static_cast<Eigen::Index>(i);
        const double r = f.mean.rho(e);
        mass += r;
        px += r * f.mean.Vx(e);
        tr += r * (f.mean.Vy(e) * f.mean.Vy(e) + f.mean.Vz(e) * f.mean.Vz(e));
    }
    m.mean_vx = mass > 0 ? px / mass : 0.0;
    m.roll_strength = mass > 0 && m.mean_vx != 0 ? std::sqrt(tr / mass) / std::abs(m.mean_vx) : 0.0;
    const Eigen::ArrayXd psi = cg::stream_function(g, f.mean);
    // std::minmax_element rather than minCoeff/maxCoeff: Eigen's AVX-512 min/max packets draw
    // GCC 12's false -Wmaybe-uninitialized (its intrinsics' undefined pass-through)
    if (psi.size()) {
        const auto [lo, hi] = std::minmax_element(psi.data(), psi.data() + psi.size());
        m.psi_min = *lo;
        m.psi_max = *hi;
    } else {
        m.psi_min = m.psi_max = 0.0;
    }
    // 4. decision
    const RegimeDecision d = decide_regime(m.basal_dilution, m.roll_strength, m.mean_vx, k);
    m.regime = d.regime;
    m.rolls = d.rolls;
    return m;
}

/// Critical angle of the supported state from basal dilutions D_b(theta) at increasing angles:
/// the first crossing of `threshold`, linearly interpolated; NaN if D_b never reaches it;
/// -inf if the first angle is already supported (theta_c below the range).
inline double critical_angle(std::span<const double> angles, std::span<const double> dilution, double threshold) {
    if (angles.size() != dilution.size()) throw parameter_error("critical_angle: angles and dilutions differ in length");
    for (std::size_t i = 0; i < angles.size(); ++i) {
        if (dilution[i] < threshold) continue;
        if (i == 0) return -std::numeric_limits<double>::infinity();
        const double a = dilution[i - 1], b = dilution[i];
        return angles[i - 1] + (threshold - a) / (b - a) * (angles[i] - angles[i - 1]);
    }
    return std::numeric_limits<double>::quiet_NaN();
}

} // namespace granular
