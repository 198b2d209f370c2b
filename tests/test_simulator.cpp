// Conservation laws and integrator order (issue 2).
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>

#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include <granular/bench_state.hpp>
#include <granular/chute.hpp>
#include <granular/random.hpp>

#include "../benchmarks/chute_cell.hpp"
#include "support/settling_bed.hpp"
#include "support/simulator_checks.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

using namespace granular;

using testing::check_fault_kicked_ahead;
using testing::check_same_state;
using testing::full_team;

namespace {
double total_energy(const ParticleData& p, const PairList& l, const Domain& d, double kn) {
    double e = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
        e += 0.5 * p.mass[i] * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i]);
    const auto L = d.periods();
    const auto inv = d.inverse_periods();
    for (std::size_t k = 0; k < l.size(); ++k) {
        const auto i = l.first[k], j = l.second[k];
        const double dx = minimum_image(p.x[i] - p.x[j], L[0], inv[0]);
        const double dy = minimum_image(p.y[i] - p.y[j], L[1], inv[1]);
        const double dz = minimum_image(p.z[i] - p.z[j], L[2], inv[2]);
        const double ov = p.radius[i] + p.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
        if (ov > 0) e += 0.5 * kn * ov * ov;
    }
    return e;
}
} // namespace

TEST_CASE("elastic frictionless gas in a periodic box conserves energy and momentum", "[conservation]") {
    // 343 spheres (D = 1 +- 8 %) on a jittered lattice at packing ~0.2, random velocities
    const double box = 9.8;
    random_engine rng(7);
    ParticleData p;
    std::int64_t id = 1;
    for (int a = 0; a < 7; ++a)
        for (int b = 0; b < 7; ++b)
            for (int c = 0; c < 7; ++c) {
                const double r = 0.5 * (1.0 + uniform(rng, -0.08, 0.08));
                p.add(id++, r, sphere_mass(r, 6.0 / std::numbers::pi),
                      {(a + 0.5) * 1.4, (b + 0.5) * 1.4, (c + 0.5) * 1.4},
                      {uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -1, 1)});
            }
    MaterialPair elastic{2e5, 1.0, 1.0, 0.0, -1.0};
    Simulator<FrictionlessSpringDashpot, VerletList, PeriodicBox> sim(p, PeriodicBox({box, box, box}),
                                                                      MaterialTable(1, elastic, elastic),
                                                                      SimulationOptions{2e-5}, VerletList(0.15));
    const Domain d = sim.boundary().domain();
    auto momentum = [&] {
        Vec3 m{};
        for (std::size_t i = 0; i < sim.particles().size(); ++i) m += sim.particles().mass[i] * sim.particles().velocity(i);
        return m;
    };
    const Vec3 p0 = momentum();
    double scale = 0;
    for (std::size_t i = 0; i < p.size(); ++i) scale += p.mass[i] * norm(p.velocity(i));
    const double e0 = total_energy(sim.particles(), sim.pairs(), d, 2e5);
    double max_dev = 0;
    std::size_t collisions_seen = 0;
    for (int block = 0; block < 100; ++block) {
        sim.run(1000);
        collisions_seen += sim.contact_count();
        max_dev = std::max(max_dev, std::abs(total_energy(sim.particles(), sim.pairs(), d, 2e5) - e0) / e0);
    }
    CHECK(sim.step_count() == 100000);
    CHECK(collisions_seen > 50);  // it is a gas that collides, not free flight
    // velocity Verlet, omega dt = 0.013 per contact: bounded error, no drift
    CHECK(max_dev < 2e-4);
    const Vec3 dp = momentum() - p0;
    CHECK(norm(dp) < 1e-12 * scale);
}

namespace {
// Sphere on the floor, undamped, oscillating about its equilibrium overlap m g / k:
// z(t) = z_eq + A cos(omega t), omega = sqrt(k/m). Returns the max |z - z_exact| over [0, T].
template <class I>
double oscillator_error(double dt, double T) {
    const double k = 2e5, g = 1.0, m = 1.0, r = 0.5;
    const double z_eq = r - m * g / k, A = 0.5 * m * g / k, omega = std::sqrt(k / m);
    ParticleData p;
    p.add(1, r, m, {0, 0, z_eq + A});
    MaterialPair elastic{k, 1.0, 1.0, 0.0, -1.0};
    Simulator<FrictionlessSpringDashpot, AllPairs, FloorBoundary, I> sim(p, FloorBoundary({0, 0, -g}),
                                                                         MaterialTable(1, elastic, elastic),
                                                                         SimulationOptions{dt, 1, 50.0});
    double err = 0;
    const auto steps = static_cast<std::size_t>(std::llround(T / dt));
    for (std::size_t s = 1; s <= steps; ++s) {
        sim.step();
        const double t = static_cast<double>(s) * dt;
        err = std::max(err, std::abs(sim.particles().z[0] - (z_eq + A * std::cos(omega * t))));
    }
    return err;
}
} // namespace

TEST_CASE("integrators converge at their order on a harmonic contact", "[integrator]") {
    const double T = 0.2;  // ~14 periods
    const double dts[] = {8e-5, 4e-5, 2e-5};
    std::vector<double> ev, ee;
    for (double dt : dts) {
        ev.push_back(oscillator_error<VelocityVerlet>(dt, T));
        ee.push_back(oscillator_error<SymplecticEuler>(dt, T));
    }
    for (int i = 0; i < 2; ++i) {
        CHECK(std::log2(ev[i] / ev[i + 1]) == Approx(2.0).margin(0.15));
        CHECK(std::log2(ee[i] / ee[i + 1]) == Approx(1.0).margin(0.15));
    }
    CHECK(ev[2] < 1e-3 * 0.5 / 2e5);  // Verlet at the paper's dt: error < 0.1 % of the amplitude
}

