#pragma once
// Time integrators as steppers with a two-call concept (Boost.Odeint-like): the simulator calls
//   begin_step(p, dt)  -> positions advanced to t + dt
//   (forces and torques recomputed at t + dt)
//   end_step(p, dt)    -> velocities completed
// Forces are computed once per step; velocity-dependent forces (dashpots, friction) are
// evaluated with the velocities available after begin_step (for velocity Verlet, the
// half-step velocities v(t + dt/2), as in LAMMPS fix nve/sphere).
#include <cmath>
#include <concepts>
#include <cstddef>
#include <type_traits>

#include "granular/particles.hpp"
#include "granular/select.hpp"
#include "granular/vec3.hpp"

namespace granular {

template <class I>
concept Integrator = requires(I& i, ParticleData& p, double dt) {
    i.begin_step(p, dt);
    i.end_step(p, dt);
    { I::order } -> std::convertible_to<int>;
};

/// An integrator that can also advance a sub-range [begin, end) of the particles, so the
/// simulator can run it over chunks in parallel (and cache-blocked); optional.
template <class I>
concept RangedIntegrator = Integrator<I> && requires(I& i, ParticleData& p, double dt, std::size_t b, std::size_t e) {
    i.begin_step(p, dt, b, e);
    i.end_step(p, dt, b, e);
};

/// An integrator whose steps can also run grain by grain, with the operations of its ranged
/// begin_step and end_step, inside loops of the simulator that do the rest of their pass on
/// the grain while it is in registers (wrap, rebuild test, sums, body forces; check sums):
/// begin_particle(c, i, dt), end_particle(c, i, dt), and next_drift(c, i, dt), the
/// displacement [D] of grain i in the next begin_particle after end_particle with the same
/// force (up to the rounding of the positions' addition); optional.
template <class I>
concept PointwiseIntegrator = RangedIntegrator<I> && requires(const I& i, const ParticleColumns& c, std::size_t k,
                                                             double dt) {
    { i.begin_particle(c, k, dt) } noexcept;
    { i.end_particle(c, k, dt) } noexcept;
    { i.next_drift(c, k, dt) } noexcept -> std::same_as<Vec3>;
};

/// A pointwise integrator whose begin_particle is a kick that reads the forces followed by a
/// drift that does not: begin_kick_particle(c, i, dt) then begin_drift_particle(c, i, dt) are
/// begin_particle(c, i, dt), operation for operation; begin_drift(c, i, dt) is the
/// displacement [D] begin_drift_particle gives grain i (up to the rounding of the positions'
/// addition). Lets the simulator give a grain the next step's kick in the end pass, while its
/// forces are in cache, and keep forces only for the grains between its sweep's front and
/// their end kick; optional.
template <class I>
concept SplitBeginIntegrator = PointwiseIntegrator<I> && requires(const I& i, const ParticleColumns& c, std::size_t k,
                                                                  double dt) {
    { i.begin_kick_particle(c, k, dt) } noexcept;
    { i.begin_drift_particle(c, k, dt) } noexcept;
    { i.begin_drift(c, k, dt) } noexcept -> std::same_as<Vec3>;
};

/// An integrator whose ranged end_step can also tell how far the next begin_step will move
/// the particles: end_step_drift2(p, dt, b, e) does end_step(p, dt, b, e) and returns the
/// largest |x_next - x|^2 over [b, e) (up to the rounding of x_next). Lets the simulator
/// decide whether the next step needs a neighbour rebuild before that step's begin pass has
/// run; optional.
template <class I>
concept DriftBoundIntegrator = RangedIntegrator<I> && requires(const I& i, ParticleData& p, double dt,
                                                                std::size_t b, std::size_t e) {
    { i.end_step_drift2(p, dt, b, e) } -> std::same_as<double>;
};

/// One component of a kick: v + (t (1/m)) F, in that order of operations (the same for a spin:
/// w + (t (1/I)) T). Scalars only: the simulator calls it inside `omp simd` loops, and the
/// ranged loops below (kick_one, kick_drift_arrays) call it per element.
[[nodiscard, gnu::always_inline]] inline double kicked(double v, double t, double inverse, double load) noexcept {
    return v + t * inverse * load;
}

/// A split-begin integrator whose end_particle and begin_kick_particle are kicks of the form
/// v += t (1/m) F, w += t (1/I) T, component by component as `kicked`,
/// with t = end_kick_time(dt) and begin_kick_time(dt), and nothing else (begins_with_kick
/// false: begin_kick_particle does nothing). The simulator's end pass then keeps the grain's
/// velocity and spin in registers from the end kick through the check sums to the next begin
/// kick, and stores them once: through the columns, each store may alias every later load,
/// and the end pass stored each velocity twice and read it back three times; 1.11-1.20x the
/// step on one thread, 1.09-1.12x on two (docs/performance.md, eighteenth session). Tested
/// bit for bit against end_particle and begin_kick_particle; optional.
template <class I>
concept KickingIntegrator = SplitBeginIntegrator<I> && requires(double dt) {
    { I::end_kick_time(dt) } noexcept -> std::same_as<double>;
    { I::begin_kick_time(dt) } noexcept -> std::same_as<double>;
    { std::bool_constant<I::begins_with_kick>{} };
};

namespace detail {
/// max over [b, e) of |v|^2.
inline double max_speed2(const ParticleData& p, std::size_t b, std::size_t e) noexcept {
    const double *vx = p.vx.data(), *vy = p.vy.data(), *vz = p.vz.data();
    double max2 = 0.0;
#pragma omp simd reduction(max : max2)
    for (std::size_t i = b; i < e; ++i) max2 = max_of(max2, vx[i] * vx[i] + vy[i] * vy[i] + vz[i] * vz[i]);
    return max2;
}
// The arrays are distinct vectors; __restrict tells the compiler so, and the loops vectorise.
inline void kick_one(double* __restrict v, const double* __restrict f, const double* __restrict inv, double h,
                     std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i) v[i] = kicked(v[i], h, inv[i], f[i]);
}
/// v += h F / m and w += h T / I for particles [b, e).
inline void kick(ParticleData& p, double h, std::size_t b, std::size_t e) noexcept {
    const std::size_t n = e - b;
    kick_one(p.vx.data() + b, p.fx.data() + b, p.inv_mass.data() + b, h, n);
    kick_one(p.vy.data() + b, p.fy.data() + b, p.inv_mass.data() + b, h, n);
    kick_one(p.vz.data() + b, p.fz.data() + b, p.inv_mass.data() + b, h, n);
    kick_one(p.wx.data() + b, p.tx.data() + b, p.inv_inertia.data() + b, h, n);
    kick_one(p.wy.data() + b, p.ty.data() + b, p.inv_inertia.data() + b, h, n);
    kick_one(p.wz.data() + b, p.tz.data() + b, p.inv_inertia.data() + b, h, n);
}
inline void kick(ParticleData& p, double h) noexcept { kick(p, h, 0, p.size()); }
inline void drift_one(double* __restrict x, const double* __restrict v, double h, std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i) x[i] += h * v[i];
}
/// x += h v for particles [b, e).
inline void drift(ParticleData& p, double h, std::size_t b, std::size_t e) noexcept {
    const std::size_t n = e - b;
    drift_one(p.x.data() + b, p.vx.data() + b, h, n);
    drift_one(p.y.data() + b, p.vy.data() + b, h, n);
    drift_one(p.z.data() + b, p.vz.data() + b, h, n);
}
inline void drift(ParticleData& p, double h) noexcept { drift(p, h, 0, p.size()); }
/// kick(h) and, with Drift, drift(dt) of n particles in one loop: each array is read once
/// (the separate loops read v and x twice); the same operations per particle, so the same
/// bits. Restrict parameters let the compiler vectorise the loop. With NextSpeed (and no
/// Drift) it returns max |v + h F/m|^2 after the kick: the squared velocity of the next
/// kick-drift with the same F (else 0).
template <bool Drift, bool NextSpeed = false>
inline double kick_drift_arrays(double* __restrict vx, double* __restrict vy, double* __restrict vz,
                              double* __restrict wx, double* __restrict wy, double* __restrict wz,
                              double* __restrict x, double* __restrict y, double* __restrict z,
                              const double* __restrict fx, const double* __restrict fy, const double* __restrict fz,
                              const double* __restrict tx, const double* __restrict ty, const double* __restrict tz,
                              const double* __restrict inv_mass, const double* __restrict inv_inertia, double h,
                              double dt, std::size_t n) noexcept {
    static_assert(!(Drift && NextSpeed));
    double max2 = 0.0;
    if constexpr (NextSpeed) {
        // the kick of the loop below, then the squared velocity the next kick would give (a
        // max reduction: the pragma lets it vectorise). Two loops: one body in a lambda shared
        // by both lost the restrict qualification and the vectorisation (0.80x on one thread)
#pragma omp simd reduction(max : max2)
        for (std::size_t i = 0; i < n; ++i) {
            vx[i] = kicked(vx[i], h, inv_mass[i], fx[i]);
            vy[i] = kicked(vy[i], h, inv_mass[i], fy[i]);
            vz[i] = kicked(vz[i], h, inv_mass[i], fz[i]);
            wx[i] = kicked(wx[i], h, inv_inertia[i], tx[i]);
            wy[i] = kicked(wy[i], h, inv_inertia[i], ty[i]);
            wz[i] = kicked(wz[i], h, inv_inertia[i], tz[i]);
            const double nx = kicked(vx[i], h, inv_mass[i], fx[i]), ny = kicked(vy[i], h, inv_mass[i], fy[i]),
                         nz = kicked(vz[i], h, inv_mass[i], fz[i]);
            max2 = max_of(max2, nx * nx + ny * ny + nz * nz);
        }
    } else {
        for (std::size_t i = 0; i < n; ++i) {
            vx[i] = kicked(vx[i], h, inv_mass[i], fx[i]);
            vy[i] = kicked(vy[i], h, inv_mass[i], fy[i]);
            vz[i] = kicked(vz[i], h, inv_mass[i], fz[i]);
            wx[i] = kicked(wx[i], h, inv_inertia[i], tx[i]);
            wy[i] = kicked(wy[i], h, inv_inertia[i], ty[i]);
            wz[i] = kicked(wz[i], h, inv_inertia[i], tz[i]);
            if constexpr (Drift) {
                x[i] += dt * vx[i];
                y[i] += dt * vy[i];
                z[i] += dt * vz[i];
            }
        }
    }
    return max2;
}
/// v += h F / m, w += h T / I and, with Drift, x += dt v for particles [b, e), in one loop;
/// with NextSpeed, kick_drift_arrays' max |v + h F/m|^2.
template <bool Drift, bool NextSpeed = false>
inline double kick_drift(ParticleData& p, double h, double dt, std::size_t b, std::size_t e) noexcept {
    return kick_drift_arrays<Drift, NextSpeed>(p.vx.data() + b, p.vy.data() + b, p.vz.data() + b, p.wx.data() + b,
                                               p.wy.data() + b, p.wz.data() + b, p.x.data() + b, p.y.data() + b,
                                               p.z.data() + b, p.fx.data() + b, p.fy.data() + b, p.fz.data() + b,
                                               p.tx.data() + b, p.ty.data() + b, p.tz.data() + b,
                                               p.inv_mass.data() + b, p.inv_inertia.data() + b, h, dt, e - b);
}
/// v += h F / m and w += h T / I for grain i alone (the per-grain forms below). The per-grain
/// forms are always inlined: the simulator calls them inside `omp simd` loops, where a call
/// left out of line runs one grain at a time (GCC 12 left this one out of line once its caller
/// grew: the begin pass took 2.3x as long at 1.5e5 grains).
[[gnu::always_inline]] inline void kick_particle(const ParticleColumns& c, std::size_t i, double h) noexcept {
    c.vx[i] = kicked(c.vx[i], h, c.inv_mass[i], c.fx[i]);
    c.vy[i] = kicked(c.vy[i], h, c.inv_mass[i], c.fy[i]);
    c.vz[i] = kicked(c.vz[i], h, c.inv_mass[i], c.fz[i]);
    c.wx[i] = kicked(c.wx[i], h, c.inv_inertia[i], c.tx[i]);
    c.wy[i] = kicked(c.wy[i], h, c.inv_inertia[i], c.ty[i]);
    c.wz[i] = kicked(c.wz[i], h, c.inv_inertia[i], c.tz[i]);
}
/// x += h v for grain i alone.
[[gnu::always_inline]] inline void drift_particle(const ParticleColumns& c, std::size_t i, double h) noexcept {
    c.x[i] += h * c.vx[i];
    c.y[i] += h * c.vy[i];
    c.z[i] += h * c.vz[i];
}
/// h v of grain i: what drift_particle adds.
[[gnu::always_inline]] inline Vec3 drift_of(const ParticleColumns& c, std::size_t i, double h) noexcept {
    return {h * c.vx[i], h * c.vy[i], h * c.vz[i]};
}
} // namespace detail

