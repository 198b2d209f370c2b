#pragma once
// Material parameters of a contact (one pair of species, or a species and a wall)
// and the closed-form relations of the linear spring-dashpot model.
//
// Units: the paper's dimensionless units, length D, mass m* (sphere of diameter D
// and density rho* = 6/pi), time sqrt(D/g). Stiffness in m* g / D.
#include <cmath>
#include <numbers>

#include "granular/error.hpp"

namespace granular {

/// Parameters that define one contact law (pair of species, or species-wall).
struct MaterialPair {
    double normal_stiffness = 2.0e5;       ///< k_n [m* g / D]
    double normal_restitution = 0.972;     ///< e_n in (0, 1]
    double tangential_restitution = 0.25;  ///< e_t in (0, 1]
    double friction = 0.33;                ///< Coulomb coefficient mu >= 0
    /// k_t / k_n; a negative value (default) means "from the paper's relation"
    /// 7 k_t (pi^2 + ln^2 e_n) = 2 k_n (pi^2 + ln^2 e_t)  (Brodu, Richard & Delannay 2013).
    double tangential_stiffness_ratio = -1.0;

    void validate(std::string_view where) const {
        const std::string w(where);
        require_positive(w + ".normal_stiffness", normal_stiffness);
        require_range(w + ".normal_restitution", normal_restitution, 0.0, bound::open, 1.0, bound::closed);
        require_range(w + ".tangential_restitution", tangential_restitution, 0.0, bound::open, 1.0,
                      bound::closed);
        require_non_negative(w + ".friction", friction);
        if (tangential_stiffness_ratio >= 0.0 || !std::isfinite(tangential_stiffness_ratio))
            require_positive(w + ".tangential_stiffness_ratio", tangential_stiffness_ratio);
    }
};

/// Paper defaults (section 2): grain-grain set. mu_gg is not printed in the paper.
inline MaterialPair paper_grain_grain() { return {2.0e5, 0.972, 0.25, 0.33, -1.0}; }
/// Paper defaults (section 2): grain-wall set (glass on aluminium, Louge & Keast 2001).
inline MaterialPair paper_grain_wall() { return {2.0e5, 0.8, 0.35, 0.593, -1.0}; }

/// pi^2 + ln^2(e): recurring factor of the linear spring-dashpot relations.
inline double restitution_factor(double restitution) {
    const double l = std::log(restitution);
    return std::numbers::pi * std::numbers::pi + l * l;
}

/// k_t from 7 k_t (pi^2 + ln^2 e_n) = 2 k_n (pi^2 + ln^2 e_t): equal normal and
/// tangential half-periods for solid spheres (tangential mass 2/7 m_eff).
inline double paper_tangential_stiffness(double normal_stiffness, double normal_restitution,
                                         double tangential_restitution) {
    return 2.0 * normal_stiffness * restitution_factor(tangential_restitution) /
           (7.0 * restitution_factor(normal_restitution));
}

inline double tangential_stiffness(const MaterialPair& m) {
    return m.tangential_stiffness_ratio >= 0.0
               ? m.tangential_stiffness_ratio * m.normal_stiffness
               : paper_tangential_stiffness(m.normal_stiffness, m.normal_restitution, m.tangential_restitution);
}

/// Viscous coefficient of a linear dashpot giving restitution e for an oscillator of
/// mass `mass` and stiffness k: gamma = -2 ln(e) sqrt(mass k / (pi^2 + ln^2 e)) [m*/sqrt(D/g)].
inline double dashpot_coefficient(double stiffness, double restitution, double mass) {
    return -2.0 * std::log(restitution) * std::sqrt(mass * stiffness / restitution_factor(restitution));
}

/// Same, divided by sqrt(mass): the per-species-pair constant stored in the tables, so
/// the kernel computes gamma = coefficient * sqrt(m_eff) for each (polydisperse) pair.
inline double dashpot_per_sqrt_mass(double stiffness, double restitution) {
    return -2.0 * std::log(restitution) * std::sqrt(stiffness / restitution_factor(restitution));
}

/// Contact duration of the (unclipped) damped oscillator:
/// t_c = pi / sqrt(k/m - (gamma/2m)^2) = sqrt(m (pi^2 + ln^2 e) / k)   [sqrt(D/g)].
inline double contact_duration(double stiffness, double restitution, double mass) {
    return std::sqrt(mass * restitution_factor(restitution) / stiffness);
}

/// Effective normal restitution when the normal force is clipped at zero (no attraction):
/// the contact ends when k delta + gamma d(delta)/dt = 0, before the overlap vanishes, so the
/// grains separate slightly faster than e. Independent of mass, stiffness and impact velocity.
/// Paper sets: e_n = 0.972 -> 0.97216, e_n = 0.8 -> 0.80810.
inline double clipped_effective_restitution(double restitution) {
    if (restitution >= 1.0) return 1.0;
    // Dimensionless oscillator with omega = 1: delta = e^{-b t} sin t, b = -ln(e)/pi.
    const double b = -std::log(restitution) / std::numbers::pi;
    // In these units k/m = 1 + b^2 and gamma/m = 2b, so F = k delta + gamma delta' vanishes when
    // (1 + b^2) sin t + 2 b (cos t - b sin t) = 0  <=>  tan t = -2b / (1 - b^2), t in (pi/2, pi).
    const double t = std::numbers::pi - std::atan2(2.0 * b, 1.0 - b * b);
    // rebound velocity / impact velocity = -delta'(t) = -e^{-b t}(cos t - b sin t)
    return -std::exp(-b * t) * (std::cos(t) - b * std::sin(t));
}

} // namespace granular
