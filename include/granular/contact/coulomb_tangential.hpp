#pragma once
// Tangential force laws.
//
// CoulombSpringDashpot: linear tangential spring-dashpot with Coulomb bound (Cundall & Strack 1979,
// as in LAMMPS gran/hooke/history and the paper):
//   xi  <- xi rotated into the current tangent plane, length kept;  xi += v_t dt
//   F_t  = -k_t xi - gamma_t v_t,   gamma_t = -2 ln(e_t) sqrt(m_t k_t / (pi^2 + ln^2 e_t)),
//   m_t  = (2/7) m_eff (solid spheres),
//   |F_t| <= mu |F_n|: when exceeded F_t is scaled to mu |F_n| and xi = -(F_t + gamma_t v_t)/k_t.
//   (|F_n|: an unclipped normal force may be attractive at the end of a contact.)
// ProjectedCoulombSpringDashpot: the same law in the exact form of LAMMPS gran/hooke/history and
// fix wall/gran hooke/history (src/GRANULAR, 2021-2023 releases), for comparisons with LAMMPS:
//   xi += v_t dt, then xi -= (xi.n) n (projected, length not kept); F_t and the Coulomb bound as
//   above; a zero spring over the bound (a new contact in a setup evaluation, dt = 0) gives F_t = 0.
// Frictionless: F_t = 0, no history.
#include <cmath>

#include "granular/material.hpp"
#include "granular/vec3.hpp"

namespace granular {

struct CoulombSpringDashpot {
    struct parameters {
        double stiffness;              ///< k_t [m* g / D]
        double damping_per_sqrt_mass;  ///< gamma_t / sqrt(m_eff), includes the 2/7 mass factor
        double friction;               ///< mu
    };
    static constexpr bool has_history = true;

    static parameters make(const MaterialPair& m) {
        const double kt = tangential_stiffness(m);
        return {kt, dashpot_per_sqrt_mass(kt, m.tangential_restitution) * std::sqrt(2.0 / 7.0), m.friction};
    }

    /// Tangential force on i. `spring` is the contact's history xi [D], updated in place.
    [[gnu::always_inline]] static inline Vec3 force(const parameters& p, const Vec3& n, const Vec3& v_t,
                                                    double normal_force, double sqrt_effective_mass,
                                                    Vec3& spring, double dt) noexcept {
        // keep xi in the tangent plane as the contact rotates, preserving its length
        const double len2_old = norm2(spring);
        Vec3 xi = spring - dot(spring, n) * n;
        const double len2_new = norm2(xi);
        if (len2_new > 0.0) xi *= std::sqrt(len2_old / len2_new);
        xi += dt * v_t;
        const double gamma = p.damping_per_sqrt_mass * sqrt_effective_mass;
        Vec3 f = -p.stiffness * xi - gamma * v_t;
        const double f2 = norm2(f);
        const double fmax = p.friction * std::abs(normal_force);
        if (f2 > fmax * fmax) {
            // gross sliding: scale to the Coulomb cone and make the spring consistent
            f *= fmax / std::sqrt(f2);  // f2 > fmax^2 >= 0, so f2 > 0
            xi = (-1.0 / p.stiffness) * (f + gamma * v_t);
        }
        spring = xi;
        return f;
    }
};

struct ProjectedCoulombSpringDashpot {
    using parameters = CoulombSpringDashpot::parameters;
    static constexpr bool has_history = true;

    static parameters make(const MaterialPair& m) { return CoulombSpringDashpot::make(m); }

    /// Tangential force on i, LAMMPS's order of operations; `spring` is xi [D], updated in place.
    [[gnu::always_inline]] static inline Vec3 force(const parameters& p, const Vec3& n, const Vec3& v_t,
                                                    double normal_force, double sqrt_effective_mass,
                                                    Vec3& spring, double dt) noexcept {
        Vec3 xi = spring + dt * v_t;
        const bool zero_spring = xi == Vec3{};
        xi -= dot(xi, n) * n;
        const double gamma = p.damping_per_sqrt_mass * sqrt_effective_mass;
        Vec3 f = -p.stiffness * xi - gamma * v_t;
        const double f2 = norm2(f);
        const double fmax = p.friction * std::abs(normal_force);
        if (f2 > fmax * fmax) {
            if (zero_spring) {
                f = Vec3{};
            } else {
                const double scale = fmax / std::sqrt(f2);
                const Vec3 damping_part = (gamma / p.stiffness) * v_t;
                xi = scale * (xi + damping_part) - damping_part;
                f *= scale;
            }
        }
        spring = xi;
        return f;
    }
};

struct Frictionless {
    struct parameters {};
    static constexpr bool has_history = false;
    static parameters make(const MaterialPair&) { return {}; }
    [[gnu::always_inline]] static inline Vec3 force(const parameters&, const Vec3&, const Vec3&, double, double,
                                                    Vec3&, double) noexcept {
        return {};
    }
};

} // namespace granular
