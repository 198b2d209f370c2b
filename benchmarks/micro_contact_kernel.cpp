// Microbenchmarks of the per-contact kernel (LinearSpringDashpot::evaluate): sticking and
// sliding branches, reported as contacts per second.
#include <benchmark/benchmark.h>

#include <vector>

#include <granular/contact/contact_law.hpp>
#include <granular/random.hpp>

using namespace granular;

namespace {
std::vector<ContactKinematics> make_contacts(std::size_t n, double tangential_speed) {
    random_engine rng(3);
    std::vector<ContactKinematics> c(n);
    for (auto& k : c) {
        Vec3 nrm{uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -1, 1)};
        nrm *= 1.0 / norm(nrm);
        Vec3 t{uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -1, 1)};
        t -= dot(t, nrm) * nrm;
        k = {nrm, uniform(rng, 1e-5, 1e-3), tangential_speed * t + uniform(rng, -0.1, 0.1) * nrm, std::sqrt(0.5)};
    }
    return c;
}

void run_kernel(benchmark::State& state, double tangential_speed, double friction) {
    const std::size_t n = 4096;
    const auto contacts = make_contacts(n, tangential_speed);
    MaterialPair m = paper_grain_grain();
    m.friction = friction;
    const auto p = LinearSpringDashpot::make_parameters(m);
    std::vector<Vec3> history(n);
    Vec3 sum{};
    for (auto _ : state) {
        for (std::size_t k = 0; k < n; ++k) {
            const ContactForce f = LinearSpringDashpot::evaluate(p, contacts[k], history[k], 2e-5);
            sum += f.force;
        }
        benchmark::DoNotOptimize(sum);
        benchmark::ClobberMemory();
    }
    state.counters["contacts/s"] = benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsIterationInvariantRate);
}
} // namespace

// slow tangential motion, huge mu: the spring never reaches the Coulomb bound
static void BM_contact_sticking(benchmark::State& s) { run_kernel(s, 1e-3, 1e6); }
// fast tangential motion: every evaluation takes the sliding branch
static void BM_contact_sliding(benchmark::State& s) { run_kernel(s, 10.0, 0.1); }
BENCHMARK(BM_contact_sticking);
BENCHMARK(BM_contact_sliding);
