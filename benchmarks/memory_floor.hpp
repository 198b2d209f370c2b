#pragma once
// The memory floor of one time step (bench_scaling): the time of one streaming sweep over as
// many bytes as a step of the simulator must read and write at least once, laid out as the
// simulator lays them out (structure of arrays, cache blocks of 1 024 grains, each thread its
// own contiguous share). Per grain: 15 doubles read and written (position, velocity, angular
// velocity, force, torque), 4 read (radius, mass, 1/mass, 1/inertia), the species (int) and
// the Verlet reference position (3 floats); per list pair: the two 32-bit indices and the
// touch flag read, the new touch flag written. No DEM step, however arranged, can beat this
// on a state that does not fit the caches: it is what the machine's memory allows.
#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <granular/thread_team.hpp>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace granular::bench {

struct MemoryFloor {
    double ns_per_particle = 0.0;   ///< one sweep, best of the repeats [ns per grain]
    double bytes_per_particle = 0;  ///< bytes read + written per grain in that sweep
    [[nodiscard]] double gigabytes_per_second() const { return bytes_per_particle / ns_per_particle; }
};

/// One sweep over n grains and `pairs` list pairs on `threads` threads, best of `repeats`.
inline MemoryFloor measure_memory_floor(std::size_t n, std::size_t pairs, int threads, int repeats = 5) {
    constexpr int read_written = 15, read_only = 4;
    std::vector<std::vector<double>> rw(read_written), ro(read_only);
    std::vector<int> species(n, 0);
    std::vector<std::vector<float>> reference(3);
    std::vector<std::uint32_t> first(pairs), second(pairs);
    std::vector<std::uint8_t> had(pairs, 0), touching(pairs, 0);
    for (auto& a : rw) a.assign(n, 1.0);
    for (auto& a : ro) a.assign(n, 0.5);
    for (auto& a : reference) a.assign(n, 1.0f);
    for (std::size_t k = 0; k < pairs; ++k) {
        first[k] = static_cast<std::uint32_t>(k * n / std::max<std::size_t>(pairs, 1));
        second[k] = first[k] + 1;
    }
    double best = 1e300;
    double sink = 0.0;
    for (int r = 0; r < repeats; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel num_threads(threads) reduction(+ : sink)
        {
            const auto [t, nt] = granular::thread_in_team();
            const auto [lo, hi] = granular::team_share(n, t, nt);
            const auto [klo, khi] = granular::team_share(pairs, t, nt);
            double acc = 0.0;
            for (std::size_t b = lo; b < hi; b += 1024) {
                const std::size_t e = std::min(hi, b + 1024);
                for (int a = 0; a < read_written; ++a) {
                    double* __restrict v = rw[static_cast<std::size_t>(a)].data();
                    const double* __restrict m = ro[static_cast<std::size_t>(a % read_only)].data();
                    for (std::size_t i = b; i < e; ++i) v[i] = 0.999 * v[i] + m[i];
                }
                const float *x0 = reference[0].data(), *y0 = reference[1].data(), *z0 = reference[2].data();
                for (std::size_t i = b; i < e; ++i)
                    acc += static_cast<double>(species[i]) + static_cast<double>(x0[i] + y0[i] + z0[i]);
            }
            std::uint32_t mix = 0;
            for (std::size_t k = klo; k < khi; ++k) {
                mix += first[k] ^ second[k];
                touching[k] = static_cast<std::uint8_t>(had[k] + 1);
            }
            sink += acc + static_cast<double>(mix);
        }
        best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    if (sink == -1.0) best += 1e-300;  // keeps the sweeps
    MemoryFloor f;
    f.ns_per_particle = 1e9 * best / static_cast<double>(std::max<std::size_t>(n, 1));
    const double per_pair = 2.0 * sizeof(std::uint32_t) + 2.0;
    f.bytes_per_particle = 2.0 * read_written * sizeof(double) + read_only * sizeof(double) + sizeof(int) +
                           3.0 * sizeof(float) +
                           per_pair * static_cast<double>(pairs) / static_cast<double>(std::max<std::size_t>(n, 1));
    return f;
}

} // namespace granular::bench
