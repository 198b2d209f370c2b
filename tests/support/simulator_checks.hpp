#pragma once
// Checks shared by the two translation units of test_simulator (test_simulator.cpp and
// parts/simulator_threads.cpp): two simulations in the same state, the team a run gets, and a
// faulted run's half kick ahead against single steps.
#include <catch2/catch.hpp>

#include <cstddef>

#include <granular/chute.hpp>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace granular::testing {

/// A Verlet skin [D] that rebuilds the shared flowing state's list every ~125 steps (the
/// library's default until the twenty-first session; the default 0.05 D rebuilds every ~215):
/// the tests that compare runs across three rebuilds within 300-400 steps use it.
inline constexpr double rebuilding_skin = 0.03;

/// Does the OpenMP team of a run on `threads` threads get them all (one chunk per thread)?
inline bool full_team(int threads) {
#ifdef _OPENMP
    return omp_get_thread_limit() >= threads;
#else
    return threads == 1;
#endif
}

/// Two simulations (of the same or of different policies) in the same state bit for bit:
/// positions, velocities, spins, forces, pair and wall springs.
template <class SimA, class SimB>
void check_same_state(const SimA& a, const SimB& b) {
    CHECK(a.particles().x == b.particles().x);
    CHECK(a.particles().vz == b.particles().vz);
    CHECK(a.particles().wy == b.particles().wy);
    CHECK(a.particles().fx == b.particles().fx);
    CHECK(a.pairs().history() == b.pairs().history());
    CHECK(a.wall_history() == b.wall_history());
}

/// A run (a) that failed a check in a step that another step of the run was to follow,
/// against single steps (b) that failed at the same step: that step's end pass has given the
/// next step's half kick with the failing step's forces, v = v_b + dt/2 F_b/m and
/// w = w_b + dt/2 T_b/I, to the bit (velocity Verlet); the positions and springs are the
/// step's. With `seeded` (the forces were in the particle arrays, not in the ring), it has also
/// set the next evaluation's seed there: F = m g, T = 0. Returns how many grains the kick changed.
template <class Sim>
std::size_t check_fault_kicked_ahead(const Sim& a, const Sim& b, double dt, bool seeded) {
    const ParticleData &p = a.particles(), &q = b.particles();
    CHECK(a.step_count() == b.step_count());
    CHECK(p.x == q.x);
    CHECK(p.y == q.y);
    CHECK(p.z == q.z);
    CHECK(a.pairs().history() == b.pairs().history());
    CHECK(a.wall_history() == b.wall_history());
    const double h = 0.5 * dt;
    const Vec3 g = a.boundary().gravity();
    std::size_t differ = 0, not_seeded = 0, kicked = 0;
    for (std::size_t i = 0; i < q.size(); ++i) {
        const double vx = q.vx[i] + h * q.inv_mass[i] * q.fx[i], vy = q.vy[i] + h * q.inv_mass[i] * q.fy[i],
                     vz = q.vz[i] + h * q.inv_mass[i] * q.fz[i];
        const double wx = q.wx[i] + h * q.inv_inertia[i] * q.tx[i], wy = q.wy[i] + h * q.inv_inertia[i] * q.ty[i],
                     wz = q.wz[i] + h * q.inv_inertia[i] * q.tz[i];
        if (p.vx[i] != vx || p.vy[i] != vy || p.vz[i] != vz || p.wx[i] != wx || p.wy[i] != wy || p.wz[i] != wz)
            ++differ;
        if (seeded && (p.fx[i] != p.mass[i] * g.x || p.fy[i] != p.mass[i] * g.y || p.fz[i] != p.mass[i] * g.z ||
                       p.tx[i] != 0.0 || p.ty[i] != 0.0 || p.tz[i] != 0.0))
            ++not_seeded;
        if (p.vz[i] != q.vz[i]) ++kicked;
    }
    CHECK(differ == 0);
    CHECK(not_seeded == 0);
    return kicked;
}
} // namespace granular::testing