namespace {
/// Random grains with random forces and torques (a fixed seed).
ParticleData random_grains(std::size_t n) {
    std::mt19937_64 rng(20261216);
    std::uniform_real_distribution<double> u(-1.0, 1.0), r(0.3, 0.7);
    ParticleData p;
    for (std::size_t i = 0; i < n; ++i) {
        const double radius = r(rng);
        p.add(static_cast<std::int64_t>(i), radius, sphere_mass(radius, 1.9), {10 * u(rng), 10 * u(rng), 10 * u(rng)},
              {12 * u(rng), 3 * u(rng), 5 * u(rng)}, {40 * u(rng), 40 * u(rng), 40 * u(rng)});
        p.fx.back() = 50 * u(rng); p.fy.back() = 50 * u(rng); p.fz.back() = 50 * u(rng);
        p.tx.back() = 5 * u(rng); p.ty.back() = 5 * u(rng); p.tz.back() = 5 * u(rng);
    }
    return p;
}
template <class I>
void check_per_grain_steps() {
    const I integ{};
    const double dt = 1e-3;  // large, so that the force term of the drift matters
    const std::size_t n = 301;
    ParticleData ranged = random_grains(n), grainwise = ranged;
    // begin: the ranged step and the per-grain one give the same bits
    integ.begin_step(ranged, dt, 0, n);
    ParticleColumns c = grainwise.columns();
    for (std::size_t i = 0; i < n; ++i) integ.begin_particle(c, i, dt);
    CHECK((ranged.x == grainwise.x));
    CHECK((ranged.vz == grainwise.vz));
    CHECK((ranged.wy == grainwise.wy));
    // end: the same bits, and the next drift is what the next step moves
    const double ranged_max2 = integ.end_step_drift2(ranged, dt, 0, n);
    std::vector<Vec3> drift(n);
    double max2 = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        integ.end_particle(c, i, dt);
        drift[i] = integ.next_drift(c, i, dt);
        max2 = std::max(max2, norm2(drift[i]));
    }
    CHECK((ranged.vx == grainwise.vx));
    CHECK((ranged.wz == grainwise.wz));
    CHECK(max2 == Approx(ranged_max2).epsilon(1e-14));
    const ParticleData before = grainwise;
    for (std::size_t i = 0; i < n; ++i) integ.begin_particle(c, i, dt);
    for (std::size_t i = 0; i < n; ++i) {
        // per axis, to the rounding of the positions' addition (and 1e-12 of the drift)
        const Vec3 moved{grainwise.x[i] - before.x[i], grainwise.y[i] - before.y[i], grainwise.z[i] - before.z[i]};
        const double x = std::max({std::abs(before.x[i]), std::abs(before.y[i]), std::abs(before.z[i])});
        const double tolerance = std::ldexp(x, -51) + 1e-12 * norm(drift[i]);
        INFO("grain " << i);
        CHECK(norm(drift[i]) > 1e-6);
        CHECK(std::abs(moved.x - drift[i].x) <= tolerance);
        CHECK(std::abs(moved.y - drift[i].y) <= tolerance);
        CHECK(std::abs(moved.z - drift[i].z) <= tolerance);
    }
}
/// KickingIntegrator: end_particle and begin_kick_particle are v += t (1/m) F, w += t (1/I) T
/// with the declared times, bit for bit (the simulator's end pass computes that form in
/// registers instead of calling them).
template <class I>
void check_kick_form() {
    static_assert(KickingIntegrator<I>);
    const I integ{};
    const double dt = 1e-3;
    const std::size_t n = 301;
    ParticleData p = random_grains(n);
    const ParticleData before = p;
    const ParticleColumns c = p.columns();
    auto expect_kick = [&](const ParticleData& from, double t, std::size_t i) {
        const double im = from.inv_mass[i], ii = from.inv_inertia[i];
        CHECK(p.vx[i] == from.vx[i] + t * im * from.fx[i]);
        CHECK(p.vy[i] == from.vy[i] + t * im * from.fy[i]);
        CHECK(p.vz[i] == from.vz[i] + t * im * from.fz[i]);
        CHECK(p.wx[i] == from.wx[i] + t * ii * from.tx[i]);
        CHECK(p.wy[i] == from.wy[i] + t * ii * from.ty[i]);
        CHECK(p.wz[i] == from.wz[i] + t * ii * from.tz[i]);
    };
    for (std::size_t i = 0; i < n; ++i) integ.end_particle(c, i, dt);
    for (std::size_t i = 0; i < n; ++i) expect_kick(before, I::end_kick_time(dt), i);
    const ParticleData ended = p;
    for (std::size_t i = 0; i < n; ++i) integ.begin_kick_particle(c, i, dt);
    if constexpr (I::begins_with_kick) {
        for (std::size_t i = 0; i < n; ++i) expect_kick(ended, I::begin_kick_time(dt), i);
    } else {
        CHECK((p.vx == ended.vx));
        CHECK((p.wz == ended.wz));
    }
    // nothing else changed
    CHECK((p.x == before.x));
    CHECK((p.fx == before.fx));
    CHECK((p.tz == before.tz));
}
} // namespace

TEST_CASE("the integrators' per-grain steps match their ranged steps and bound the next drift", "[integrator]") {
    SECTION("velocity Verlet") { check_per_grain_steps<VelocityVerlet>(); }
    SECTION("symplectic Euler") { check_per_grain_steps<SymplecticEuler>(); }
}

TEST_CASE("the integrators' kicks have the declared form, bit for bit", "[integrator]") {
    SECTION("velocity Verlet") { check_kick_form<VelocityVerlet>(); }
    SECTION("symplectic Euler") { check_kick_form<SymplecticEuler>(); }
}

