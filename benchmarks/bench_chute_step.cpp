// Whole-step throughput on a flowing chute state (issue 5 interface):
//   bench_chute_step --state FILE --steps N --threads T --dt DT [--length-factor F]
// loads the state, takes the contact law parameters and geometry from its header, runs N
// steps and prints timings; the last line is "particle-steps/s: <number>". With
// --length-factor the cell is cut or repeated along the flow to F times its length (at the
// same hold-up), e.g. 0.5 for about as many grains as one thread's chunk of a 2-thread run.
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <granular/bench_state.hpp>
#include <granular/observables.hpp>

#include "chute_cell.hpp"
#ifdef _OPENMP
#include <omp.h>
#endif

namespace {

struct BenchOptions {
    std::string state;
    std::size_t steps;
    int threads;
    double dt, skin, length_factor;
    int check_every;
    bool profile, report;
    std::size_t begin_ahead_min, ring_min;
    double near_gap;
};

template <class Simulation>
void run_benchmark(const BenchOptions& opt) {
    const auto& [state, steps, threads, dt, skin, length_factor, check_every, profile, report, begin_ahead_min, ring_min,
                  near_gap] = opt;
    auto setup = granular::setup_from_state_file(state);
    if (length_factor > 1.0 && length_factor != std::round(length_factor))
        throw std::invalid_argument(fmt::format(
            "--length-factor = {} is not allowed: a longer cell is whole copies, so use a factor < 1 or a whole number",
            length_factor));
    if (length_factor != 1.0) {
        setup.state.particles = granular::bench::resize_cell(setup.state.particles, setup.length, length_factor);
        setup.length *= length_factor;
    }
    const std::size_t n = setup.state.particles.size();
    Simulation sim(std::move(setup.state.particles),
                                  granular::ChuteBoundary(setup.length, setup.width, setup.angle), setup.materials,
                                  [&] {
                                      granular::SimulationOptions o;
                                      o.time_step = dt;
                                      o.threads = threads;
                                      o.profile = profile;
                                      o.check_every = check_every;
                                      o.begin_ahead_min_particles = begin_ahead_min;
                                      o.ring_forces_min_particles = ring_min;
                                      o.near_pair_gap = near_gap;
                                      return o;
                                  }(),
                                  granular::VerletList(skin));
    auto print_report = [&](const char* when) {
        const granular::FlowObservables o = granular::measure_flow(sim.particles(), setup.length);
        fmt::print("{} (step {}): E_translational {:.15g}  E_rotational {:.15g}  mean_vx {:.15g}  com_z {:.15g}\n",
                   when, sim.step_count(), o.kinetic_translational, o.kinetic_rotational, o.mean_vx, o.com_height);
    };
    if (report) print_report("report before");
    sim.reset_profile();
    const granular::ListBuildTimes builds0 = sim.neighbours().build_times();
    const std::size_t rebuilds0 = sim.neighbours().rebuild_count();
    const auto t0 = std::chrono::steady_clock::now();
    sim.run(steps);
    const auto t1 = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(t1 - t0).count();
    if (report) print_report("report after");
    fmt::print("state: {} ({} particles, L = {}, W = {}, theta = {})\n", state, n, setup.length, setup.width,
               setup.angle);
    fmt::print("threads: {}  steps: {}  dt: {:g}  skin: {:g}  checks every {} steps\n", threads, steps, dt, skin,
               check_every);
    fmt::print("contacts (last step): {} particle-particle, {} wall; {} pairs in the neighbour list\n",
               sim.contact_count(), sim.wall_contact_count(), sim.pairs().size());
    fmt::print("neighbour-list rebuilds: {} (every {:.1f} steps)\n", sim.neighbours().rebuild_count() - rebuilds0,
               static_cast<double>(steps) / static_cast<double>(std::max<std::size_t>(1, sim.neighbours().rebuild_count() - rebuilds0)));
    if (profile) {
        const granular::StepProfile& q = sim.profile();
        const double per = 1e6 / static_cast<double>(q.steps);
        fmt::print("profile (us per step, thread 0; {} rebuilds; {} steps began ahead in their force sweep, {} kept "
                   "their forces in the ring; near list: {} builds, {} steps on it):\n",
                   q.rebuilds, q.begun_ahead, q.ring_steps, q.near_builds, q.near_steps);
        const std::pair<const char*, double> rows[] = {
            {"begin pass (kick, drift, wrap, rebuild test)", q.begin_pass},
            {"spatial sort", q.sort},
            {"neighbour rebuild (+ wall lists, chunks)", q.neighbour_build},
            {"neighbour update without rebuild", q.neighbour_check},
            {"pairs (touch test + contact kernel)", q.pairs},
            {"wait for the other threads", q.pair_wait},
            {"adding recorded pair forces", q.pair_records},
            {"wall contacts", q.walls},
            {"end pass (kick, check sums)", q.end_pass},
            {"wait for the other threads (end pass)", q.end_wait},
            {"wait for the other threads (begin pass)", q.begin_wait},
            {"checks", q.checks}};
        for (const auto& [name, t] : rows)
            fmt::print("  {:<46} {:8.2f}  {:5.1f} %\n", name, t * per, 100.0 * t / q.total());
        if (q.rebuilds > 0) {
            const double at = 1e6 / static_cast<double>(q.rebuilds);
            fmt::print("per rebuild (us): list {:.1f}, wall lists {:.1f}, chunks {:.1f}, begin order {:.1f}\n",
                       q.rebuild_list * at, q.rebuild_walls * at, q.rebuild_chunks * at, q.rebuild_begin_order * at);
            {
                const auto b = sim.neighbours().build_times().since(builds0);
                const double per_build = 1e6 / static_cast<double>(std::max<std::size_t>(1, b.builds));
                fmt::print("per list build (us, {} builds): grid {:.1f}, binning {:.1f}, packing {:.1f}, scan {:.1f}, "
                           "sort {:.1f}, history {:.1f}, reference {:.1f}\n",
                           b.builds, b.grid * per_build, b.bin * per_build, b.pack * per_build, b.scan * per_build,
                           b.sort * per_build, b.history * per_build, b.reference * per_build);
            }
        }
        if (!q.thread_busy.empty()) {
            fmt::print("busy time per thread in the threaded force pass (us per step):");
            for (const double t : q.thread_busy) fmt::print(" {:.2f}", t * per);
            fmt::print("\nwaiting per thread (barriers, other chunks' progress; us per step):");
            for (const double t : q.thread_wait) fmt::print(" {:.2f}", t * per);
            fmt::print("\n");
        }
    }
    fmt::print("time per step: {:.3f} us\n", 1e6 * s / static_cast<double>(steps));
    fmt::print("particle-steps/s: {:.4g}\n", static_cast<double>(n) * static_cast<double>(steps) / s);
}

} // namespace

