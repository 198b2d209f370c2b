// A translation unit of test_simulator: the simulator's optional fast paths for policies that
// declare more (here KickingIntegrator) against its generic path for the same physics, bit for
// bit. (Its own unit: each policy set instantiates the whole simulator.)
#include <catch2/catch.hpp>

#include <cstddef>

#include <granular/chute.hpp>

#include "../support/settling_bed.hpp"
#include "../support/simulator_checks.hpp"

using namespace granular;

using testing::check_same_state;

namespace {

/// Velocity Verlet through its per-grain column forms only: everything VelocityVerlet offers
/// but the declared kick form, so a simulator with it takes the end pass's generic path.
struct ColumnKickVerlet : VelocityVerlet {
    static constexpr int end_kick_time = 0;  // hides VelocityVerlet::end_kick_time(dt)
};
static_assert(SplitBeginIntegrator<ColumnKickVerlet> && DriftBoundIntegrator<ColumnKickVerlet>);
static_assert(KickingIntegrator<VelocityVerlet> && !KickingIntegrator<ColumnKickVerlet>);

} // namespace

TEST_CASE("the end pass in registers gives the column path's trajectory", "[determinism][integrator]") {
    // a bed settling on an incline (many contacts, sorts and rebuilds inside the runs), on one
    // and two threads, with and without steps that begin ahead and keep their forces in the ring
    const ChuteParameters c = testing::settling_bed(6, 8, 2);
    const MaterialTable m = testing::settling_materials();
    const ParticleData p = make_chute_particles(c);
    const ChuteBoundary box(c.length, c.width, c.angle);
    for (const int threads : {1, 2})
        for (const bool ring : {false, true}) {
            SimulationOptions o{testing::settling_dt, 1, 50.0, threads};
            o.sort_every = 700;
            o.profile = true;  // (counts the ring steps)
            if (ring) o.begin_ahead_min_particles = o.ring_forces_min_particles = 0;
            Simulator<LinearSpringDashpot, VerletList, ChuteBoundary> a(p, box, m, o, VerletList(default_verlet_skin));
            Simulator<LinearSpringDashpot, VerletList, ChuteBoundary, ColumnKickVerlet> b(p, box, m, o,
                                                                                          VerletList(default_verlet_skin));
            // two runs (the last step of each leaves its velocities as single steps do); the
            // grains reach the bed within the 15 000 steps (none had touched at 3 000)
            a.run(7500);
            b.run(7500);
            a.run(7500);
            b.run(7500);
            INFO("threads " << threads << ", ring " << ring);
            REQUIRE(a.contact_count() > 10);
            if (ring && threads == 1) CHECK(a.profile().ring_steps > 1000);
            CHECK(a.step_count() == b.step_count());
            check_same_state(a, b);
            CHECK(a.particles().vx == b.particles().vx);
            CHECK(a.particles().wz == b.particles().wz);
            CHECK(a.particles().tz == b.particles().tz);
        }
}
