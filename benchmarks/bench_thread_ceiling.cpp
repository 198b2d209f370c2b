// What two threads can gain on this machine (issue 5's two-thread target), measured on the
// shared flowing state in one process, in alternating blocks of steps so that every setting
// sees the same spells of a noisy host:
//   alone       one 1-thread simulator;
//   two at once two independent 1-thread simulators of the same state, one per std::thread:
//               no shared data, no synchronisation, so 2 * alone / two-at-once is what the
//               machine's cores, caches and memory allow for this work (the ceiling);
//   half cells  the same with the cell cut to half its length (each simulator then holds
//               about as many grains as one thread's chunk of the 2-thread run);
//   2 threads   one 2-thread simulator: alone / 2-threads is its speed-up.
// Before the rounds, what a hand-over between two threads costs on this machine: the round
// trip of a flag between them, and a read of cache lines that the other thread has just
// written, against lines the reader wrote itself. The two-thread step hands over the grains
// near the chunks' border every step (their positions, velocities and forces); where the two
// cores share no cache (two core complexes, or two sockets), each such line crosses between
// caches, which two independent runs never do.
//   bench_thread_ceiling [--state FILE] [--rounds R] [--block-steps B]
// The last line is "two-thread speed-up: <x>; ceiling: <y>".
#include <algorithm>
#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <granular/bench_state.hpp>

#include "chute_cell.hpp"

using namespace granular;

namespace {

ChuteSimulation make_simulation(ParticleData p, const StateSetup& setup, double length, int threads) {
    SimulationOptions o{2e-5};
    o.threads = threads;
    return ChuteSimulation(std::move(p), ChuteBoundary(length, setup.width, setup.angle), setup.materials, o,
                           VerletList(default_verlet_skin));
}

template <class F>
double seconds(F&& f) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// Run a and b for `steps` steps at the same time, b on a thread of its own.
double at_once(ChuteSimulation& a, ChuteSimulation& b, std::size_t steps) {
    return seconds([&] {
        std::thread other([&] { b.run(steps); });
        a.run(steps);
        other.join();
    });
}

/// The middle value of x (the upper one of the two middle values for an even count).
double median(std::vector<double> x) {
    std::sort(x.begin(), x.end());
    return x[x.size() / 2];
}

/// Round trip of a flag between two threads [ns], median of `rounds` runs of `trips`.
double flag_round_trip_ns(int rounds, int trips) {
    std::vector<double> ns;
    for (int r = 0; r < rounds; ++r) {
        alignas(64) std::atomic<int> flag{0};
        std::thread echo([&] {
            for (int i = 0; i < trips; ++i) {
                while (flag.load(std::memory_order_acquire) != 2 * i + 1) {}
                flag.store(2 * i + 2, std::memory_order_release);
            }
        });
        // the echo thread is running once it answers the first trip; time the others
        flag.store(1, std::memory_order_release);
        while (flag.load(std::memory_order_acquire) != 2) {}
        const double t = seconds([&] {
            for (int i = 1; i < trips; ++i) {
                flag.store(2 * i + 1, std::memory_order_release);
                while (flag.load(std::memory_order_acquire) != 2 * i + 2) {}
            }
        });
        echo.join();
        ns.push_back(1e9 * t / (trips - 1));
    }
    return median(std::move(ns));
}

/// Reading one double per cache line of a 256 KiB buffer (fits a core's L2) [ns per line]:
/// first: lines another thread has just written; second: lines this thread has just written.
/// Medians of `rounds`.
std::pair<double, double> line_read_ns(int rounds) {
    constexpr std::size_t doubles = (256 * 1024) / sizeof(double), per_line = 64 / sizeof(double);
    std::vector<double> buffer(doubles), remote, own;
    volatile double sink = 0.0;
    auto read_lines = [&] {
        double s = 0.0;
        for (std::size_t i = 0; i < doubles; i += per_line) s += buffer[i];
        sink = s;
    };
    auto write = [&](double v) {
        for (std::size_t i = 0; i < doubles; ++i) buffer[i] = v + static_cast<double>(i);
    };
    const double lines = static_cast<double>(doubles / per_line);
    for (int r = 0; r < rounds; ++r) {
        // this thread spins while the other writes (so that the writer runs on another core)
        std::atomic<bool> written{false};
        std::thread writer([&] {
            write(r);
            written.store(true, std::memory_order_release);
        });
        while (!written.load(std::memory_order_acquire)) {}
        remote.push_back(1e9 * seconds(read_lines) / lines);
        writer.join();
        write(r + 0.5);
        own.push_back(1e9 * seconds(read_lines) / lines);
    }
    return {median(std::move(remote)), median(std::move(own))};
}

} // namespace