int main(int argc, char** argv) {
    CLI::App app{"granular: whole-step throughput of the chute simulator"};
    std::string state = std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt";
    std::size_t steps = 2000;
    int threads = 1;
    double dt = 2e-5, skin = granular::default_verlet_skin, length_factor = 1.0;
    bool profile = false, report = false;
    int check_every = granular::SimulationOptions{}.check_every;
    std::size_t begin_ahead_min = granular::SimulationOptions{}.begin_ahead_min_particles;
    std::size_t ring_min = granular::SimulationOptions{}.ring_forces_min_particles;
    double near_gap = granular::SimulationOptions{}.near_pair_gap;
    std::string law = "paper";
    app.add_option("--state", state, "state file (header carries the contact parameters)")->check(CLI::ExistingFile);
    app.add_option("--steps", steps, "number of time steps")->check(CLI::PositiveNumber);
    app.add_option("--threads", threads, "OpenMP threads")->check(CLI::PositiveNumber);
    app.add_option("--dt", dt, "time step [sqrt(D/g)]")->check(CLI::PositiveNumber);
    app.add_option("--skin", skin, "Verlet skin [D]")->check(CLI::PositiveNumber);
    app.add_option("--length-factor", length_factor,
                   "cut or repeat the cell along the flow to this times its length, at the same hold-up")
        ->check(CLI::Range(0.05, 1000.0));
    app.add_option("--check-every", check_every, "run-time checks every this many steps (0: never)")
        ->check(CLI::Range(0, 1000000000));
    app.add_option("--begin-ahead-min", begin_ahead_min,
                   "one thread: run the begin pass inside the force sweep from this many grains on "
                   "(SimulationOptions::begin_ahead_min_particles)")
        ->check(CLI::Range(std::size_t{0}, std::size_t{1000000000000}));
    app.add_option("--ring-min", ring_min,
                   "one thread: keep the forces in the ring from this many grains on "
                   "(SimulationOptions::ring_forces_min_particles)")
        ->check(CLI::Range(std::size_t{0}, std::size_t{1000000000000}));
    app.add_option("--near-gap", near_gap,
                   "the near list's gap [D] (SimulationOptions::near_pair_gap; 0: touch test over the "
                   "whole Verlet list every step)")
        ->check(CLI::Range(0.0, 1.0));
    app.add_flag("--profile", profile, "time the phases of the step and print where the time goes");
    app.add_option("--law", law,
                   "contact law: paper (normal force clipped at zero, spring turned into the tangent plane) or "
                   "lammps (gran/hooke/history exactly: unclipped, spring projected)")
        ->check(CLI::IsMember({"paper", "lammps"}));
    app.add_flag("--report", report,
                 "print the kinetic energies, mean v_x and centre-of-mass height before and after the run "
                 "(full precision, to compare with LAMMPS: benchmarks/lammps/)");
    CLI11_PARSE(app, argc, argv);
#ifdef _OPENMP
    omp_set_num_threads(threads);
#else
    if (threads != 1) fmt::print(stderr, "warning: built without OpenMP, running on 1 thread\n");
#endif
    try {
        const BenchOptions opt{state, steps, threads, dt, skin, length_factor, check_every, profile, report, begin_ahead_min, ring_min,
                                 near_gap};
        if (law == "paper") run_benchmark<granular::ChuteSimulation>(opt);
        else run_benchmark<granular::Simulator<granular::LammpsHookeHistory, granular::VerletList, granular::ChuteBoundary>>(opt);
    } catch (const std::exception& e) {
        fmt::print(stderr, "error: {}\n", e.what());
        return 1;
    }
    return 0;
}
