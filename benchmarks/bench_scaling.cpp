// Cost per particle-step and memory per particle against N (issue 5): the shared flowing state
// (L = 20, W = 40, H = 6) is cut to a shorter periodic cell (removing grains that would
// overlap across the new seam) or replicated along x, keeping W and the hold-up, so the
// flow is the same at every N. Beside each size's cost it measures the memory floor: one
// streaming sweep over the bytes a step must move (memory_floor.hpp), on as many threads.
// Writes CSV (and prints it); scripts/plot_scaling.py draws it.
//   bench_scaling [--state FILE] [--csv FILE] [--max-n N] [--work PARTICLE_STEPS] [--threads T]
#include <chrono>
#include <cmath>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/os.h>

#include <granular/bench_state.hpp>

#include "chute_cell.hpp"
#include "memory_floor.hpp"

using namespace granular;


int main(int argc, char** argv) {
    CLI::App app{"granular: cost per particle-step and memory per particle against N"};
    std::string state = std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt", csv = "scaling.csv";
    double max_n = 1.1e6, work = 1.0e8;
    app.add_option("--state", state, "flowing state file")->check(CLI::ExistingFile);
    app.add_option("--csv", csv, "output CSV");
    app.add_option("--max-n", max_n, "largest N (approximate)")->check(CLI::PositiveNumber);
    app.add_option("--work", work, "particle-steps timed per size")->check(CLI::PositiveNumber);
    int threads = 1;
    app.add_option("--threads", threads, "OpenMP threads of the simulator")->check(CLI::Range(1, 1024));
    bool release = false;
    app.add_flag("--release-rebuild-buffers", release,
                 "release the cell list's build buffers after each rebuild (less memory, slower rebuilds)");
    CLI11_PARSE(app, argc, argv);
    try {
        const auto setup = setup_from_state_file(state);
        auto out = fmt::output_file(csv);
        out.print("# bench_scaling on {}; dt = 2e-5, Verlet skin {:g}, {} thread{}{}\n", state,
                  granular::default_verlet_skin, threads, threads == 1 ? "" : "s",
                  release ? ", rebuild buffers released" : "");
        out.print("particles,length,steps,seconds,particle_steps_per_s,ns_per_particle_step,bytes_per_particle,"
                  "contacts_per_particle,rebuilds,floor_ns_per_particle_sweep,floor_bytes_per_particle_sweep,floor_GB_per_s\n");
        fmt::print("{:>9} {:>7} {:>6} {:>14} {:>10} {:>10} {:>12} {:>8}\n", "N", "L", "steps", "p-steps/s", "ns/p-step",
                   "B/part", "floor ns/p", "floor GB/s");
        for (double factor : {0.125, 0.25, 0.5, 1.0, 4.0, 16.0, 32.0, 64.0, 128.0}) {
            if (factor * static_cast<double>(setup.state.particles.size()) > max_n) break;
            ParticleData p = bench::resize_cell(setup.state.particles, setup.length, factor);
            const double L = setup.length * factor;
            const std::size_t n = p.size();
            VerletList neighbours(default_verlet_skin);
            neighbours.keep_rebuild_buffers(!release);
            SimulationOptions options{2e-5};
            options.threads = threads;
            ChuteSimulation sim(std::move(p), ChuteBoundary(L, setup.width, setup.angle), setup.materials, options,
                                neighbours);
            sim.run(200);  // warm-up: first sort and list builds
            const auto steps = std::max<std::size_t>(100, static_cast<std::size_t>(work / static_cast<double>(n)));
            const auto r0 = sim.neighbours().rebuild_count();
            const auto t0 = std::chrono::steady_clock::now();
            sim.run(steps);
            const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            const double rate = static_cast<double>(n) * static_cast<double>(steps) / s;
            const double bytes = static_cast<double>(sim.memory_bytes()) / static_cast<double>(n);
            const bench::MemoryFloor floor = bench::measure_memory_floor(n, sim.pairs().size(), threads);
            out.print("{},{},{},{:.4f},{:.5g},{:.4g},{:.1f},{:.4f},{},{:.4g},{:.1f},{:.4g}\n", n, L, steps, s, rate,
                      1e9 / rate, bytes, static_cast<double>(sim.contact_count()) / static_cast<double>(n),
                      sim.neighbours().rebuild_count() - r0, floor.ns_per_particle, floor.bytes_per_particle,
                      floor.gigabytes_per_second());
            fmt::print("{:>9} {:>7g} {:>6} {:>14.4g} {:>10.3g} {:>10.1f} {:>12.3g} {:>8.3g}\n", n, L, steps, rate,
                       1e9 / rate, bytes, floor.ns_per_particle, floor.gigabytes_per_second());
        }
    } catch (const std::exception& e) {
        fmt::print(stderr, "error: {}\n", e.what());
        return 1;
    }
    return 0;
}