/// Velocity Verlet (kick-drift-kick), second order for conservative forces.
struct VelocityVerlet {
    static constexpr int order = 2;
    /// begin_step of grain i alone (kick by dt/2, drift by dt), for the simulator's fused
    /// loops: the operations of the ranged begin_step, so the same bits.
    [[gnu::always_inline]] static void begin_particle(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        begin_kick_particle(c, i, dt);
        begin_drift_particle(c, i, dt);
    }
    /// The two parts of begin_particle: the kick by dt/2 (reads the forces), the drift by dt.
    [[gnu::always_inline]] static void begin_kick_particle(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        detail::kick_particle(c, i, 0.5 * dt);
    }
    [[gnu::always_inline]] static void begin_drift_particle(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        detail::drift_particle(c, i, dt);
    }
    [[gnu::always_inline]] static Vec3 begin_drift(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        return detail::drift_of(c, i, dt);
    }
    /// end_step of grain i alone (kick by dt/2).
    [[gnu::always_inline]] static void end_particle(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        detail::kick_particle(c, i, 0.5 * dt);
    }
    /// The kicks' times (KickingIntegrator): dt/2 each.
    static constexpr bool begins_with_kick = true;
    [[nodiscard]] static double end_kick_time(double dt) noexcept { return 0.5 * dt; }
    [[nodiscard]] static double begin_kick_time(double dt) noexcept { return 0.5 * dt; }
    /// After end_particle: the drift of grain i in the next begin_particle with the same
    /// force, dt (v + dt/2 F/m) (end_step_drift2's quantity is its largest square).
    [[gnu::always_inline]] static Vec3 next_drift(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        const double h = 0.5 * dt;
        return {dt * (c.vx[i] + h * c.inv_mass[i] * c.fx[i]), dt * (c.vy[i] + h * c.inv_mass[i] * c.fy[i]),
                dt * (c.vz[i] + h * c.inv_mass[i] * c.fz[i])};
    }
    void begin_step(ParticleData& p, double dt) const noexcept { begin_step(p, dt, 0, p.size()); }
    void end_step(ParticleData& p, double dt) const noexcept { end_step(p, dt, 0, p.size()); }
    void begin_step(ParticleData& p, double dt, std::size_t b, std::size_t e) const noexcept {
        detail::kick_drift<true>(p, 0.5 * dt, dt, b, e);
    }
    void end_step(ParticleData& p, double dt, std::size_t b, std::size_t e) const noexcept {
        detail::kick_drift<false>(p, 0.5 * dt, dt, b, e);
    }
    /// end_step; the next begin_step drifts by dt (v + dt/2 F/m).
    double end_step_drift2(ParticleData& p, double dt, std::size_t b, std::size_t e) const noexcept {
        return dt * dt * detail::kick_drift<false, true>(p, 0.5 * dt, dt, b, e);
    }
};

