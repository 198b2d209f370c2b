#pragma once
// Time integrators as steppers with a two-call concept (Boost.Odeint-like): the simulator calls
//   begin_step(p, dt)  -> positions advanced to t + dt
//   (forces and torques recomputed at t + dt)
//   end_step(p, dt)    -> velocities completed
// Forces are computed once per step; velocity-dependent forces (dashpots, friction) are
// evaluated with the velocities available after begin_step (for velocity Verlet, the
// half-step velocities v(t + dt/2), as in LAMMPS fix nve/sphere).
#include <concepts>

#include "granular/particles.hpp"

namespace granular {

template <class I>
concept Integrator = requires(I& i, ParticleData& p, double dt) {
    i.begin_step(p, dt);
    i.end_step(p, dt);
    { I::order } -> std::convertible_to<int>;
};

namespace detail {
inline void kick(ParticleData& p, double h) noexcept {
    const std::size_t n = p.size();
    for (std::size_t i = 0; i < n; ++i) {
        const double a = h * p.inv_mass[i], b = h * p.inv_inertia[i];
        p.vx[i] += a * p.fx[i]; p.vy[i] += a * p.fy[i]; p.vz[i] += a * p.fz[i];
        p.wx[i] += b * p.tx[i]; p.wy[i] += b * p.ty[i]; p.wz[i] += b * p.tz[i];
    }
}
inline void drift(ParticleData& p, double h) noexcept {
    const std::size_t n = p.size();
    for (std::size_t i = 0; i < n; ++i) {
        p.x[i] += h * p.vx[i]; p.y[i] += h * p.vy[i]; p.z[i] += h * p.vz[i];
    }
}
} // namespace detail

/// Velocity Verlet (kick-drift-kick), second order for conservative forces.
struct VelocityVerlet {
    static constexpr int order = 2;
    void begin_step(ParticleData& p, double dt) const noexcept {
        detail::kick(p, 0.5 * dt);
        detail::drift(p, dt);
    }
    void end_step(ParticleData& p, double dt) const noexcept { detail::kick(p, 0.5 * dt); }
};

/// Symplectic (semi-implicit) Euler: x += dt v, then v += dt F(x)/m. First order.
struct SymplecticEuler {
    static constexpr int order = 1;
    void begin_step(ParticleData& p, double dt) const noexcept { detail::drift(p, dt); }
    void end_step(ParticleData& p, double dt) const noexcept { detail::kick(p, dt); }
};

static_assert(Integrator<VelocityVerlet>);
static_assert(Integrator<SymplecticEuler>);

} // namespace granular
