// Microbenchmarks of the per-contact kernel (LinearSpringDashpot::evaluate): sticking and
// sliding branches, reported as contacts per second; and of the whole per-pair work of the
// pair loop, scalar, in AVX-512 lanes and in AVX2 lanes (below); and of the touch test over
// the neighbour list of the shared flowing state (touch_test.hpp), reported as pairs per second.
#include <benchmark/benchmark.h>

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <granular/contact/contact_law.hpp>
#include <granular/contact/linear_spring_dashpot_x4.hpp>
#include <granular/contact/linear_spring_dashpot_x8.hpp>
#include <granular/contact/pair_contact.hpp>
#include <granular/contact/touch_test.hpp>
#include <granular/bench_state.hpp>
#include <granular/chute.hpp>
#include <granular/domain.hpp>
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

// The whole per-pair work of the simulator's pair loop (geometry, contact-point velocity, law,
// n x F_t) for 4 096 touching pairs of 8 192 polydisperse grains in two species, gathered from
// structure-of-arrays particle data: the scalar path and, with AVX-512F, eight lanes at a time
// (linear_spring_dashpot_x8.hpp; the same bits).
namespace {
struct PairArrays {
    std::vector<std::uint32_t> first, second;
    std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz, radius, mass;
    std::vector<int> species;
    std::vector<LinearSpringDashpot::parameters> params;
};
using View = PairView<LinearSpringDashpot::parameters>;
PairArrays make_pairs(std::size_t pairs, double tangential_speed, double friction) {
    random_engine rng(5);
    PairArrays a;
    MaterialPair m = paper_grain_grain();
    m.friction = friction;
    for (int s = 0; s < 4; ++s) a.params.push_back(LinearSpringDashpot::make_parameters(m));
    for (std::size_t k = 0; k < pairs; ++k) {
        // grain 2k at a random place, grain 2k+1 touching it along a random normal
        const double ri = uniform(rng, 0.46, 0.54), rj = uniform(rng, 0.46, 0.54);
        Vec3 n{uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -1, 1)};
        n *= 1.0 / norm(n);
        const Vec3 xi{uniform(rng, 1, 19), uniform(rng, 1, 39), uniform(rng, 1, 10)};
        const Vec3 xj = xi - (ri + rj - uniform(rng, 1e-5, 1e-3)) * n;
        for (const auto& [p, r] : {std::pair{xi, ri}, std::pair{xj, rj}}) {
            a.x.push_back(p.x); a.y.push_back(p.y); a.z.push_back(p.z);
            a.vx.push_back(tangential_speed * uniform(rng, -1, 1)); a.vy.push_back(tangential_speed * uniform(rng, -1, 1));
            a.vz.push_back(uniform(rng, -0.1, 0.1));
            a.wx.push_back(uniform(rng, -1, 1)); a.wy.push_back(uniform(rng, -1, 1)); a.wz.push_back(uniform(rng, -1, 1));
            a.radius.push_back(r);
            a.mass.push_back(r * r * r * 8.0);
            a.species.push_back(static_cast<int>(a.species.size() % 2));
        }
        // pairs in a shuffled order of grains, as in a list sorted by the first grain
        a.first.push_back(static_cast<std::uint32_t>(2 * k));
        a.second.push_back(static_cast<std::uint32_t>(2 * k + 1));
    }
    return a;
}
View view_of(const PairArrays& a) {
    return {a.first.data(), a.second.data(), a.x.data(), a.y.data(), a.z.data(), a.vx.data(), a.vy.data(),
            a.vz.data(), a.wx.data(), a.wy.data(), a.wz.data(), a.radius.data(), a.mass.data(), a.species.data(),
            a.params.data(), 2, {20.0, 0.0, 0.0}, {10.0, 0.0, 0.0}, 2e-5, 0.1};
}
void run_pairs_scalar(benchmark::State& state, double tangential_speed, double friction) {
    const std::size_t n = 4096;
    const PairArrays a = make_pairs(n, tangential_speed, friction);
    const View v = view_of(a);
    std::vector<Vec3> history(n);
    Vec3 sum{};
    for (auto _ : state) {
        for (std::size_t k = 0; k < n; ++k) {
            Vec3 force, n_cross_ft;
            double excess = 0.0;
            pair_contact<1u, LinearSpringDashpot>(v, v.first[k], v.second[k], history[k], force, n_cross_ft, excess);
            sum += force + n_cross_ft;
        }
        benchmark::DoNotOptimize(sum);
        benchmark::ClobberMemory();
    }
    state.counters["contacts/s"] = benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsIterationInvariantRate);
}
#if defined(__AVX512F__) || defined(__AVX2__)
/// The pair kernel in Law's lanes (PaperLawInLanes8 / PaperLawInLanes4), Law::width contacts at a time.
template <class Law>
void run_pairs_lanes(benchmark::State& state, double tangential_speed, double friction) {
    constexpr std::size_t W = Law::width;
    const std::size_t n = 4096;
    const PairArrays a = make_pairs(n, tangential_speed, friction);
    const View v = view_of(a);
    std::vector<typename Law::lanes_type> lanes(n / W);
    for (auto& l : lanes) l = typename Law::lanes_type{};
    typename Law::excess_type excess = Law::no_excess();
    double sum = 0.0;
    for (auto _ : state) {
        for (std::size_t g = 0; g < n / W; ++g) {
            Law::template evaluate<1u>(v, v.first + W * g, v.second + W * g, lanes[g], excess);
            sum += lanes[g].force[0][0] + lanes[g].n_cross_ft[2][W - 1];
        }
        benchmark::DoNotOptimize(sum);
        benchmark::DoNotOptimize(excess);
        benchmark::ClobberMemory();
    }
    state.counters["contacts/s"] = benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsIterationInvariantRate);
}
#endif
} // namespace

