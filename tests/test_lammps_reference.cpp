// The whole engine against LAMMPS (issue 5). From the shared flowing state (9 167 grains,
// made with LAMMPS), the simulator with LAMMPS's own form of the contact law
// (LammpsHookeHistory: gran/hooke/history and fix wall/gran hooke/history, dampflag 1) must
// reproduce LAMMPS's trajectory statistics to round-off: kinetic energies, mean v_x and the
// centre-of-mass height after 100 and 1 000 steps of dt = 2e-5.
//
// The reference numbers were printed by LAMMPS (Debian package lammps, version
// "29 Sep 2021 - Update 2", one MPI rank), with the input written by
//   benchmarks/lammps/run_lammps.sh --steps 1000
// (benchmarks/lammps/state_to_lammps.py: thermo every 100 steps, %.15g). A two-rank run of LAMMPS
// differs from the one-rank run in the 15th digit; the tolerance 1e-12 leaves room for that and
// for the order of the sums, and nothing else: the paper's law (normal force clipped at zero,
// spring turned rather than projected) already differs by 5e-7 (translational) and 4e-5
// (rotational kinetic energy) after 100 steps.
#include <catch2/catch.hpp>

#include <fstream>

#include <granular/bench_state.hpp>

using namespace granular;

namespace {

struct LammpsRow {
    std::size_t step;
    double kinetic_translational, kinetic_rotational, mean_vx, com_height;
};

// LAMMPS thermo: step, c_trans (compute ke), c_rot (compute erotate/sphere), vcm(all,x), c_com[3]
constexpr LammpsRow lammps_rows[] = {
    {0, 430593.404314156, 2547.14893973802, 9.49196645814056, 5.79316659884032},
    {100, 430653.647170882, 2539.80824685821, 9.49261590102834, 5.79320539461716},
    {1000, 430961.981417895, 2606.73732109821, 9.4952252171754, 5.79354404522855},
};

const std::string state_path = std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt";

template <class Law>
using StateSimulation = Simulator<Law, VerletList, ChuteBoundary>;

template <class Law>
StateSimulation<Law> from_shared_state(int threads) {
    auto setup = setup_from_state_file(state_path);
    SimulationOptions o;
    o.time_step = 2e-5;
    o.threads = threads;
    return StateSimulation<Law>(std::move(setup.state.particles),
                                ChuteBoundary(setup.length, setup.width, setup.angle), setup.materials, o,
                                VerletList(0.1));
}

void check_row(const ParticleData& p, const LammpsRow& row, double tolerance) {
    const FlowObservables o = measure_flow(p, 20.0);
    INFO("step " << row.step);
    CHECK(o.kinetic_translational == Approx(row.kinetic_translational).epsilon(tolerance));
    CHECK(o.kinetic_rotational == Approx(row.kinetic_rotational).epsilon(tolerance));
    CHECK(o.mean_vx == Approx(row.mean_vx).epsilon(tolerance));
    CHECK(o.com_height == Approx(row.com_height).epsilon(tolerance));
}

} // namespace

TEST_CASE("LAMMPS gran/hooke/history from the shared state: same statistics to 1e-12 after 1000 steps",
          "[lammps][reference]") {
    if (!std::ifstream(state_path)) { WARN("shared bench state not found: " << state_path); return; }
    for (int threads : {1, 2}) {
        INFO("threads " << threads);
        auto sim = from_shared_state<LammpsHookeHistory>(threads);
        check_row(sim.particles(), lammps_rows[0], 1e-14);
        sim.run(100);
        check_row(sim.particles(), lammps_rows[1], 1e-12);
        sim.run(900);
        check_row(sim.particles(), lammps_rows[2], 1e-12);
    }
}

TEST_CASE("the paper's law differs from LAMMPS's form only by clipping and spring turning", "[lammps][reference]") {
    // Same engine, the paper's law: after 100 steps the statistics stay within 1e-5 of LAMMPS
    // (the laws differ only at the end of contacts and in how the spring follows the contact)
    // but not within 1e-9: the comparison above does resolve the law.
    if (!std::ifstream(state_path)) { WARN("shared bench state not found: " << state_path); return; }
    auto sim = from_shared_state<LinearSpringDashpot>(1);
    sim.run(100);
    const FlowObservables o = measure_flow(sim.particles(), 20.0);
    const LammpsRow& row = lammps_rows[1];
    CHECK(o.kinetic_translational == Approx(row.kinetic_translational).epsilon(1e-5));
    CHECK(o.kinetic_rotational == Approx(row.kinetic_rotational).epsilon(1e-4));
    CHECK(std::abs(o.kinetic_rotational / row.kinetic_rotational - 1.0) > 1e-9);
}
