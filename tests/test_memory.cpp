// Memory per particle on the shared flowing state (issue 5: at most 300 bytes per particle,
// neighbour list and contact history included), counted from the capacities of every array
// the simulator holds between steps: particles, pair list with its springs, wall springs,
// Verlet reference positions, the cell list's kept build buffers, per-thread scratch.
#include <catch2/catch.hpp>

#include <string>

#include <granular/bench_state.hpp>
#include <granular/chute.hpp>

#include "../benchmarks/chute_cell.hpp"

using namespace granular;

TEST_CASE("memory on the shared chute state is at most 300 bytes per particle", "[memory]") {
    const std::string path = std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt";
    for (const int threads : {1, 2}) {
        auto setup = setup_from_state_file(path);
        const auto n = static_cast<double>(setup.state.particles.size());
        SimulationOptions o;
        o.time_step = 2e-5;
        o.threads = threads;
        ChuteSimulation sim(std::move(setup.state.particles), ChuteBoundary(setup.length, setup.width, setup.angle),
                            setup.materials, o, VerletList());
        sim.run(600);  // several rebuilds (one every ~125 steps): the buffers have their working size
        REQUIRE(sim.neighbours().rebuild_count() >= 3);
        const double per_particle = static_cast<double>(sim.memory_bytes()) / n;
        INFO("threads " << threads << ": " << per_particle << " bytes per particle, pair list "
                        << static_cast<double>(sim.pairs().memory_bytes()) / n);
        CHECK(per_particle <= 300.0);
        // the springs are stored for the touching pairs only: far fewer than the list's pairs
        CHECK(sim.pairs().spring_count() == sim.contact_count());
        CHECK(10 * sim.pairs().spring_count() < sim.pairs().size());
        // and at least the particle arrays (19 doubles, an int and an id) are counted
        CHECK(per_particle > 19 * 8 + 4 + 8);
    }
}

TEST_CASE("memory on a short cell of the shared state is at most 300 bytes per particle", "[memory]") {
    // The state cut to an eighth of its length (859 grains, as bench_scaling's smallest size):
    // the fixed parts (per-thread scratch, the grid's per-part buffers) weigh most here. Two
    // threads held 280-301 B per particle here while the grid's buffers were per thread.
    const std::string path = std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt";
    for (const int threads : {1, 2}) {
        const auto setup = setup_from_state_file(path);
        ParticleData p = bench::resize_cell(setup.state.particles, setup.length, 0.125);
        const auto n = static_cast<double>(p.size());
        REQUIRE(p.size() == 859);
        SimulationOptions o;
        o.time_step = 2e-5;
        o.threads = threads;
        ChuteSimulation sim(std::move(p), ChuteBoundary(0.125 * setup.length, setup.width, setup.angle), setup.materials,
                            o, VerletList());
        sim.run(3000);
        REQUIRE(sim.neighbours().rebuild_count() >= 10);
        const double per_particle = static_cast<double>(sim.memory_bytes()) / n;
        INFO("threads " << threads << ": " << per_particle << " bytes per particle");
        CHECK(per_particle <= 300.0);
    }
}
