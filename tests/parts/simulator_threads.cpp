// The second translation unit of test_simulator (its heavier half, compiled beside the first):
// threads, steps that begin ahead in the force sweep, the fused passes and the force ring, each
// against the serial or straightforward run, bit for bit.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include <granular/bench_state.hpp>
#include <granular/chute.hpp>

#include "../../benchmarks/chute_cell.hpp"
#include "../support/settling_bed.hpp"
#include "../support/simulator_checks.hpp"

using namespace granular;

using testing::check_fault_kicked_ahead;
using testing::check_same_state;
using testing::full_team;

TEST_CASE("threads give the serial bits across the restart of their progress tokens", "[determinism][threads]") {
    // The threaded step's progress flags hold (step token << 32 | count): the tokens start again
    // from 1, with every flag reset, before they would wrap (a region takes a token per step it
    // may run). Start two threads 150 tokens before the limit: of 400 steps of the shared
    // flowing state (three rebuilds), run 100 at a time, the second 100 would pass it.
    auto setup = setup_from_state_file(std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt");
    auto make = [&setup](int threads) {
        SimulationOptions o;
        o.time_step = 2e-5;
        o.threads = threads;
        return ChuteSimulation(setup.state.particles, ChuteBoundary(setup.length, setup.width, setup.angle),
                               setup.materials, o, VerletList(testing::rebuilding_skin));
    };
    auto a = make(1);
    auto b = make(2);
    b.progress_tokens() = ProgressTokens(ProgressFlag::max_token - 150);
    for (int k = 0; k < 4; ++k) {
        a.run(100);
        b.run(100);
    }
    REQUIRE(a.neighbours().rebuild_count() >= 3);
    CHECK(b.progress_tokens().restarts() == 1);
    CHECK(b.progress_tokens().used() <= 300);
    check_same_state(a, b);
}

TEST_CASE("two threads give the serial bits in every one of many short runs", "[determinism][threads]") {
    // A race between the threads shows in a few runs of a hundred, not in every run: 324ceed
    // (a chunk's check sums reset while thread 0 could still read them for the kinetic energy
    // it keeps) failed 1-18 of 100 runs of these 2 000 steps with a false "kinetic-energy
    // blow-up" or other bits. 150 runs of a short periodic cell (859 grains, cut from the shared
    // flowing state), each from the same start, against the serial run.
    auto setup = setup_from_state_file(std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt");
    const ParticleData cell = bench::resize_cell(setup.state.particles, setup.length, 0.125);
    auto make = [&](int threads) {
        SimulationOptions o;
        o.time_step = 2e-5;
        o.threads = threads;
        return ChuteSimulation(cell, ChuteBoundary(setup.length * 0.125, setup.width, setup.angle), setup.materials,
                               o, VerletList(testing::rebuilding_skin));
    };
    constexpr std::size_t steps = 2000;
    auto a = make(1);
    a.run(steps);
    REQUIRE(a.contact_count() > 20);
    int failed = 0, thrown = 0;
    for (int r = 0; r < 150; ++r) {
        auto b = make(2);
        try {
            b.run(steps);
            if (b.particles().x != a.particles().x || b.particles().wz != a.particles().wz ||
                b.pairs().history() != a.pairs().history())
                ++failed;
        } catch (const std::exception& e) {
            ++thrown;
            WARN("run " << r << ": " << e.what());
        }
    }
    CHECK(failed == 0);
    CHECK(thrown == 0);
}

TEST_CASE("a fault between two rebuilds of a threaded run is reported at its own step", "[checks][threads]") {
    // On threads, the steps between two neighbour rebuilds run in one parallel region; a check
    // that fails there must stop the run at that step with the state of that step, exactly as
    // step by step. A settling bed with a tight overlap bound: a grain's overlap creeps past it
    // while the grains barely move (no rebuild for many steps).
    const ChuteParameters c = testing::settling_bed(6, 8, 2);
    const MaterialTable m = testing::settling_materials();
    SimulationOptions o{testing::settling_dt, 1, 50.0, 2};
    o.max_overlap_fraction = 0.001;
    o.profile = true;
    auto a = make_chute_simulation(c, m, o);
    auto b = make_chute_simulation(c, m, o);
    std::string in_run, stepwise;
    try { a.run(30000); } catch (const simulation_error& e) { in_run = e.what(); }
    std::vector<std::size_t> rebuilds_before;  // rebuild count before each step
    for (int s = 0; s < 30000 && stepwise.empty(); ++s) {
        rebuilds_before.push_back(b.neighbours().rebuild_count());
        try { b.step(); } catch (const simulation_error& e) { stepwise = e.what(); }
    }
    INFO(in_run);
    // neither the failing step nor the one before rebuilt: in run() the failing step was one
    // that the threads went on with inside the parallel region
    REQUIRE(rebuilds_before.size() >= 2);
    CHECK(b.neighbours().rebuild_count() == rebuilds_before[rebuilds_before.size() - 2]);
    REQUIRE_THAT(in_run, Catch::Contains("overlap too large"));
    CHECK(in_run == stepwise);
    CHECK(a.step_count() == b.step_count());
    CHECK(a.step_count() > 1000);  // well into the run, after many steps without a rebuild
    // the failing step's end pass had given the next step's half kick and seed (with a full
    // team: one chunk per thread; a smaller team's end pass leaves the velocities as they are)
    if (full_team(2)) CHECK(check_fault_kicked_ahead(a, b, testing::settling_dt, true) > b.particles().size() / 2);
    else check_same_state(a, b);
    // run() went on from step to step inside the parallel region (the barrier between them)
    CHECK(a.profile().begin_wait > 0.0);
    CHECK(b.profile().begin_wait == 0.0);
}

namespace {
/// The shared flowing state repeated `copies` times along x (ids renumbered): a longer cell at
/// the same width and hold-up, so x is the slowest axis of the spatial sort.
ChuteSimulation long_flowing_cell(int copies, SimulationOptions o) {
    auto setup = setup_from_state_file(std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt");
    const ParticleData& p = setup.state.particles;
    ParticleData out;
    std::int64_t id = 1;
    for (int c = 0; c < copies; ++c)
        for (std::size_t i = 0; i < p.size(); ++i) {
            Vec3 x = p.position(i);
            x.x += c * setup.length;
            out.add(id++, p.radius[i], p.mass[i], x, p.velocity(i), p.angular_velocity(i), p.species[i]);
        }
    return ChuteSimulation(std::move(out), ChuteBoundary(copies * setup.length, setup.width, setup.angle),
                           setup.materials, o, VerletList(testing::rebuilding_skin));
}
} // namespace

TEST_CASE("the begin pass run ahead in the force sweep changes nothing, across a periodic seam too",
          "[determinism][threads]") {
    // Three copies of the shared state along x (27 501 grains, L = 60 > W = 40): the sort's
    // slowest axis is the periodic x, so the first rows read grains at the far end of the
    // arrays, across the seam (the ahead begin does those first). Default options run the
    // ahead begin here, on one thread and on threads (each chunk ahead of its own rows, waiting
    // for the next chunk's progress where its rows read it); against them: one and two threads
    // without it. Sorts and rebuilds fall inside the run (no ahead begin across them).
    SimulationOptions o;
    o.time_step = 2e-5;
    o.sort_every = 150;
    o.profile = true;
    auto ahead = long_flowing_cell(3, o);
    REQUIRE(ahead.particles().size() >= o.begin_ahead_min_particles);
    o.threads = 2;
    auto threaded = long_flowing_cell(3, o);
    o.threads = 3;
    auto three = long_flowing_cell(3, o);
    o.begin_ahead_min_particles = o.threads_begin_ahead_min_particles = std::numeric_limits<std::size_t>::max();
    o.threads = 1;
    auto separate = long_flowing_cell(3, o);
    o.threads = 2;
    auto threaded_separate = long_flowing_cell(3, o);
    for (auto* sim : {&ahead, &threaded, &three, &separate, &threaded_separate}) sim->run(320);
    REQUIRE(ahead.neighbours().rebuild_count() >= 3);
    CHECK(ahead.profile().begun_ahead > 250);
    CHECK(threaded.profile().begun_ahead > 250);
    CHECK(three.profile().begun_ahead > 250);
    CHECK(separate.profile().begun_ahead == 0);
    CHECK(threaded_separate.profile().begun_ahead == 0);
    // the forces in the ring by default at this size (the tail across the seam in slots of
    // its own), against none without the ahead begin
    CHECK(ahead.profile().ring_steps > 250);
    CHECK(separate.profile().ring_steps == 0);
    CHECK(threaded_separate.profile().ring_steps == 0);
    // with a full team, the post-pair phase runs without a barrier here too: the last chunk's
    // grains across the seam (a tail of waiting grains) are finished by its own thread
#ifdef _OPENMP
    if (omp_get_thread_limit() >= 3) {
        CHECK(threaded.profile().ring_steps > 250);
        CHECK(three.profile().ring_steps > 250);
        CHECK(threaded.profile().post_without_barrier > 250);
        CHECK(three.profile().post_without_barrier > 250);
        CHECK(threaded_separate.profile().post_without_barrier > 250);
    }
#endif
    for (const auto* b : {&separate, &threaded, &three, &threaded_separate}) {
        CHECK(ahead.neighbours().rebuild_count() == b->neighbours().rebuild_count());
        check_same_state(ahead, *b);
        CHECK((ahead.particles().vx == b->particles().vx));
        CHECK((ahead.particles().tz == b->particles().tz));
    }
}

namespace {
// The paper's integrator and the chute without their per-grain forms (begin_particle,
// wrap_particle): a simulator built on them runs its begin and end passes as separate ranged
// loops per policy, the straightforward reference for the fused per-grain passes.
struct RangedOnlyVerlet {
    static constexpr int order = VelocityVerlet::order;
    VelocityVerlet v;
    void begin_step(ParticleData& p, double dt) const noexcept { v.begin_step(p, dt); }
    void end_step(ParticleData& p, double dt) const noexcept { v.end_step(p, dt); }
    void begin_step(ParticleData& p, double dt, std::size_t b, std::size_t e) const noexcept { v.begin_step(p, dt, b, e); }
    void end_step(ParticleData& p, double dt, std::size_t b, std::size_t e) const noexcept { v.end_step(p, dt, b, e); }
    double end_step_drift2(ParticleData& p, double dt, std::size_t b, std::size_t e) const noexcept {
        return v.end_step_drift2(p, dt, b, e);
    }
};
struct RangedOnlyChute {
    ChuteBoundary chute;
    [[nodiscard]] Domain domain() const noexcept { return chute.domain(); }
    [[nodiscard]] Vec3 gravity() const noexcept { return chute.gravity(); }
    [[nodiscard]] std::span<const Wall> walls() const noexcept { return chute.walls(); }
    void wrap(ParticleData& p) const noexcept { chute.wrap(p); }
    void wrap(ParticleData& p, std::size_t b, std::size_t e) const noexcept { chute.wrap(p, b, e); }
};
static_assert(DriftBoundIntegrator<RangedOnlyVerlet> && !PointwiseIntegrator<RangedOnlyVerlet>);
static_assert(RangedBoundary<RangedOnlyChute> && !PointwiseBoundary<RangedOnlyChute>);
using SeparateLoopsChute = Simulator<LinearSpringDashpot, VerletList, RangedOnlyChute, RangedOnlyVerlet>;
} // namespace

TEST_CASE("the fused per-grain begin and end passes give the separate loops' trajectory", "[determinism]") {
    // The shared flowing state over three rebuilds: the default chute simulation (kick, drift,
    // wrap, rebuild test, sums and body force in one loop per block; kick, check sums and the
    // next drift's bound in another) against the same policies as separate ranged loops; on
    // one thread and on two, each also with the begin pass ahead in the sweep.
    auto setup = setup_from_state_file(std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt");
    for (const int threads : {1, 2}) {
        for (const std::size_t ahead_from : {std::numeric_limits<std::size_t>::max(), std::size_t{0}}) {
            INFO(threads << " threads, begin ahead from " << ahead_from);
            SimulationOptions o;
            o.time_step = 2e-5;
            o.threads = threads;
            o.begin_ahead_min_particles = o.threads_begin_ahead_min_particles = ahead_from;
            o.profile = true;
            ChuteSimulation fused(setup.state.particles, ChuteBoundary(setup.length, setup.width, setup.angle),
                                  setup.materials, o, VerletList(testing::rebuilding_skin));
            SeparateLoopsChute separate(setup.state.particles,
                                        RangedOnlyChute{ChuteBoundary(setup.length, setup.width, setup.angle)},
                                        setup.materials, o, VerletList(testing::rebuilding_skin));
            fused.run(400);
            separate.run(400);
            REQUIRE(fused.neighbours().rebuild_count() >= 3);
            CHECK(fused.neighbours().rebuild_count() == separate.neighbours().rebuild_count());
            CHECK(fused.profile().begun_ahead == separate.profile().begun_ahead);
            if (ahead_from == 0) CHECK(fused.profile().begun_ahead > 300);
            CHECK((fused.particles().x == separate.particles().x));
            CHECK((fused.particles().y == separate.particles().y));
            CHECK((fused.particles().vx == separate.particles().vx));
            CHECK((fused.particles().vz == separate.particles().vz));
            CHECK((fused.particles().wy == separate.particles().wy));
            CHECK((fused.particles().fz == separate.particles().fz));
            CHECK((fused.particles().tx == separate.particles().tx));
            CHECK((fused.pairs().history() == separate.pairs().history()));
            CHECK((fused.wall_history() == separate.wall_history()));
        }
    }
}

TEST_CASE("forces kept only in the ring give the serial bits", "[determinism][threads]") {
    // The shared flowing state with the begin pass ahead and the force ring forced on (both
    // below their default sizes here): between two steps of one run a grain's forces live only
    // from its begin pass to its end kick, and it gets the next step's kick right after its end
    // kick. On one thread; on two and three (each chunk's ring, its head and tail in slots of
    // their own). Against them: one thread without either (the forces in arrays of N, the
    // begin pass on its own) and two threads without the ring: the same bits after 400 steps
    // over three rebuilds, also when the run is cut into pieces (the last step of each run
    // keeps its forces in the particle arrays, and the next run's first step kicks with them).
    const auto make = [](int threads, bool ring) {
        SimulationOptions o;
        o.time_step = 2e-5;
        o.threads = threads;
        o.profile = true;
        if (ring) o.begin_ahead_min_particles = o.ring_forces_min_particles = 0;
        return long_flowing_cell(1, o);
    };
    auto ring = make(1, true), pieces = make(1, true), plain = make(1, false), two = make(2, false);
    auto two_ring = make(2, true), three_ring = make(3, true), two_pieces = make(2, true);
    for (auto* sim : {&ring, &plain, &two, &two_ring, &three_ring}) sim->run(400);
    for (auto* sim : {&pieces, &two_pieces}) {
        sim->run(137);
        sim->step();
        sim->run(262);
    }
    REQUIRE(ring.neighbours().rebuild_count() >= 3);
    CHECK(ring.profile().ring_steps > 300);
    CHECK(pieces.profile().ring_steps > 300);
    CHECK(plain.profile().ring_steps == 0);
    CHECK(two.profile().ring_steps == 0);
#ifdef _OPENMP
    // threads ring only with a full team (one chunk per thread)
    if (omp_get_thread_limit() >= 3) {
        CHECK(two_ring.profile().ring_steps > 300);
        CHECK(three_ring.profile().ring_steps > 300);
        CHECK(two_pieces.profile().ring_steps > 300);
    }
#endif
    for (const auto* b : {&plain, &two, &pieces, &two_ring, &three_ring, &two_pieces}) {
        check_same_state(ring, *b);
        CHECK((ring.particles().vx == b->particles().vx));
        CHECK((ring.particles().wz == b->particles().wz));
        CHECK((ring.particles().fz == b->particles().fz));
        CHECK((ring.particles().tx == b->particles().tx));
    }
}

TEST_CASE("a fault in a run with the begin pass ahead is reported at its own step", "[checks]") {
    // As for threads above: the failing step of run() and of single steps give the same
    // message, step and positions, with the ahead begin forced on (a settling bed), on one
    // thread and on two; the failing step has given each grain the next step's half kick with
    // its forces already: v = v_single + dt/2 F/m and w = w_single + dt/2 T/I, to the bit.
    // Without the force ring it has also set the next evaluation's seed F = m g, T = 0 in the
    // particle arrays (with the ring the seed goes to the ring).
    const ChuteParameters c = testing::settling_bed(6, 8, 2);
    const MaterialTable m = testing::settling_materials();
    for (const bool ring : {false, true})
        for (const int threads : {1, 2}) {
            INFO(threads << " threads, ring " << ring);
            SimulationOptions o{testing::settling_dt};
            o.max_overlap_fraction = 0.001;
            o.begin_ahead_min_particles = 0;
            if (ring) o.ring_forces_min_particles = 0;
            o.threads = threads;
            o.profile = true;
            auto a = make_chute_simulation(c, m, o);
            auto b = make_chute_simulation(c, m, o);
            std::string in_run, stepwise;
            try { a.run(30000); } catch (const simulation_error& e) { in_run = e.what(); }
            for (int s = 0; s < 30000 && stepwise.empty(); ++s) {
                try { b.step(); } catch (const simulation_error& e) { stepwise = e.what(); }
            }
            INFO(in_run);
            REQUIRE_THAT(in_run, Catch::Contains("overlap too large"));
            CHECK(a.profile().begun_ahead > 1000);  // the steps before the fault began ahead
            CHECK(b.profile().begun_ahead == 0);    // single steps never do
            CHECK(b.profile().ring_steps == 0);
            CHECK(in_run == stepwise);
            CHECK(a.step_count() == b.step_count());
            const bool whole = full_team(threads);
            const bool ringed = ring && whole;  // threads ring only with a full team
            if (ringed) CHECK(a.profile().ring_steps > 1000);  // the steps before the fault kept their forces in the ring
            else CHECK(a.profile().ring_steps == 0);
            if (!whole) {  // a smaller team than chunks: the end pass leaves the velocities as they are
                check_same_state(a, b);
                continue;
            }
            // the kick is there (gravity alone gives every grain one); the seed where no ring held the forces
            CHECK(check_fault_kicked_ahead(a, b, testing::settling_dt, !ringed) > b.particles().size() / 2);
        }
}
