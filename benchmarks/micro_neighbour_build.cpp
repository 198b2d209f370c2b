// Microbenchmarks of a neighbour-list rebuild on the shared flowing state (9 167 grains):
// the cell-list candidate search alone (CellGrid::build_pairs into an empty list) and a
// rebuild that carries the tangential springs of the touching pairs (PairList::assign), for
// the Verlet skins 0.1 D (LAMMPS's granular default) and 0.04 D. Reported as grains per second.
#include <benchmark/benchmark.h>

#include <string>

#include <granular/bench_state.hpp>
#include <granular/boundary/chute.hpp>
#include <granular/neighbour/cell_grid.hpp>
#include <granular/neighbour/spatial_sort.hpp>

using namespace granular;

namespace {
// The state's grains in the simulator's order: it sorts them spatially (spatial_order, cells of
// one diameter 2 r_max) before its first step, and every SimulationOptions::sort_every steps.
// The file's own order made the list's rows come out of the scan in another order, which the
// sort of the pairs is sensitive to (the twenty-first session's figures on; docs/performance.md).
const StateSetup& bench_state() {
    static const StateSetup s = [] {
        StateSetup t = setup_from_state_file(std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt");
        ParticleData& p = t.state.particles;
        p.permute(spatial_order(p, ChuteBoundary(t.length, t.width, t.angle).domain(), 2.0 * p.max_radius()));
        return t;
    }();
    return s;
}

void BM_cell_list_build(benchmark::State& state) {
    const StateSetup& s = bench_state();
    const Domain d = ChuteBoundary(s.length, s.width, s.angle).domain();
    const double skin = static_cast<double>(state.range(0)) / 100.0;
    CellGrid grid;
    PairList list;
    for (auto _ : state) {
        list.clear();
        grid.build_pairs(s.state.particles, d, skin, list);
        benchmark::DoNotOptimize(list.first.data());
    }
    state.counters["pairs"] = static_cast<double>(list.size());
    state.counters["grains/s"] = benchmark::Counter(static_cast<double>(s.state.particles.size()),
                                                    benchmark::Counter::kIsIterationInvariantRate);
}

// the list with a spring on every pair that touches: the rebuild carries them all
void BM_rebuild_with_history(benchmark::State& state) {
    const StateSetup& s = bench_state();
    const ParticleData& p = s.state.particles;
    const Domain d = ChuteBoundary(s.length, s.width, s.angle).domain();
    const double skin = static_cast<double>(state.range(0)) / 100.0;
    CellGrid grid;
    PairList list;
    grid.build_pairs(p, d, skin, list);
    auto seed_springs = [&] {
        std::vector<Vec3> springs(list.size());
        for (std::size_t k = 0; k < list.size(); ++k) {
            const std::size_t i = list.first[k], j = list.second[k];
            const double dx = wrapped_difference<true>(p.x[i] - p.x[j], s.length, 0.5 * s.length);
            const double dy = p.y[i] - p.y[j], dz = p.z[i] - p.z[j], rs = p.radius[i] + p.radius[j];
            springs[k] = dx * dx + dy * dy + dz * dz < rs * rs ? Vec3{1e-4, 0.0, 0.0} : Vec3{};
        }
        list.set_history(springs);
    };
    for (auto _ : state) {
        state.PauseTiming();
        seed_springs();
        state.ResumeTiming();
        grid.build_pairs(p, d, skin, list);
        benchmark::DoNotOptimize(list.touched.data());
    }
    state.counters["grains/s"] = benchmark::Counter(static_cast<double>(p.size()),
                                                    benchmark::Counter::kIsIterationInvariantRate);
}
} // namespace

BENCHMARK(BM_cell_list_build)->Arg(10)->Arg(4)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_rebuild_with_history)->Arg(10)->Arg(4)->Unit(benchmark::kMicrosecond);
