// Steady-state detector (the paper's 1 % criterion) on synthetic signals: converging,
// oscillating, drifting, noisy; several quantities; save/load; validation.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <vector>

#include <granular/random.hpp>
#include <granular/steady_state.hpp>

using namespace granular;

namespace {
/// Feed f(t) sampled every dt up to t_max; returns the detector.
template <class F>
SteadyStateDetector feed(F f, double dt, double t_max, SteadyStateOptions o, std::size_t quantities = 1) {
    std::vector<std::string> names;
    for (std::size_t k = 0; k < quantities; ++k) {
        std::string name = "q";  // appended: "q" + std::to_string(k) draws GCC 12's false -Wrestrict
        name += std::to_string(k);
        names.push_back(name);
    }
    SteadyStateDetector d(names, dt, o);
    const auto n = static_cast<long>(std::llround(t_max / dt));
    for (long i = 1; i <= n; ++i) {
        const double t = static_cast<double>(i) * dt;
        const std::vector<double> v = f(t);
        d.add(t, v);
    }
    return d;
}
SteadyStateOptions opts(double window) {
    SteadyStateOptions o;
    o.window = window;
    return o;
}
} // namespace

TEST_CASE("converging signal: steady once the window-to-window change is below 1 %", "[steady]") {
    // f = 10 (1 + exp(-t/20)) + 0.1 % noise. Relative change of successive 5-unit window means
    // ~ (1 - e^{-1/4}) e^{-t/20} / (1 + e^{-t/20}) < 1 % from t ~ 61; two passes needed -> ~ 65-70
    random_engine rng(1);
    auto f = [&](double t) { return std::vector<double>{10 * (1 + std::exp(-t / 20)) * (1 + 1e-3 * uniform(rng, -1, 1))}; };
    const auto d = feed(f, 0.1, 200, opts(5));
    REQUIRE(d.steady());
    CHECK(d.steady_time() >= 60);
    CHECK(d.steady_time() <= 75);
    CHECK(d.windows().size() == 40);
    // before the steady time, at least one comparison failed
    CHECK(d.windows()[5].change[0] > 0.01);
}

TEST_CASE("oscillating signal: steady when the window spans the oscillation, not when it is slower", "[steady]") {
    SECTION("fast oscillation (period 1, window 5): steady after three windows") {
        auto f = [](double t) { return std::vector<double>{5 + std::sin(2 * std::numbers::pi * t)}; };
        const auto d = feed(f, 0.1, 50, opts(5));
        REQUIRE(d.steady());
        CHECK(d.steady_time() == Approx(15));
    }
    SECTION("fast irregular oscillation with noise, window not a multiple of the period") {
        random_engine rng(2);
        auto f = [&](double t) {
            return std::vector<double>{5 + 0.5 * std::sin(2 * std::numbers::pi * t / 0.37) + 0.2 * uniform(rng, -1, 1)};
        };
        const auto d = feed(f, 0.01, 100, opts(10));
        CHECK(d.steady());
    }
    SECTION("slow oscillation (period 20, amplitude 20 %, window 5): never steady") {
        auto f = [](double t) { return std::vector<double>{5 + std::sin(2 * std::numbers::pi * t / 20)}; };
        const auto d = feed(f, 0.1, 500, opts(5));
        CHECK_FALSE(d.steady());
        CHECK(std::isnan(d.steady_time()));
        double worst = 0;
        for (const auto& w : d.windows())
            for (double ch : w.change) worst = std::max(worst, ch);
        CHECK(worst > 0.05);
    }
}

