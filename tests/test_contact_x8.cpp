// The paper's contact law in AVX-512 lanes (linear_spring_dashpot_x8.hpp) against the scalar
// pair kernel (pair_contact.hpp with LinearSpringDashpot, the simulator's scalar path, which
// the analytic, conservation and LAMMPS tests check): the same bits
// for every contact of a flowing binary mixture, on sticking, sliding and new (zero-spring)
// contacts and on mixed material pairs; and whole runs of the simulator with the lanes (the
// chute's law) against the same law through the scalar path (a distinct type), bit for bit.
// Built without AVX-512F / AVX2 (the portable CI build) the comparisons only warn; .ci/run also
// builds and runs this file with -march=native, where the machine's lanes are compared.
#include <catch2/catch.hpp>
#include <algorithm>

#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <granular/bench_state.hpp>
#include <granular/chute.hpp>
#include <granular/contact/linear_spring_dashpot_x4.hpp>
#include <granular/contact/linear_spring_dashpot_x8.hpp>
#include <granular/contact/touch_test.hpp>
#include <granular/select.hpp>

using namespace granular;

namespace {
/// A flowing binary mixture: the shared flowing state's grains with y < 10 in a 10-wide
/// channel, every third one made species 1 and 30 % heavier, the others 0.05 % smaller (the radii only
/// shrink: no new overlaps), after `steps` steps.
ChuteSimulation flowing_mixture(const MaterialTable& m, std::size_t steps, int threads = 1) {
    const auto setup = setup_from_state_file(std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt");
    const ParticleData& all = setup.state.particles;
    ParticleData p;
    double width = 0.0;
    for (std::size_t i = 0; i < all.size(); ++i) {
        if (all.y[i] >= 10.0) continue;
        const bool large = all.id[i] % 3 == 0;
        const double r = large ? all.radius[i] : 0.9995 * all.radius[i];
        p.add(all.id[i], r, large ? 1.3 * all.mass[i] : all.mass[i], all.position(i), all.velocity(i),
              all.angular_velocity(i), large ? 1 : 0);
        width = std::max(width, all.y[i] + r);
    }
    SimulationOptions o;
    o.threads = threads;
    ChuteSimulation sim(std::move(p), ChuteBoundary(setup.length, width + 1e-3, setup.angle), m, o,
                        VerletList(default_verlet_skin));
    sim.run(steps);
    return sim;
}

/// The touch test's view of a simulation's pair list: positions, radii and the periods only.
template <class Sim>
PairView<LinearSpringDashpot::parameters> touch_view(const Sim& sim) {
    const ParticleData& p = sim.particles();
    const PairList& pairs = sim.pairs();
    const auto L = sim.boundary().domain().periods();
    return {pairs.first.data(), pairs.second.data(), p.x.data(), p.y.data(), p.z.data(), nullptr,
            nullptr, nullptr, nullptr, nullptr, nullptr, p.radius.data(), nullptr, nullptr, nullptr,
            0, {L[0], L[1], L[2]}, {0.5 * L[0], 0.5 * L[1], 0.5 * L[2]}, 0.0, 0.0};
}

/// Pair k of the list, written out: the squared centre distance (the minimum image along the
/// flow, x, the only periodic axis) and the sum of the radii.
template <class Sim>
void written_out_separation(const Sim& sim, std::size_t k, double& distance2, double& radius_sum) {
    const ParticleData& p = sim.particles();
    const std::size_t i = sim.pairs().first[k], j = sim.pairs().second[k];
    const double L = sim.boundary().domain().periods()[0];
    double dx = p.x[i] - p.x[j];
    if (dx > 0.5 * L) dx -= L;
    if (dx < -0.5 * L) dx += L;
    const double dy = p.y[i] - p.y[j], dz = p.z[i] - p.z[j];
    distance2 = dx * dx + dy * dy + dz * dz;
    radius_sum = p.radius[i] + p.radius[j];
}
} // namespace

#if defined(__AVX512F__) || defined(__AVX2__)  // the helpers of the comparisons below (else they only warn)
namespace {

/// The paper's law through the generic scalar path of the simulator (not the lanes).
struct ScalarPaperLaw : LinearSpringDashpot {};
static_assert(ContactModel<ScalarPaperLaw>);

using View = PairView<LinearSpringDashpot::parameters>;

bool same_bits(const Vec3& a, const Vec3& b) { return std::memcmp(&a, &b, sizeof(Vec3)) == 0; }

MaterialTable mixed_materials() {
    // the large species stiffer, more dissipative and rougher: every entry of a row differs
    MaterialTable m = MaterialTable::paper(2);
    MaterialPair large = paper_grain_grain();
    large.normal_stiffness *= 1.5;
    large.normal_restitution = 0.8;
    large.friction = 0.3;
    MaterialPair mixed = paper_grain_grain();
    mixed.tangential_restitution = 0.5;
    m.set_pair(1, 1, large);
    m.set_pair(0, 1, mixed);
    return m;
}

} // namespace
#endif

#if defined(__AVX512F__) || defined(__AVX2__)
namespace {
/// Every touching pair of a flowing mixture through the lanes of Law and through the scalar
/// kernel, W at a time (a short last group repeats its last contact), with springs of three sizes.
template <class Law>
void compare_lanes_with_scalar() {
    constexpr std::size_t W = Law::width;
    {
        const MaterialTable m = GENERATE(MaterialTable::paper(2), mixed_materials());
        auto sim = flowing_mixture(m, 50);
        const ParticleData& p = sim.particles();
        const PairList& pairs = sim.pairs();
        const ChuteBoundary& b = sim.boundary();
        const auto L = b.domain().periods();
        const View v{pairs.first.data(), pairs.second.data(), p.x.data(), p.y.data(), p.z.data(), p.vx.data(),
                     p.vy.data(), p.vz.data(), p.wx.data(), p.wy.data(), p.wz.data(), p.radius.data(),
                     p.mass.data(), p.species.data(), sim.tables().pair.data(), sim.tables().species_count,
                     {L[0], L[1], L[2]}, {0.5 * L[0], 0.5 * L[1], 0.5 * L[2]}, 2e-5, 0.1};
        std::vector<std::uint32_t> first, second;
        int mixed_pairs = 0;
        for (std::size_t k = 0; k < pairs.size(); ++k) {
            const std::size_t i = pairs.first[k], j = pairs.second[k];
            const double dx = wrapped_difference<true>(p.x[i] - p.x[j], L[0], 0.5 * L[0]);
            const double dy = p.y[i] - p.y[j], dz = p.z[i] - p.z[j], rs = p.radius[i] + p.radius[j];
            if (dx * dx + dy * dy + dz * dz >= rs * rs) continue;  // the kernel sees touching pairs only
            first.push_back(pairs.first[k]);
            second.push_back(pairs.second[k]);
            mixed_pairs += p.species[i] != p.species[j] ? 1 : 0;
        }
        REQUIRE(first.size() > 100);
        REQUIRE(mixed_pairs > 10);
        // springs: zero (a new contact), small (sticking), large (sliding)
        const double scale = GENERATE(0.0, 1e-5, 1e-2);
        int sliding = 0;
        double excess_scalar = -std::numeric_limits<double>::infinity();
        typename Law::excess_type excess_lanes = Law::no_excess();
        std::size_t differing = 0;
        for (std::size_t c0 = 0; c0 < first.size(); c0 += W) {
            std::array<std::uint32_t, W> fi{}, se{};
            typename Law::lanes_type lanes;
            std::array<Vec3, W> spring{};
            for (std::size_t l = 0; l < W; ++l) {
                const std::size_t c = std::min(c0 + l, first.size() - 1);  // a short batch repeats its last
                fi[l] = first[c];
                se[l] = second[c];
                spring[l] = scale * Vec3{std::sin(1.0 + double(c)), std::cos(2.0 * double(c)), std::sin(0.3 * double(c))};
                lanes.spring[0][l] = spring[l].x;
                lanes.spring[1][l] = spring[l].y;
                lanes.spring[2][l] = spring[l].z;
            }
            Law::template evaluate<1u>(v, fi.data(), se.data(), lanes, excess_lanes);
            for (std::size_t l = 0; l < W && c0 + l < first.size(); ++l) {
                Vec3 s = spring[l], f, t;
                pair_contact<1u, LinearSpringDashpot>(v, fi[l], se[l], s, f, t, excess_scalar);
                const Vec3 s8{lanes.spring[0][l], lanes.spring[1][l], lanes.spring[2][l]};
                const Vec3 f8{lanes.force[0][l], lanes.force[1][l], lanes.force[2][l]};
                const Vec3 t8{lanes.n_cross_ft[0][l], lanes.n_cross_ft[1][l], lanes.n_cross_ft[2][l]};
                differing += same_bits(s, s8) && same_bits(f, f8) && same_bits(t, t8) ? 0 : 1;
                // sliding: the tangential force sits on the Coulomb cone, |F_t| = mu F_n
                const std::size_t i = fi[l], j = se[l];
                const Vec3 dx{wrapped_difference<true>(p.x[i] - p.x[j], L[0], 0.5 * L[0]), p.y[i] - p.y[j], p.z[i] - p.z[j]};
                const Vec3 n = (1.0 / norm(dx)) * dx;
                const double fn = dot(f, n), ft = norm(f - fn * n);
                const double mu = sim.tables().pair[static_cast<std::size_t>(p.species[i] * 2 + p.species[j])].tangential.friction;
                sliding += fn > 0.0 && std::abs(ft - mu * fn) <= 1e-9 * fn ? 1 : 0;
            }
        }
        const double excess = Law::fold(excess_lanes, -std::numeric_limits<double>::infinity());
        CAPTURE(scale, first.size(), sliding);
        CHECK(differing == 0);
        CHECK(excess == excess_scalar);
        if (scale == 1e-2) CHECK(sliding > static_cast<int>(first.size()) / 2);  // the sliding branch is taken
        if (scale == 1e-5) CHECK(sliding < static_cast<int>(first.size()));      // and the sticking one
    }
}
} // namespace
#endif

TEST_CASE("the eight-lane paper law gives the scalar law's bits on every contact", "[contact][x8]") {
#if !defined(__AVX512F__)
    WARN("built without AVX-512F: the eight-lane kernel is not compiled, nothing to compare");
#else
    compare_lanes_with_scalar<PaperLawInLanes8>();
#endif
}

TEST_CASE("the four-lane paper law gives the scalar law's bits on every contact", "[contact][x4]") {
#if !defined(__AVX2__)
    WARN("built without AVX2: the four-lane kernel is not compiled, nothing to compare");
#else
    compare_lanes_with_scalar<PaperLawInLanes4>();
#endif
}

TEST_CASE("the touch test in AVX2 lanes marks the scalar test's pairs", "[contact][x4][touch]") {
#if !defined(__AVX2__)
    WARN("built without AVX2: the touch test has no lanes, nothing to compare");
#else
    using P = LinearSpringDashpot::parameters;
    SECTION("every listed pair of a flowing mixture, every start and end of the range") {
        auto sim = flowing_mixture(MaterialTable::paper(2), 50);
        const ParticleData& p = sim.particles();
        const PairList& pairs = sim.pairs();
        const auto L = sim.boundary().domain().periods();
        const PairView<P> v = touch_view(sim);
        const std::size_t n = pairs.size();
        REQUIRE(n > 1000);
        // the reference: the test written out, the minimum image along the flow (x)
        std::vector<std::uint8_t> expected(n);
        std::size_t touching = 0, across = 0;
        for (std::size_t k = 0; k < n; ++k) {
            const std::size_t i = pairs.first[k], j = pairs.second[k];
            double d2 = 0.0, rs = 0.0;
            written_out_separation(sim, k, d2, rs);
            expected[k] = d2 < rs * rs ? 1 : 0;
            touching += expected[k];
            across += std::abs(p.x[i] - p.x[j]) > 0.5 * L[0] && expected[k] ? 1 : 0;
        }
        REQUIRE(touching > 100);
        REQUIRE(across > 0);  // touching pairs across the periodic seam are in the list
        std::size_t differing = 0, ranges = 0;
        for (std::size_t b = 0; b < 9; ++b)
            for (std::size_t e = n - 9; e <= n; ++e) {
                std::vector<std::uint8_t> lanes(n, 7), scalar(n, 7);  // 7: not written
                mark_touching_x4<1u>(v, b, e, lanes.data());
                mark_touching_scalar<1u>(v, b, e, scalar.data());
                for (std::size_t k = 0; k < n; ++k) {
                    const std::uint8_t want = k >= b && k < e ? expected[k] : 7;
                    differing += lanes[k] != want ? 1 : 0;
                    differing += scalar[k] != want ? 1 : 0;
                }
                ++ranges;
            }
        CHECK(ranges == 90);
        CHECK(differing == 0);
    }
    SECTION("exact contact, the periodic seam on every axis, half a period, NaN") {
        // grains in a 10 x 6 x 4 box periodic on all axes; every pair of them
        const double nan = std::numeric_limits<double>::quiet_NaN();
        const std::vector<double> x{0.0, 1.0, 0.1, 9.9, 5.0, 0.0, 2.0, 2.0, 3.0, 7.0, 7.0, 1.0};
        const std::vector<double> y{0.0, 0.0, 3.0, 3.0, 0.0, 0.2, 5.9, 1.0, 1.0, 2.0, 2.0, 0.3};
        const std::vector<double> z{0.0, 0.0, 1.0, 1.0, 0.0, 3.9, 0.1, 2.0, 2.0, 1.0, nan, 3.8};
        const std::vector<double> r{0.5, 0.5, 0.15, 0.15, 0.5, 0.2, 0.2, 0.5, 0.5 + 0x1p-52, 0.3, 0.3, 0.25};
        std::vector<std::uint32_t> first, second;
        for (std::uint32_t i = 0; i < x.size(); ++i)
            for (std::uint32_t j = i + 1; j < x.size(); ++j) {
                first.push_back(i);
                second.push_back(j);
            }
        const PairView<P> v{first.data(), second.data(), x.data(), y.data(), z.data(), nullptr, nullptr, nullptr,
                            nullptr, nullptr, nullptr, r.data(), nullptr, nullptr, nullptr, 0,
                            {10.0, 6.0, 4.0}, {5.0, 3.0, 2.0}, 0.0, 0.0};
        const std::size_t n = first.size();
        std::vector<std::uint8_t> lanes(n), scalar(n);
        mark_touching_x4<7u>(v, 0, n, lanes.data());
        mark_touching_scalar<7u>(v, 0, n, scalar.data());
        CHECK(lanes == scalar);
        auto flag = [&](std::uint32_t i, std::uint32_t j) {
            for (std::size_t k = 0; k < n; ++k)
                if (first[k] == i && second[k] == j) return static_cast<int>(lanes[k]);
            return -1;
        };
        CHECK(flag(0, 1) == 0);   // |dx| = r_i + r_j exactly: not touching
        CHECK(flag(7, 8) == 1);   // |dx| = 1, r_i + r_j one ulp above 1: touching
        CHECK(flag(2, 3) == 1);   // 0.2 apart across the seam in x
        CHECK(flag(0, 4) == 0);   // dx = 5 = half the period: not wrapped, far apart
        CHECK(flag(0, 5) == 1);   // across the seam in z (and 0.2 in y)
        CHECK(flag(0, 6) == 0);   // across the seam in y, but 2 apart in x
        CHECK(flag(9, 10) == 0);  // a NaN coordinate: not touching
        CHECK(flag(1, 11) == 1);  // across the seam in z, 0.3 apart in y
        // the same pairs, not periodic: the seam pairs no longer touch
        std::vector<std::uint8_t> open_lanes(n), open_scalar(n);
        mark_touching_x4<0u>(v, 0, n, open_lanes.data());
        mark_touching_scalar<0u>(v, 0, n, open_scalar.data());
        CHECK(open_lanes == open_scalar);
        CHECK(open_lanes[0] == 0);
        std::size_t open_touching = 0, periodic_touching = 0;
        for (std::size_t k = 0; k < n; ++k) {
            open_touching += open_lanes[k];
            periodic_touching += lanes[k];
        }
        CHECK(open_touching + 3 == periodic_touching);
    }
#endif
}

TEST_CASE("the near list's build and the touch test over listed pairs mark the written-out test's pairs",
          "[contact][touch][near]") {
    using P = LinearSpringDashpot::parameters;
    auto sim = flowing_mixture(MaterialTable::paper(2), 50);
    const PairView<P> v = touch_view(sim);
    const std::size_t n = sim.pairs().size();
    REQUIRE(n > 1000);
    // the reference: touching, and closer than `gap` from surface to surface (minimum image along x)
    const double gap = 0.003;
    std::vector<std::uint8_t> expected(n);
    std::vector<std::uint32_t> expected_near;
    for (std::size_t k = 0; k < n; ++k) {
        double d2 = 0.0, rs = 0.0;
        written_out_separation(sim, k, d2, rs);
        expected[k] = d2 < rs * rs ? 1 : 0;
        if (d2 < (rs + gap) * (rs + gap)) expected_near.push_back(static_cast<std::uint32_t>(k));
    }
    const auto touching_count = static_cast<std::size_t>(std::count(expected.begin(), expected.end(), 1));
    REQUIRE(touching_count > 100);
    REQUIRE(expected_near.size() > touching_count);  // near but not touching pairs too
    REQUIRE(expected_near.size() < n);               // and pairs left out
    SECTION("the build: flags of the whole range, near pairs in order") {
        for (const std::size_t b : {std::size_t{0}, std::size_t{5}}) {
            std::vector<std::uint8_t> flags(n, 7);
            std::vector<std::uint32_t> near(n, 0);
            const std::size_t count = mark_touching_and_near<1u>(v, b, n, gap, flags.data(), near.data());
            near.resize(count);
            std::vector<std::uint32_t> want;
            for (const auto k : expected_near)
                if (k >= b) want.push_back(k);
            CHECK(near == want);
            std::size_t differing = 0;
            for (std::size_t k = 0; k < n; ++k) differing += flags[k] != (k >= b ? expected[k] : 7) ? 1 : 0;
            CHECK(differing == 0);
        }
    }
    SECTION("listed pairs only: their flags, the others untouched, every remainder of four") {
        for (std::size_t cut = 0; cut < 8; ++cut) {
            const std::vector<std::uint32_t> listed(expected_near.begin(), expected_near.end() - static_cast<std::ptrdiff_t>(cut));
            std::vector<std::uint8_t> want(n, 7);
            for (const auto k : listed) want[k] = expected[k];
            std::vector<std::uint8_t> scalar(n, 7), chosen(n, 7);
            mark_touching_listed<1u>(v, listed.data(), listed.size(), scalar.data());
            mark_touching_listed_pairs<1u>(v, listed.data(), listed.size(), chosen.data());  // lanes where AVX2
            CHECK(scalar == want);
            CHECK(chosen == want);
        }
    }
}

TEST_CASE("a run with the law in lanes equals the scalar path bit for bit", "[contact][x8][determinism]") {
#if !defined(__AVX512F__) && !defined(__AVX2__)
    WARN("built without AVX-512F and AVX2: both runs would take the scalar path, nothing to compare");
#else
    const MaterialTable m = GENERATE(MaterialTable::paper(2), mixed_materials());
    const int threads = GENERATE(1, 2);
    auto lanes = flowing_mixture(m, 0, threads);
    SimulationOptions o;
    o.threads = threads;
    Simulator<ScalarPaperLaw, VerletList, ChuteBoundary> scalar(lanes.particles(), lanes.boundary(), m, o,
                                                                VerletList(default_verlet_skin));
    lanes.run(600);
    scalar.run(600);
    REQUIRE(lanes.contact_count() > 20);
    CHECK(lanes.contact_count() == scalar.contact_count());
    CHECK(lanes.particles().x == scalar.particles().x);
    CHECK(lanes.particles().vy == scalar.particles().vy);
    CHECK(lanes.particles().wz == scalar.particles().wz);
    CHECK(lanes.pairs().history() == scalar.pairs().history());
#endif
}

TEST_CASE("max_of and min_of give std::max's and std::min's result on every pair of special values", "[lanes]") {
    // the by-value selects the vectorised reductions use (select.hpp) against the standard
    // library's, bit for bit: infinities, signed zeros, a subnormal, NaN of both signs
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    const std::array<double, 10> values{-inf, -1.5, -0.0, 0.0, 4.9e-324, 1e-310, 1.5, inf, nan, -nan};
    auto bits = [](double x) {
        std::uint64_t b = 0;
        std::memcpy(&b, &x, sizeof b);
        return b;
    };
    int pairs = 0;
    for (const double a : values)
        for (const double b : values) {
            CAPTURE(a, b);
            CHECK(bits(max_of(a, b)) == bits(std::max(a, b)));
            CHECK(bits(min_of(a, b)) == bits(std::min(a, b)));
            CHECK(bits(max_of(static_cast<float>(a), static_cast<float>(b))) ==
                  bits(static_cast<double>(std::max(static_cast<float>(a), static_cast<float>(b)))));
            ++pairs;
        }
    CHECK(pairs == 100);
}
