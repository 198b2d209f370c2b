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
// The arrays are distinct vectors; __restrict tells the compiler so, and the loops vectorise.
inline void kick_one(double* __restrict v, const double* __restrict f, const double* __restrict inv, double h,
                     std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i) v[i] += h * inv[i] * f[i];
}
inline void kick(ParticleData& p, double h) noexcept {
    const std::size_t n = p.size();
    kick_one(p.vx.data(), p.fx.data(), p.inv_mass.data(), h, n);
    kick_one(p.vy.data(), p.fy.data(), p.inv_mass.data(), h, n);
    kick_one(p.vz.data(), p.fz.data(), p.inv_mass.data(), h, n);
    kick_one(p.wx.data(), p.tx.data(), p.inv_inertia.data(), h, n);
    kick_one(p.wy.data(), p.ty.data(), p.inv_inertia.data(), h, n);
    kick_one(p.wz.data(), p.tz.data(), p.inv_inertia.data(), h, n);
}
inline void drift_one(double* __restrict x, const double* __restrict v, double h, std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i) x[i] += h * v[i];
}
inline void drift(ParticleData& p, double h) noexcept {
    const std::size_t n = p.size();
    drift_one(p.x.data(), p.vx.data(), h, n);
    drift_one(p.y.data(), p.vy.data(), h, n);
    drift_one(p.z.data(), p.vz.data(), h, n);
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