TEST_CASE("drifting signal: a drift above 1 % per window is never steady", "[steady]") {
    SECTION("2 % per window, steadily") {
        auto f = [](double t) { return std::vector<double>{100 * std::exp(0.004 * t)}; };  // e^{0.02} - 1 per window
        const auto d = feed(f, 0.1, 1000, opts(5));
        CHECK_FALSE(d.steady());
        CHECK(d.windows().back().change[0] == Approx(std::exp(0.02) - 1).epsilon(1e-6));
    }
    SECTION("linear drift: unsteady while the relative drift exceeds 1 % per window") {
        auto f = [](double t) { return std::vector<double>{100 + 0.4 * t}; };  // 2 / (100 + 0.4 t) per window
        const auto d = feed(f, 0.1, 1000, opts(5));
        REQUIRE(d.steady());
        CHECK(d.steady_time() > 250);  // 2 / (100 + 0.4 t) < 0.01 from t = 250
        CHECK(d.steady_time() < 270);
    }
    SECTION("a drift of 0.1 % per window is below the criterion (documented limitation)") {
        auto f = [](double t) { return std::vector<double>{100 + 0.02 * t}; };
        CHECK(feed(f, 0.1, 100, opts(5)).steady());
    }
    SECTION("one drifting quantity among steady ones keeps the flow unsteady") {
        auto f = [](double t) { return std::vector<double>{3.0, 7.0 + 0.0 * t, 1 + 0.01 * t, 0.0}; };
        const auto d = feed(f, 0.1, 300, opts(5), 4);
        CHECK_FALSE(d.steady());
        CHECK(d.windows().back().change[0] == 0.0);
        CHECK(d.windows().back().change[3] == 0.0);  // a quantity that is 0 (absent species)
        CHECK(d.windows().back().change[2] > 0.01);
    }
    SECTION("more consecutive passes delay the decision") {
        auto f = [](double t) { return std::vector<double>{10 * (1 + std::exp(-t / 20))}; };
        auto o1 = opts(5), o4 = opts(5);
        o1.consecutive = 1;
        o4.consecutive = 4;
        const double t1 = feed(f, 0.1, 200, o1).steady_time(), t4 = feed(f, 0.1, 200, o4).steady_time();
        CHECK(t4 == Approx(t1 + 15));
    }
}

TEST_CASE("steady-state detector: save/load continues identically, validation", "[steady]") {
    auto f = [](double t) { return std::vector<double>{10 * (1 + std::exp(-t / 20)), 2 + 0.001 * std::sin(t)}; };
    SteadyStateDetector a({"a", "b"}, 0.1, opts(5)), b({"a", "b"}, 0.1, opts(5));
    int i = 1;
    for (; i <= 333; ++i) a.add(0.1 * i, f(0.1 * i));
    std::stringstream s(std::ios::in | std::ios::out | std::ios::binary);
    a.save(s);
    b.load(s);
    for (; i <= 2000; ++i) {
        a.add(0.1 * i, f(0.1 * i));
        b.add(0.1 * i, f(0.1 * i));
    }
    REQUIRE(a.steady());
    CHECK(b.steady());
    CHECK(a.steady_time() == b.steady_time());
    CHECK(a.windows().size() == b.windows().size());
    CHECK(a.windows().back().mean == b.windows().back().mean);
    SteadyStateDetector other({"a"}, 0.1, opts(5));
    std::stringstream s2(std::ios::in | std::ios::out | std::ios::binary);
    a.save(s2);
    CHECK_THROWS(other.load(s2));
    CHECK(other.windows().empty());

    CHECK_THROWS_WITH(SteadyStateDetector({"a"}, 1.0, opts(0.2)), Catch::Contains("steady window = 0.2"));
    auto bad = opts(5);
    bad.tolerance = 1.5;
    CHECK_THROWS_WITH(SteadyStateDetector({"a"}, 0.1, bad), Catch::Contains("steady tolerance = 1.5"));
    CHECK_THROWS_AS(SteadyStateDetector({}, 0.1, opts(5)), parameter_error);
    SteadyStateDetector d({"a"}, 0.1, opts(5));
    const double nan[1] = {std::nan("")};
    CHECK_THROWS_AS(d.add(0.1, nan), simulation_error);
}