static void BM_pair_contact_scalar_sticking(benchmark::State& s) { run_pairs_scalar(s, 1e-3, 1e6); }
static void BM_pair_contact_scalar_sliding(benchmark::State& s) { run_pairs_scalar(s, 10.0, 0.1); }
BENCHMARK(BM_pair_contact_scalar_sticking);
BENCHMARK(BM_pair_contact_scalar_sliding);
#if defined(__AVX512F__)
static void BM_pair_contact_x8_sticking(benchmark::State& s) { run_pairs_lanes<PaperLawInLanes8>(s, 1e-3, 1e6); }
static void BM_pair_contact_x8_sliding(benchmark::State& s) { run_pairs_lanes<PaperLawInLanes8>(s, 10.0, 0.1); }
BENCHMARK(BM_pair_contact_x8_sticking);
BENCHMARK(BM_pair_contact_x8_sliding);
#endif
#if defined(__AVX2__)
static void BM_pair_contact_x4_sticking(benchmark::State& s) { run_pairs_lanes<PaperLawInLanes4>(s, 1e-3, 1e6); }
static void BM_pair_contact_x4_sliding(benchmark::State& s) { run_pairs_lanes<PaperLawInLanes4>(s, 10.0, 0.1); }
BENCHMARK(BM_pair_contact_x4_sticking);
BENCHMARK(BM_pair_contact_x4_sliding);
#endif

// The touch test over the neighbour list of the shared flowing state after 50 steps (19 000
// pairs of 9 167 grains, about 7 % touching), in cache: scalar and in AVX2 lanes.
namespace {
template <bool Lanes>
void run_touch_test(benchmark::State& state) {
    auto setup = setup_from_state_file(std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt");
    SimulationOptions o;
    o.threads = 1;
    ChuteSimulation sim(std::move(setup.state.particles), ChuteBoundary(setup.length, setup.width, setup.angle),
                        setup.materials, o, VerletList(default_verlet_skin));
    sim.run(50);
    const ParticleData& p = sim.particles();
    const PairList& pairs = sim.pairs();
    const auto L = sim.boundary().domain().periods();
    const View v{pairs.first.data(), pairs.second.data(), p.x.data(), p.y.data(), p.z.data(), nullptr, nullptr,
                 nullptr, nullptr, nullptr, nullptr, p.radius.data(), nullptr, nullptr, nullptr, 0,
                 {L[0], L[1], L[2]}, {0.5 * L[0], 0.5 * L[1], 0.5 * L[2]}, 0.0, 0.0};
    std::vector<std::uint8_t> touching(pairs.size());
    for (auto _ : state) {
#if defined(__AVX2__)
        if constexpr (Lanes) mark_touching_x4<1u>(v, 0, pairs.size(), touching.data());
        else
#endif
            mark_touching_scalar<1u>(v, 0, pairs.size(), touching.data());
        benchmark::DoNotOptimize(touching.data());
        benchmark::ClobberMemory();
    }
    state.counters["pairs/s"] =
        benchmark::Counter(static_cast<double>(pairs.size()), benchmark::Counter::kIsIterationInvariantRate);
}
} // namespace
static void BM_touch_test_scalar(benchmark::State& s) { run_touch_test<false>(s); }
BENCHMARK(BM_touch_test_scalar);
#if defined(__AVX2__)
static void BM_touch_test_x4(benchmark::State& s) { run_touch_test<true>(s); }
BENCHMARK(BM_touch_test_x4);
#endif
