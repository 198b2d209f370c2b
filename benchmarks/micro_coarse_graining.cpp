// Cost of coarse graining one snapshot of the paper's chute cross-section:
// ~12 000 random particles (50:50 small/large, r_S = 0.375, r_L = 0.75) in a 20 × 40 × 20 box,
// Lucy kernel with the paper's window c = 2(r_S + r_L) = 2.25, YZ grid of spacing 0.25 over the
// 40 × 20 section (161 × 81 points).  Target: well under 50 ms per snapshot on one core.
// BM_YZ_moments_fields_policy: the same with the fields policies (24, 6 and 3 slots per point).
#include <benchmark/benchmark.h>

#include "granular/coarse_graining.hpp"

#include <random>
#include <vector>

namespace {
using namespace granular::cg;

struct Snapshot {
  std::vector<double> x, y, z, vx, vy, vz, r, m;
  std::vector<int> s;
  explicit Snapshot(std::size_t n) {
    std::mt19937 rng(2024);
    std::uniform_real_distribution<double> u(0, 1);
    for (std::size_t i = 0; i < n; ++i) {
      const int sp = static_cast<int>(i % 2);
      const double rad = sp ? 0.75 : 0.375;
      x.push_back(20 * u(rng));
      y.push_back(40 * u(rng));
      z.push_back(20 * u(rng));
      vx.push_back(20 + u(rng));
      vy.push_back(u(rng) - 0.5);
      vz.push_back(u(rng) - 0.5);
      r.push_back(rad);
      m.push_back(8 * rad * rad * rad);
      s.push_back(sp);
    }
  }
  [[nodiscard]] ParticleSpans spans() const { return {x, y, z, vx, vy, vz, r, m, s}; }
};

template <class K>
void BM_YZ_moments(benchmark::State& state) {
  const Snapshot snap(static_cast<std::size_t>(state.range(0)));
  const bool renormalise = state.range(1) != 0;
  const CoarseGrainer<YZ, K> cg(Domain::chute(20, 40, 20), {default_cutoff(0.375, 0.75), 0.25, renormalise});
  for (auto _ : state) {
    RawMoments raw = cg.moments(snap.spans());
    benchmark::DoNotOptimize(raw.data.data());
  }
  state.counters["grid_points"] = static_cast<double>(cg.grid().size());
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

template <class F>
void BM_YZ_moments_fields_policy(benchmark::State& state) {  // the reduced fields policies, Lucy
  const Snapshot snap(static_cast<std::size_t>(state.range(0)));
  const CoarseGrainer<YZ, Lucy, F> cg(Domain::chute(20, 40, 20), {default_cutoff(0.375, 0.75), 0.25});
  BasicRawMoments<F> raw;
  for (auto _ : state) {
    cg.moments(snap.spans(), raw);
    benchmark::DoNotOptimize(raw.data.data());
  }
  state.counters["slots"] = static_cast<double>(F::slots);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

void BM_YZ_snapshot_fields(benchmark::State& state) {  // moments + derived fields
  const Snapshot snap(static_cast<std::size_t>(state.range(0)));
  const CoarseGrainer<YZ, Lucy> cg(Domain::chute(20, 40, 20), {default_cutoff(0.375, 0.75), 0.25});
  for (auto _ : state) {
    CoarseGrainedFields f = snapshot_fields(cg, snap.spans());
    benchmark::DoNotOptimize(f.mean.T.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

void BM_YZ_time_average_add(benchmark::State& state) {  // moments + accumulation into a TimeAverage
  const Snapshot snap(12000);
  const CoarseGrainer<YZ, Lucy> cg(Domain::chute(20, 40, 20), {default_cutoff(0.375, 0.75), 0.25});
  TimeAverage avg(cg, 10);
  for (auto _ : state) avg.add(cg, snap.spans());
  benchmark::DoNotOptimize(avg.snapshots());
}

}  // namespace

BENCHMARK_TEMPLATE(BM_YZ_moments, Lucy)->Args({12000, 0})->Args({12000, 1})->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_YZ_moments, Gaussian)->Args({12000, 0})->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_YZ_moments_fields_policy, BinaryMixtureFields)->Arg(12000)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_YZ_moments_fields_policy, MomentumFields)->Arg(12000)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_YZ_moments_fields_policy, DensityFields)->Arg(12000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_YZ_snapshot_fields)->Arg(12000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_YZ_time_average_add)->Unit(benchmark::kMillisecond);
