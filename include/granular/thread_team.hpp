#pragma once
// Where the calling thread stands in its OpenMP team (0 of 1 outside a parallel region, or
// without OpenMP), and the even split of n items over a team that the threaded passes use.
#include <cstddef>
#include <utility>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace granular {

/// Below this many particles the passes of a rebuild over the particles (packing, the rebuild
/// test's reference, the simulator's chunks, wall lists and ahead begin's order) run on one
/// thread: a parallel region's start costs more than such a pass.
inline constexpr std::size_t rebuild_team_min_particles = 2048;

/// (this thread's number, the team size) inside a parallel region; (0, 1) without OpenMP.
[[nodiscard]] inline std::pair<std::size_t, std::size_t> thread_in_team() noexcept {
#ifdef _OPENMP
    return {static_cast<std::size_t>(omp_get_thread_num()), static_cast<std::size_t>(omp_get_num_threads())};
#else
    return {0, 1};
#endif
}

/// Thread t's share [n t / nt, n (t + 1) / nt) of n items on a team of nt.
[[nodiscard]] inline std::pair<std::size_t, std::size_t> team_share(std::size_t n, std::size_t t, std::size_t nt) noexcept {
    return {n * t / nt, n * (t + 1) / nt};
}

} // namespace granular