TEST_CASE("run-time checks stop a broken simulation with a clear message", "[checks]") {
    ChuteParameters c = ChuteParameters::monodisperse();
    c.length = 6;
    c.width = 6;
    c.hold_up = 1;
    SECTION("NaN velocity") {
        auto sim = make_chute_simulation(c);
        sim.run(10);
        sim.particles().vz[5] = std::nan("");
        const auto id = sim.particles().id[5];
        CHECK_THROWS_MATCHES(sim.step(), simulation_error,
                             Catch::Matchers::Predicate<simulation_error>([&](const simulation_error& e) {
                                 const std::string m = e.what();
                                 return m.find(fmt::format("particle id {}", id)) != std::string::npos &&
                                        m.find("step 11") != std::string::npos && m.find("non-finite") != std::string::npos;
                             }));
    }
    SECTION("particle beyond a side wall") {
        auto sim = make_chute_simulation(c);
        sim.particles().vy[3] = -1e5;  // 2 D in one step: crosses y = 0
        CHECK_THROWS_WITH(sim.step(), Catch::Contains("escaped through the side wall y = 0") &&
                                          Catch::Contains(fmt::format("particle id {}", sim.particles().id[3])) &&
                                          Catch::Contains("step 1"));
    }
    SECTION("particle beyond the other side wall") {
        auto sim = make_chute_simulation(c);
        const auto& y = sim.particles().y;  // the grain nearest to y = W crosses it
        const auto i = static_cast<std::size_t>(std::max_element(y.begin(), y.end()) - y.begin());
        sim.particles().vy[i] = 1e5;
        CHECK_THROWS_WITH(sim.step(), Catch::Contains("escaped through the side wall y = W") &&
                                          Catch::Contains(fmt::format("particle id {}", sim.particles().id[i])) &&
                                          Catch::Contains("step 1"));
    }
    SECTION("particle through the floor") {
        auto sim = make_chute_simulation(c);
        sim.particles().vz[0] = -1e5;
        CHECK_THROWS_WITH(sim.step(), Catch::Contains("floor z = 0"));
    }
}

TEST_CASE("same inputs give the same trajectory", "[determinism]") {
    ChuteParameters c = ChuteParameters::monodisperse();
    c.length = 6;
    c.width = 6;
    c.hold_up = 2;
    auto a = make_chute_simulation(c);
    auto b = make_chute_simulation(c);
    a.run(3000);
    b.run(3000);
    CHECK(a.particles().x == b.particles().x);
    CHECK(a.particles().vy == b.particles().vy);
    CHECK(a.particles().wz == b.particles().wz);
}

TEST_CASE("trajectory does not depend on the thread count", "[determinism][threads]") {
    // a bed settling on a 10 deg incline: many sustained contacts
    const ChuteParameters c = testing::settling_bed(6, 8, 2);
    const MaterialTable m = testing::settling_materials();
    SimulationOptions one{testing::settling_dt, 1, 50.0, 1}, two{testing::settling_dt, 1, 50.0, 2};
    auto a = make_chute_simulation(c, m, one);
    auto b = make_chute_simulation(c, m, two);
    a.run(15000);
    b.run(15000);
    REQUIRE(a.contact_count() > 10);
    CHECK(a.contact_count() == b.contact_count());
    CHECK(a.particles().x == b.particles().x);
    CHECK(a.particles().vz == b.particles().vz);
    CHECK(a.particles().wy == b.particles().wy);
    CHECK(a.pairs().history() == b.pairs().history());
    CHECK(a.wall_history() == b.wall_history());
    // three threads from the settled state: other chunk boundaries, records crossing two
    // chunk borders, and a restore across thread counts
    SimulationOptions three{testing::settling_dt, 1, 50.0, 3};
    auto c3 = make_chute_simulation(c, m, three);
    c3.restore(a.particles(), a.pairs(), a.wall_history(), a.step_count(), a.time());
    a.run(1500);
    c3.run(1500);
    CHECK(a.particles().x == c3.particles().x);
    CHECK(a.particles().vx == c3.particles().vx);
    CHECK(a.particles().wz == c3.particles().wz);
    CHECK(a.particles().fz == c3.particles().fz);
    CHECK(a.wall_history() == c3.wall_history());
}