int main(int argc, char** argv) {
    CLI::App app{"granular: two-thread speed-up against what two independent runs at once reach"};
    std::string state = std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt";
    std::size_t rounds = 10, block = 500;
    app.add_option("--state", state, "flowing state file")->check(CLI::ExistingFile);
    app.add_option("--rounds", rounds, "rounds of blocks (each setting once per round)")->check(CLI::PositiveNumber);
    app.add_option("--block-steps", block, "time steps per block")->check(CLI::PositiveNumber);
    CLI11_PARSE(app, argc, argv);
    try {
        const double round_trip = flag_round_trip_ns(5, 20000);
        const auto [remote_line, own_line] = line_read_ns(21);
        const StateSetup setup = setup_from_state_file(state);
        const ParticleData& full = setup.state.particles;
        const ParticleData half = bench::resize_cell(full, setup.length, 0.5);
        const double half_length = 0.5 * setup.length;
        auto alone = make_simulation(full, setup, setup.length, 1);
        auto first = make_simulation(full, setup, setup.length, 1), second = make_simulation(full, setup, setup.length, 1);
        auto half_alone = make_simulation(half, setup, half_length, 1);
        auto half_first = make_simulation(half, setup, half_length, 1), half_second = make_simulation(half, setup, half_length, 1);
        auto threaded = make_simulation(full, setup, setup.length, 2);
        // per round: the three ratios (the host's spells change between rounds, less within one)
        std::vector<double> ceiling, half_ceiling, speedup;
        double t_alone = 0.0, t_two = 0.0, t_half = 0.0, t_half_two = 0.0, t_threaded = 0.0;
        for (std::size_t r = 0; r < rounds; ++r) {
            const double a = seconds([&] { alone.run(block); });
            const double two = at_once(first, second, block);
            const double h = seconds([&] { half_alone.run(block); });
            const double half_two = at_once(half_first, half_second, block);
            const double t = seconds([&] { threaded.run(block); });
            ceiling.push_back(2.0 * a / two);
            half_ceiling.push_back(2.0 * h / half_two);
            speedup.push_back(a / t);
            t_alone += a;
            t_two += two;
            t_half += h;
            t_half_two += half_two;
            t_threaded += t;
        }
        const double steps = static_cast<double>(rounds * block);
        auto us = [&](double t) { return 1e6 * t / steps; };
        auto spread = [](const std::vector<double>& x) {
            const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
            return fmt::format("per round {:.3f}-{:.3f}, median {:.3f}", *lo, *hi, median(x));
        };
        fmt::print("state: {} ({} grains; half cell {} grains); {} rounds of {} steps\n", state, full.size(), half.size(),
                   rounds, block);
        fmt::print("hand-over between two threads: flag round trip {:.0f} ns; reading a line the other thread "
                   "wrote {:.2f} ns, one this thread wrote {:.2f} ns (256 KiB, medians)\n",
                   round_trip, remote_line, own_line);
        fmt::print("1 thread alone:               {:8.2f} us per step\n", us(t_alone));
        fmt::print("two 1-thread runs at once:    {:8.2f} us per step each: {:.3f}x the work of one ({})\n", us(t_two),
                   2.0 * t_alone / t_two, spread(ceiling));
        fmt::print("half cell, 1 thread alone:    {:8.2f} us per step\n", us(t_half));
        fmt::print("two half-cell runs at once:   {:8.2f} us per step each: {:.3f}x the work of one ({})\n",
                   us(t_half_two), 2.0 * t_half / t_half_two, spread(half_ceiling));
        fmt::print("2 threads:                    {:8.2f} us per step: {:.3f}x one thread ({})\n", us(t_threaded),
                   t_alone / t_threaded, spread(speedup));
        fmt::print("two-thread speed-up: {:.3f}; ceiling: {:.3f}\n", t_alone / t_threaded, 2.0 * t_alone / t_two);
    } catch (const std::exception& e) {
        fmt::print(stderr, "error: {}\n", e.what());
        return 1;
    }
    return 0;
}
