#pragma once
// Linear spring-dashpot normal force (Cundall & Strack 1979; the paper's model):
//   F_n = k_n delta - gamma_n v_n,  gamma_n = -2 ln(e_n) sqrt(m_eff k_n / (pi^2 + ln^2 e_n)),
// with v_n = (v_i - v_j).n (< 0 when approaching). Optionally clipped at zero so the
// contact never attracts (effective restitution: clipped_effective_restitution()).
#include <algorithm>

#include "granular/material.hpp"

namespace granular {

enum class normal_clipping { non_negative, none };

template <normal_clipping Clip = normal_clipping::non_negative>
struct LinearNormal {
    struct parameters {
        double stiffness;          ///< k_n [m* g / D]
        double damping_per_sqrt_mass; ///< gamma_n / sqrt(m_eff)
    };
    static constexpr bool clipped = Clip == normal_clipping::non_negative;

    static parameters make(const MaterialPair& m) {
        return {m.normal_stiffness, dashpot_per_sqrt_mass(m.normal_stiffness, m.normal_restitution)};
    }

    /// Magnitude of the normal force along n (positive = repulsive).
    [[gnu::always_inline]] static inline double magnitude(const parameters& p, double overlap,
                                                          double normal_velocity,
                                                          double sqrt_effective_mass) noexcept {
        const double f = p.stiffness * overlap - p.damping_per_sqrt_mass * sqrt_effective_mass * normal_velocity;
        if constexpr (clipped) return std::max(f, 0.0);
        else return f;
    }
};

} // namespace granular