/// Symplectic (semi-implicit) Euler: x += dt v, then v += dt F(x)/m. First order.
struct SymplecticEuler {
    static constexpr int order = 1;
    /// begin_step of grain i alone (x += dt v), for the simulator's fused loops.
    [[gnu::always_inline]] static void begin_particle(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        detail::drift_particle(c, i, dt);
    }
    /// The two parts of begin_particle: no kick, the drift by dt.
    [[gnu::always_inline]] static void begin_kick_particle(const ParticleColumns&, std::size_t, double) noexcept {}
    [[gnu::always_inline]] static void begin_drift_particle(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        detail::drift_particle(c, i, dt);
    }
    [[gnu::always_inline]] static Vec3 begin_drift(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        return detail::drift_of(c, i, dt);
    }
    /// end_step of grain i alone (kick by dt).
    [[gnu::always_inline]] static void end_particle(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        detail::kick_particle(c, i, dt);
    }
    /// The kicks' times (KickingIntegrator): dt at the end, no kick at the beginning.
    static constexpr bool begins_with_kick = false;
    [[nodiscard]] static double end_kick_time(double dt) noexcept { return dt; }
    [[nodiscard]] static double begin_kick_time(double) noexcept { return 0.0; }
    /// After end_particle: the drift of grain i in the next begin_particle, dt v.
    [[gnu::always_inline]] static Vec3 next_drift(const ParticleColumns& c, std::size_t i, double dt) noexcept {
        return detail::drift_of(c, i, dt);
    }
    void begin_step(ParticleData& p, double dt) const noexcept { detail::drift(p, dt); }
    void end_step(ParticleData& p, double dt) const noexcept { detail::kick(p, dt); }
    void begin_step(ParticleData& p, double dt, std::size_t b, std::size_t e) const noexcept {
        detail::drift(p, dt, b, e);
    }
    void end_step(ParticleData& p, double dt, std::size_t b, std::size_t e) const noexcept {
        detail::kick(p, dt, b, e);
    }
    /// end_step; the next begin_step drifts by dt v.
    double end_step_drift2(ParticleData& p, double dt, std::size_t b, std::size_t e) const noexcept {
        end_step(p, dt, b, e);
        return dt * dt * detail::max_speed2(p, b, e);
    }
};

static_assert(DriftBoundIntegrator<VelocityVerlet>);
static_assert(PointwiseIntegrator<VelocityVerlet>);
static_assert(PointwiseIntegrator<SymplecticEuler>);
static_assert(DriftBoundIntegrator<SymplecticEuler>);
static_assert(SplitBeginIntegrator<VelocityVerlet>);
static_assert(SplitBeginIntegrator<SymplecticEuler>);
static_assert(KickingIntegrator<VelocityVerlet>);
static_assert(KickingIntegrator<SymplecticEuler>);

} // namespace granular