TEST_CASE("a flowing chute's trajectory does not depend on the thread count", "[determinism][threads]") {
    // The shared flowing state (9 167 grains at 9.5 sqrt(gD)): some 1 300 contacts, and chunk
    // borders that many contacts cross, so a grain near a border receives contributions from
    // the chunk before it and from its own. Over three rebuilds, 2 and 3 threads (the threaded
    // pass: records for those grains, direct additions for the others) must give the serial
    // pass's bits.
    // On one thread, also with the begin pass run ahead inside the force sweep (forced on for
    // this state, below the default size for it); on threads it runs ahead by default.
    double elapsed = 0.0;  // seconds of the last run's steps
    const auto run = [&elapsed](int threads, std::size_t begin_ahead_from = SimulationOptions{}.begin_ahead_min_particles) {
        auto setup = setup_from_state_file(std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt");
        SimulationOptions o;
        o.time_step = 2e-5;
        o.threads = threads;
        o.begin_ahead_min_particles = begin_ahead_from;
        o.profile = true;
        ChuteSimulation sim(std::move(setup.state.particles), ChuteBoundary(setup.length, setup.width, setup.angle),
                            setup.materials, o, VerletList(testing::rebuilding_skin));
        const auto t0 = std::chrono::steady_clock::now();
        sim.run(400);
        elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        return sim;
    };
    const auto a = run(1);
    REQUIRE(a.neighbours().rebuild_count() >= 3);
    REQUIRE(a.contact_count() > 1000);
    CHECK(a.profile().begun_ahead == 0);
    for (const int threads : {1, 2, 3}) {
        INFO(threads << " threads");
        const auto b = threads == 1 ? run(1, 0) : run(threads);
        // one thread: forced on; threads: by default, in most steps
        CHECK(b.profile().begun_ahead > 300);
        // threads, one chunk each: the post-pair phase follows the pairs without a barrier in
        // the steps inside a parallel region (not with a smaller team: OMP_THREAD_LIMIT=1)
#ifdef _OPENMP
        const int team = std::min(threads, omp_get_thread_limit());
#else
        const int team = 1;
#endif
        const bool full_team = threads > 1 && team == threads;
        if (full_team) CHECK(b.profile().post_without_barrier > 300);
        else CHECK(b.profile().post_without_barrier == 0);
        // a thread's busy and waiting times are parts of the run's wall-clock time
        if (threads > 1) {
            REQUIRE(b.profile().thread_busy.size() == static_cast<std::size_t>(threads));
            REQUIRE(b.profile().thread_wait.size() == static_cast<std::size_t>(threads));
            for (int t = 0; t < threads; ++t) {
                if (t < team) CHECK(b.profile().thread_busy[static_cast<std::size_t>(t)] > 0.0);
                else CHECK(b.profile().thread_busy[static_cast<std::size_t>(t)] == 0.0);  // not in the team
                CHECK(b.profile().thread_wait[static_cast<std::size_t>(t)] >= 0.0);
                CHECK(b.profile().thread_busy[static_cast<std::size_t>(t)] + b.profile().thread_wait[static_cast<std::size_t>(t)] <= elapsed);
            }
        }
        CHECK(b.neighbours().rebuild_count() == a.neighbours().rebuild_count());
        CHECK((a.particles().x == b.particles().x));  // (( )): no dump of the arrays
        CHECK((a.particles().z == b.particles().z));
        CHECK((a.particles().vx == b.particles().vx));
        CHECK((a.particles().vy == b.particles().vy));
        CHECK((a.particles().wy == b.particles().wy));
        CHECK((a.particles().fz == b.particles().fz));
        CHECK((a.particles().tx == b.particles().tx));
        CHECK((a.pairs().history() == b.pairs().history()));
        CHECK((a.wall_history() == b.wall_history()));
    }
}

TEST_CASE("the near list gives the full touch test's trajectory", "[determinism][near]") {
    // The shared flowing state on one thread, with the near list (the default gap) and without
    // (gap 0): the same bits, checks every step and never (then the next begin pass runs in the
    // end pass). On two threads likewise, and the same bits as one thread.
    const auto run = [](double gap, int check_every, int threads = 1,
                        std::size_t ahead_min = SimulationOptions{}.begin_ahead_min_particles) {
        auto setup = setup_from_state_file(std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt");
        SimulationOptions o;
        o.time_step = 2e-5;
        o.threads = threads;
        o.begin_ahead_min_particles = ahead_min;
        o.ring_forces_min_particles = ahead_min;
        o.check_every = check_every;
        o.near_pair_gap = gap;
        o.profile = true;
        ChuteSimulation sim(std::move(setup.state.particles), ChuteBoundary(setup.length, setup.width, setup.angle),
                            setup.materials, o, VerletList(testing::rebuilding_skin));
        sim.run(300);
        return sim;
    };
    for (const int check_every : {1, 0}) {
        INFO("checks every " << check_every << " steps");
        const auto full = run(0.0, check_every);
        const auto near = run(SimulationOptions{}.near_pair_gap, check_every);
        CHECK(full.profile().near_builds == 0);
        CHECK(full.profile().near_steps == 0);
        REQUIRE(near.neighbours().rebuild_count() >= 2);
        CHECK(near.profile().near_builds > near.neighbours().rebuild_count());  // built again between rebuilds
        CHECK(near.profile().near_steps > 200);
        CHECK(near.profile().near_steps + near.profile().near_builds == 301);  // and the construction's evaluation
        CHECK(near.contact_count() > 1000);
        CHECK(near.neighbours().rebuild_count() == full.neighbours().rebuild_count());
        CHECK((near.particles().x == full.particles().x));
        CHECK((near.particles().z == full.particles().z));
        CHECK((near.particles().vx == full.particles().vx));
        CHECK((near.particles().wy == full.particles().wy));
        CHECK((near.particles().fz == full.particles().fz));
        CHECK((near.pairs().history() == full.pairs().history()));
        CHECK((near.wall_history() == full.wall_history()));
    }
    // two threads: each chunk builds its segment in the first step of a run, then the end
    // passes' bound on the next drift decides (twice the largest drift: builds more often);
    // one thread with every step after the first beginning ahead in its sweep (and its forces
    // in the ring) likewise
    for (const int check_every : {1, 0, 7}) {
        const auto serial = run(0.0, check_every, 1);
        for (const int threads : {2, 1}) {
            INFO(threads << " threads, checks every " << check_every << " steps");
            const std::size_t ahead_min = threads == 1 ? 0 : SimulationOptions{}.begin_ahead_min_particles;
            const auto full = run(0.0, check_every, threads, ahead_min);
            const auto near = run(SimulationOptions{}.near_pair_gap, check_every, threads, ahead_min);
            if (threads == 1 && check_every == 1) CHECK(near.profile().begun_ahead > 250);
            CHECK(full.profile().near_steps == 0);
            CHECK(near.profile().near_builds > near.neighbours().rebuild_count());
            CHECK(near.profile().near_steps > 150);
            CHECK(near.profile().near_steps + near.profile().near_builds == 301);
            CHECK(near.neighbours().rebuild_count() == full.neighbours().rebuild_count());
            for (const auto* other : {&full, &serial}) {
                CHECK((near.particles().x == other->particles().x));
                CHECK((near.particles().z == other->particles().z));
                CHECK((near.particles().vx == other->particles().vx));
                CHECK((near.particles().wy == other->particles().wy));
                CHECK((near.particles().fz == other->particles().fz));
                CHECK((near.pairs().history() == other->pairs().history()));
                CHECK((near.wall_history() == other->wall_history()));
            }
        }
    }
}

namespace {
/// Elastic frictionless grains in a periodic box of 9.8 D without gravity, the near list at
/// `gap` (0: off) and the profile on (the near-list tests).
Simulator<FrictionlessSpringDashpot, VerletList, PeriodicBox> near_test_box(const ParticleData& p, double gap,
                                                                           double skin, SimulationOptions o) {
    o.near_pair_gap = gap;
    o.profile = true;
    const MaterialPair elastic{2e5, 1.0, 1.0, 0.0, -1.0};
    return {p, PeriodicBox({9.8, 9.8, 9.8}), MaterialTable(1, elastic, elastic), o, VerletList(skin)};
}
/// `steps` steps of both runs side by side; each one's contact count after every step.
template <class Sim>
std::pair<std::vector<std::size_t>, std::vector<std::size_t>> contacts_side_by_side(Sim& a, Sim& b, int steps) {
    std::vector<std::size_t> ca, cb;
    for (int s = 0; s < steps; ++s) {
        a.step();
        b.step();
        ca.push_back(a.contact_count());
        cb.push_back(b.contact_count());
    }
    return {ca, cb};
}
} // namespace

TEST_CASE("the near list sees fast grains close its gap, across the periodic seam too", "[near]") {
    // Two pairs in a periodic box, without gravity: one closing at 25 sqrt(gD), one across the
    // x seam at 13, each starting 0.0035 D apart, beyond the near gap of 0.003 (left out of the
    // first near list), and a third grain drifting off at 10. The relative travel must
    // rebuild the near list in time: the contacts start at the same steps as with the full
    // test, and the runs stay the same bit for bit.
    const auto make = [](double gap) {
        ParticleData p;
        const double r = 0.5, m = sphere_mass(r, 6.0 / std::numbers::pi), start = 1.0 + 0.0035;
        p.add(1, r, m, {5.0, 5.0, 5.0}, {0.0, 0.0, 0.0});
        p.add(2, r, m, {5.0 + start, 5.0, 5.0}, {-25.0, 0.0, 0.0});
        p.add(3, r, m, {0.4, 2.0, 2.0}, {-6.5, 0.0, 0.0});
        p.add(4, r, m, {0.4 - start + 9.8, 2.0, 2.0}, {6.5, 0.0, 0.0});
        p.add(5, r, m, {5.0, 8.0, 8.0}, {0.0, 10.0, 0.0});
        return near_test_box(p, gap, 0.15, SimulationOptions{2e-5});
    };
    auto near = make(0.003), full = make(0.0);
    const auto [near_contacts, full_contacts] = contacts_side_by_side(near, full, 40);
    CHECK(near_contacts == full_contacts);
    // the first pair touches after 7 steps (5e-4 D each), the seam pair after 14 (2.6e-4 D each)
    CHECK(full_contacts[5] == 0);
    CHECK(std::count(full_contacts.begin(), full_contacts.end(), 0) < 10);
    CHECK(*std::max_element(full_contacts.begin(), full_contacts.end()) == 2);
    CHECK(near.neighbours().rebuild_count() == full.neighbours().rebuild_count());
    CHECK(near.profile().near_builds >= 3);  // the first build, and again as the gaps close
    CHECK(near.profile().near_steps > 20);
    CHECK(near.particles().x == full.particles().x);
    CHECK(near.particles().vx == full.particles().vx);
}

TEST_CASE("the near list counts every step's travel, to the step", "[near]") {
    // Two grains closing head-on from just beyond the near gap (0.003 D) at speeds of 0.2 to
    // 3 gaps per step (relative 0.0006-0.009 D a step), and a third drifting off: the contacts
    // must start at the same step as with the full test for every speed and start, and the
    // runs stay the same bit for bit. A travel one step late, or a step left out, would miss
    // the first touching step for some of them.
    const double r = 0.5, m = sphere_mass(r, 6.0 / std::numbers::pi);
    // Checks every step, never (the next begin pass runs in the end pass) and every third.
    std::size_t cases = 0;
    for (const int check_every : {1, 0, 3}) {
    std::size_t listed_steps = 0;
    for (const double speed : {30.0, 47.0, 60.0, 95.0, 150.0, 220.0, 450.0})
        for (const double start : {0.0031, 0.0035, 0.0047, 0.0059}) {
            const auto make = [&](double gap) {
                ParticleData p;
                p.add(1, r, m, {5.0, 5.0, 5.0}, {0.5 * speed, 0.0, 0.0});
                p.add(2, r, m, {5.0 + 1.0 + start, 5.0, 5.0}, {-0.5 * speed, 0.0, 0.0});
                p.add(3, r, m, {2.0, 8.0, 8.0}, {0.0, 3.0, 0.0});
                SimulationOptions o{2e-5, check_every};
                o.max_overlap_fraction = 1.0;
                return near_test_box(p, gap, 0.4, o);
            };
            auto near = make(0.003), full = make(0.0);
            const auto [near_contacts, full_contacts] = contacts_side_by_side(near, full, 12);
            INFO("checks every " << check_every << " steps, relative speed " << speed << ", start " << start);
            CHECK(near_contacts == full_contacts);
            CHECK(full_contacts.back() == 1);  // they touch within the run
            CHECK(near.particles().x == full.particles().x);
            ++cases;
            listed_steps += near.profile().near_steps;
        }
    INFO("checks every " << check_every << " steps");
    CHECK(listed_steps > 28);  // the near list was in use
    }
    CHECK(cases == 84);
}

TEST_CASE("the near list bounds the travel of steps that begin ahead, to the step", "[near][threads]") {
    // As above, where the near list takes the end pass's bound on the next drift instead of
    // the begin pass's measure: on two threads (between the steps of one run), and on one
    // thread in steps that begin ahead in their sweep (with and without the force ring).
    // Grains close head-on at 30-450 sqrt(gD) from just beyond the gap, each run of 12 steps
    // in one call (the steps after the first use the near list while the bounds allow). A
    // contact found one step late changes the trajectory: the same bits as the full test, and
    // as one thread without the near list, with every speed. The symmetric approach makes the
    // bound tight: each grain moves half the relative travel. Then again with every grain
    // carried along by a common velocity of 127 sqrt(gD) (as the flow carries the chute's):
    // twice the largest drift is then more than the gap in every step, so the near list holds
    // only on the per-axis spreads of the drifts, which that velocity leaves as they were.
    // The grains close along each axis in turn: each axis's spread counts.
    struct Setup {
        int threads;
        std::size_t ahead_min, ring_min;
    };
    const SimulationOptions defaults;
    for (const Setup setup : {Setup{2, defaults.begin_ahead_min_particles, defaults.ring_forces_min_particles},
                              Setup{1, 0, defaults.ring_forces_min_particles}, Setup{1, 0, 0}}) {
    INFO(setup.threads << " threads, ahead from " << setup.ahead_min << " grains, ring from " << setup.ring_min);
    const double r = 0.5, m = sphere_mass(r, 6.0 / std::numbers::pi);
    for (const Vec3 carried : {Vec3{}, Vec3{110.0, -50.0, 40.0}}) {
    INFO("carried at (" << carried.x << ", " << carried.y << ", " << carried.z << ")");
    std::size_t listed_steps = 0, cases = 0, ahead_steps = 0;
    for (const Vec3 along : {Vec3{1.0, 0.0, 0.0}, Vec3{0.0, 1.0, 0.0}, Vec3{0.0, 0.0, 1.0}})
    for (const int check_every : {1, 0, 3})
        for (const double speed : {30.0, 47.0, 60.0, 95.0, 150.0, 220.0, 450.0})
            for (const double start : {0.0031, 0.0035, 0.0047, 0.0059}) {
                const auto make = [&](double gap, int threads) {
                    ParticleData p;
                    const Vec3 first{5.0, 5.0, 5.0};
                    p.add(1, r, m, first, carried + 0.5 * speed * along);
                    p.add(2, r, m, first + (1.0 + start) * along, carried - 0.5 * speed * along);
                    p.add(3, r, m, {2.0, 8.0, 8.0}, carried + Vec3{0.0, 3.0, 0.0});
                    p.add(4, r, m, {8.0, 2.0, 2.0}, carried + Vec3{0.0, 0.0, 1.0});
                    SimulationOptions o{2e-5, check_every};
                    o.max_overlap_fraction = 1.0;
                    o.threads = threads;
                    o.begin_ahead_min_particles = setup.ahead_min;
                    o.ring_forces_min_particles = setup.ring_min;
                    return near_test_box(p, gap, 0.4, o);
                };
                auto near = make(0.003, setup.threads), full = make(0.0, setup.threads);
                near.run(12);
                full.run(12);
                INFO("along (" << along.x << ", " << along.y << ", " << along.z << "), checks every " << check_every
                               << " steps, relative speed " << speed << ", start " << start);
                CHECK(full.contact_count() == 1);  // they touch within the run
                CHECK(near.contact_count() == 1);
                CHECK(near.particles().x == full.particles().x);
                CHECK(near.particles().vx == full.particles().vx);
                if (setup.threads > 1) {  // (on one thread, `full` is that run)
                    auto serial = make(0.0, 1);
                    serial.run(12);
                    CHECK(near.particles().x == serial.particles().x);
                }
                ++cases;
                listed_steps += near.profile().near_steps;
                ahead_steps += near.profile().begun_ahead;
            }
    CHECK(cases == 252);
    CHECK(listed_steps > 252);  // the near list was in use
    CHECK(ahead_steps > 252);   // in steps that began ahead
    }
    }
}

TEST_CASE("the near list's gap is validated", "[near][validation]") {
    const ChuteParameters c = testing::settling_bed(4, 4, 1);
    SimulationOptions o{testing::settling_dt};
    for (const double bad : {-1e-3, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
        o.near_pair_gap = bad;
        CHECK_THROWS_WITH(make_chute_simulation(c, testing::settling_materials(), o),
                          Catch::Contains("near_pair_gap") && Catch::Contains("allowed range"));
    }
}

TEST_CASE("trajectory does not depend on the Verlet skin", "[determinism][neighbours]") {
    // the default skin was chosen for speed alone: the contact set, and the order in which
    // each particle's contributions are added, must not depend on it
    const ChuteParameters c = testing::settling_bed(6, 8, 2);
    const MaterialTable m = testing::settling_materials();
    SimulationOptions o{testing::settling_dt, 1, 50.0, 1};
    auto a = make_chute_simulation(c, m, o, 0.1);
    auto b = make_chute_simulation(c, m, o, default_verlet_skin);
    auto d = make_chute_simulation(c, m, o, 0.01);
    a.run(15000);
    b.run(15000);
    d.run(15000);
    REQUIRE(a.contact_count() > 10);
    // the lists differ (otherwise this test would show nothing)
    CHECK(a.pairs().size() > d.pairs().size());
    CHECK(a.neighbours().rebuild_count() < d.neighbours().rebuild_count());
    for (const auto* s : {&b, &d}) {
        CHECK(a.particles().x == s->particles().x);
        CHECK(a.particles().vz == s->particles().vz);
        CHECK(a.particles().wy == s->particles().wy);
        CHECK(a.wall_history() == s->wall_history());
        CHECK(a.contact_count() == s->contact_count());
    }
}

TEST_CASE("run(n) equals n single steps bit for bit (the fused begin pass changes nothing)", "[determinism]") {
    const ChuteParameters c = testing::settling_bed(6, 8, 2);
    const MaterialTable m = testing::settling_materials();
    for (int threads : {1, 2}) {
        SimulationOptions o{testing::settling_dt, 1, 50.0, threads};
        o.sort_every = 700;  // sorts and rebuilds inside the runs
        auto a = make_chute_simulation(c, m, o);
        auto b = make_chute_simulation(c, m, o);
        a.run(3000);
        for (int s = 0; s < 3000; ++s) b.step();
        CHECK(a.step_count() == b.step_count());
        check_same_state(a, b);
        // checks every 3rd step: fused and unfused steps alternate
        o.check_every = 3;
        auto d = make_chute_simulation(c, m, o);
        auto e = make_chute_simulation(c, m, o);
        d.run(1000);
        for (int s = 0; s < 1000; ++s) e.step();
        CHECK(d.particles().x == e.particles().x);
        CHECK(d.particles().wz == e.particles().wz);
    }
}

TEST_CASE("the begin pass run block by block inside the serial force pass changes nothing", "[determinism]") {
    // On one thread, a step without checks runs the next step's begin pass on each cache block
    // (1 024 grains) right after its end kick. With checks every 4th step, fused and unfused
    // steps alternate; the trajectory must equal that with checks every step (where the begin
    // pass waits for each step's verdict and runs as a pass of its own). run(n) against n
    // single steps is tested above.
    const ChuteParameters c = testing::settling_bed(16, 20, 4);
    const MaterialTable m = testing::settling_materials();
    SimulationOptions o{testing::settling_dt};
    o.sort_every = 1100;
    auto every = make_chute_simulation(c, m, o);
    REQUIRE(every.particles().size() > 2 * 1024);  // several blocks
    o.check_every = 4;
    auto fourth = make_chute_simulation(c, m, o);
    every.run(12000);  // the grains have landed: contacts with grains and walls
    fourth.run(12000);
    REQUIRE(every.contact_count() > 100);
    REQUIRE(every.wall_contact_count() > 20);
    check_same_state(fourth, every);
    CHECK(fourth.neighbours().rebuild_count() == every.neighbours().rebuild_count());
}

TEST_CASE("refresh() re-evaluates the forces without advancing the springs", "[determinism]") {
    // The springs grow by v_t dt once per step, in the step's own force evaluation. A second
    // evaluation at the same state (refresh(), or the one at construction) must leave them as
    // they are, up to the rounding of turning a spring that already lies in the tangent plane;
    // it used to add another v_t dt (about 1e-6 D here). The forces themselves do change: the
    // step evaluated the dashpots with the half-step velocities, refresh() with the current ones,
    // and so does the spring of a sliding contact (xi = -(F_t + gamma_t v_t)/k_t): mu = 10 here.
    const ChuteParameters c = testing::settling_bed(6, 8, 2);
    auto grain = paper_grain_grain(), wall = paper_grain_wall();
    grain.normal_restitution = 0.5;
    grain.friction = wall.friction = 10.0;
    auto sim = make_chute_simulation(c, MaterialTable(2, grain, wall), SimulationOptions{testing::settling_dt, 1, 50.0});
    sim.run(12000);
    REQUIRE(sim.contact_count() > 10);
    REQUIRE(sim.wall_contact_count() > 5);
    // refresh() rebuilds the neighbour list from the current positions: match springs by pair
    std::map<std::pair<std::size_t, std::size_t>, Vec3> springs;
    const auto h0 = sim.pairs().history();
    for (std::size_t k = 0; k < sim.pairs().size(); ++k)
        if (!(h0[k] == Vec3{})) springs[{sim.pairs().first[k], sim.pairs().second[k]}] = h0[k];
    const auto wall_springs = sim.wall_history();
    sim.refresh();
    double worst = 0, largest = 0;
    std::size_t found = 0, changed = 0;
    const auto h1 = sim.pairs().history();
    for (std::size_t k = 0; k < sim.pairs().size(); ++k) {
        const auto it = springs.find({sim.pairs().first[k], sim.pairs().second[k]});
        if (it == springs.end()) continue;
        ++found;
        worst = std::max(worst, norm(h1[k] - it->second));
        if (norm(h1[k] - it->second) > 1e-15) ++changed;
        largest = std::max(largest, norm(it->second));
    }
    CHECK(found == springs.size());
    REQUIRE(found >= 10);
    CHECK(largest > 1e-6);
    // a contact whose clipped normal force is zero (separating) is sliding even at mu = 10: its
    // spring follows the velocity; every other spring is unchanged (it used to change them all)
    INFO(changed << " of " << found << " springs changed, by up to " << worst);
    CHECK(changed * 4 <= found);
    double worst_wall = 0;
    for (std::size_t w = 0; w < wall_springs.size(); ++w)
        for (std::size_t i = 0; i < wall_springs[w].size(); ++i)
            worst_wall = std::max(worst_wall, norm(sim.wall_history()[w][i] - wall_springs[w][i]));
    CHECK(worst_wall < 1e-15);
}

TEST_CASE("too large an overlap and a kinetic-energy blow-up stop the run", "[checks]") {
    ChuteParameters c = ChuteParameters::monodisperse();
    c.length = 6;
    c.width = 6;
    c.hold_up = 1;
    SECTION("two grains pushed deep into each other") {
        auto sim = make_chute_simulation(c);
        auto& p = sim.particles();
        p.x[1] = p.x[0] + 0.5 * (p.radius[0] + p.radius[1]);  // overlap of ~half a diameter
        p.y[1] = p.y[0];
        p.z[1] = p.z[0];
        CHECK_THROWS_WITH(sim.refresh(), Catch::Contains("overlap too large") &&
                                             Catch::Contains(fmt::format("id {}", p.id[0])) &&
                                             Catch::Contains("max_overlap_fraction = 0.1"));
    }
    SECTION("grain driven into the floor") {
        auto sim = make_chute_simulation(c);
        // the lowest grain (nothing below it), pushed into the floor
        auto& z = sim.particles().z;
        const auto low = static_cast<std::size_t>(std::min_element(z.begin(), z.end()) - z.begin());
        z[low] = 0.3 * sim.particles().radius[low];
        CHECK_THROWS_WITH(sim.refresh(), Catch::Contains("overlap too large") && Catch::Contains("floor z = 0") &&
                                             Catch::Contains(fmt::format("particle id {}", sim.particles().id[low])));
    }
    SECTION("kinetic energy jumps") {
        auto sim = make_chute_simulation(c);
        sim.run(5);
        for (auto& v : sim.particles().vz) v += 20.0;  // E_kin grows ~17x in one step
        CHECK_THROWS_WITH(sim.step(), Catch::Contains("kinetic-energy blow-up") && Catch::Contains("step 6"));
    }
    SECTION("a fault inside run() leaves the state of the faulty step (no fused begin pass)") {
        auto a = make_chute_simulation(c);
        auto b = make_chute_simulation(c);
        auto& z = a.particles().z;
        const auto low = static_cast<std::size_t>(std::min_element(z.begin(), z.end()) - z.begin());
        a.particles().vz[low] = b.particles().vz[low] = -300.0;  // into the floor within a few steps
        a.refresh();
        b.refresh();
        CHECK_THROWS_WITH(a.run(100), Catch::Contains("overlap too large") && Catch::Contains("floor z = 0"));
        bool thrown = false;
        for (int s = 0; s < 100 && !thrown; ++s) {
            try { b.step(); } catch (const simulation_error&) { thrown = true; }
        }
        REQUIRE(thrown);
        CHECK(a.step_count() == b.step_count());
        CHECK(a.particles().z == b.particles().z);
        // the run's failing step had given the next step's half kick and seed (its end pass)
        CHECK(check_fault_kicked_ahead(a, b, a.time_step(), true) > 0);
    }
    SECTION("an escape inside run() is reported at its own step, as step by step") {
        // one grain flying at the side wall y = 0: 0.6 D from it after the first drift, through
        // it (y = -1.8) after the second. In run() the second drift runs in the force pass of
        // step 1, after step 1 passed its checks; it must not be charged to step 1.
        ParticleData p;
        p.add(1, 0.5, 1.0, {3.0, 3.0, 2.0}, {0.0, -1.2e5, 0.0});
        const ChuteBoundary box(6, 6, 0);
        const MaterialTable m(1, paper_grain_grain(), paper_grain_wall());
        p.add(2, 0.5, 1.0, {1.0, 4.0, 2.0});  // a second grain at rest: a chunk per thread
        for (int threads : {1, 2}) {
            SimulationOptions o;
            o.threads = threads;
            Simulator<LinearSpringDashpot, VerletList, ChuteBoundary> a(p, box, m, o);
            Simulator<LinearSpringDashpot, VerletList, ChuteBoundary> b(p, box, m, o);
            std::string in_run, stepwise;
            try { a.run(5); } catch (const simulation_error& e) { in_run = e.what(); }
            for (int s = 0; s < 5 && stepwise.empty(); ++s) {
                try { b.step(); } catch (const simulation_error& e) { stepwise = e.what(); }
            }
            INFO("threads " << threads);
            CHECK_THAT(in_run, Catch::Contains("escaped through the side wall y = 0") && Catch::Contains("at step 2"));
            CHECK(in_run == stepwise);
            CHECK(a.particles().y == b.particles().y);
        }
    }
    SECTION("a normal flow trips nothing") {
        auto sim = make_chute_simulation(c);
        CHECK_NOTHROW(sim.run(20000));
    }
}

TEST_CASE("restore continues bit-identically to an uninterrupted run", "[restart]") {
    // a bed settling on a 10 deg incline, so that many contacts (and springs) are active
    const ChuteParameters c = testing::settling_bed(6, 6, 2);
    const MaterialTable m = testing::settling_materials();
    const SimulationOptions o{testing::settling_dt};
    auto a = make_chute_simulation(c, m, o);
    a.run(12000);
    // snapshot, as a checkpoint would save it
    const ParticleData p = a.particles();
    const PairList pairs = a.pairs();
    const auto walls = a.wall_history();
    const auto step = a.step_count();
    const double time = a.time();
    REQUIRE(a.contact_count() > 10);
    a.run(5000);
    auto b = make_chute_simulation(c, m, o);  // a fresh simulator, other state
    b.restore(p, pairs, walls, step, time);
    b.run(5000);
    CHECK(b.step_count() == a.step_count());
    CHECK(b.time() == a.time());
    CHECK(b.particles().x == a.particles().x);
    CHECK(b.particles().vx == a.particles().vx);
    CHECK(b.particles().wz == a.particles().wz);
    CHECK(b.wall_history() == a.wall_history());
    ParticleData wrong = p;
    wrong.x.pop_back();
    CHECK_THROWS(b.restore(p, pairs, {}, step, time));
}

TEST_CASE("a restore after a fault starts from the restored velocities, not the fault's half kick", "[restart][checks]") {
    // A run that fails a check leaves its velocities with the next step's half kick given (the
    // fault tests); the simulator knows that its next begin pass must only drift. A restore
    // brings velocities of their own: the next step must kick them, on one thread and on two.
    const ChuteParameters c = testing::settling_bed(6, 8, 2);
    const MaterialTable m = testing::settling_materials();
    for (const int threads : {1, 2}) {
        INFO(threads << " threads");
        SimulationOptions o{testing::settling_dt};
        o.max_overlap_fraction = 0.001;  // the bed's settling passes it after > 1 000 steps
        o.threads = threads;
        auto a = make_chute_simulation(c, m, o);
        const ParticleData p = a.particles();
        const PairList pairs = a.pairs();
        const auto walls = a.wall_history();
        const auto step = a.step_count();
        const double time = a.time();
        CHECK_THROWS_AS(a.run(30000), simulation_error);
        REQUIRE(a.step_count() > 1000);
        a.restore(p, pairs, walls, step, time);
        a.run(300);
        auto b = make_chute_simulation(c, m, o);
        b.run(300);
        CHECK(a.step_count() == b.step_count());
        check_same_state(a, b);
        CHECK(a.particles().wy == b.particles().wy);
    }
}

