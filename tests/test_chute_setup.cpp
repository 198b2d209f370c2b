// Chute set-up of the paper (section 2), state files and parameter validation (issue 2).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <limits>
#include <numbers>

#include <granular/chute.hpp>

using namespace granular;

TEST_CASE("set-up meets hold-up, composition and polydispersity", "[setup]") {
    ChuteParameters c;  // paper defaults: 20 x 40, H = 6, 0.75 / 1.5, Phi_S = 0.5
    c.angle = 35;
    const auto p = make_chute_particles(c);
    const double rho = 6.0 / std::numbers::pi;
    double m_small = 0, m_large = 0, m_max = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
        const double d = 2 * p.radius[i];
        const double mean = p.species[i] == 0 ? 0.75 : 1.5;
        CHECK(d >= mean * 0.92);
        CHECK(d <= mean * 1.08);
        CHECK(p.mass[i] == Approx(std::numbers::pi / 6 * d * d * d * rho).epsilon(1e-14));
        (p.species[i] == 0 ? m_small : m_large) += p.mass[i];
        m_max = std::max(m_max, p.mass[i]);
        CHECK(p.vx[i] == 5.0);
        CHECK(p.wx[i] == 0.0);
        CHECK(p.z[i] - p.radius[i] > 0.0);
    }
    const double H = (m_small + m_large) / (rho * c.length * c.width);
    CHECK(std::abs(H - 6.0) * rho * c.length * c.width <= m_max);  // within one particle
    CHECK(std::abs(m_small / (m_small + m_large) - 0.5) * (m_small + m_large) <= m_max);
    // about 12 000 particles, as in the paper
    CHECK(p.size() > 11000);
    CHECK(p.size() < 13500);
    // no two spheres overlap initially
    PairList l;
    LinkedCells().update(p, ChuteBoundary(c.length, c.width, c.angle).domain(), l);
    CHECK(l.size() == 0);
}

TEST_CASE("monodisperse set-up: one species, D = 1 +- 8 %", "[setup]") {
    auto c = ChuteParameters::monodisperse();
    const auto p = make_chute_particles(c);
    CHECK(p.species_count() == 1);
    // N = H rho* L W / <m> with <d^3> = 1 + 3 (0.08^2)/3 ... close to 9167 (the bench file)
    CHECK(p.size() == Approx(9167).epsilon(0.02));
}

TEST_CASE("species are size classes also when one class is absent", "[setup]") {
    ChuteParameters c;
    c.length = 10;
    c.width = 10;
    c.hold_up = 2;
    c.small_fraction = 0.0;  // all large
    const auto large = make_chute_particles(c);
    CHECK(std::all_of(large.species.begin(), large.species.end(), [](int s) { return s == 1; }));
    c.small_fraction = 1.0;  // all small
    const auto p = make_chute_particles(c);
    CHECK(p.species_count() == 1);
    CHECK(*std::min_element(p.radius.begin(), p.radius.end()) >= 0.5 * 0.75 * 0.92);
    CHECK(*std::max_element(p.radius.begin(), p.radius.end()) <= 0.5 * 0.75 * 1.08);
}

TEST_CASE("seed fixes the state", "[setup]") {
    ChuteParameters c;
    c.length = 10;
    c.width = 10;
    const auto a = make_chute_particles(c);
    const auto b = make_chute_particles(c);
    c.seed = 2;
    const auto d = make_chute_particles(c);
    CHECK(a.x == b.x);
    CHECK(a.radius == b.radius);
    CHECK(a.species == b.species);
    CHECK(a.radius != d.radius);
}

TEST_CASE("nonsense parameters are refused with name, value and range", "[validation]") {
    ChuteParameters c;
    auto expect = [](ChuteParameters bad, const char* name, const char* value) {
        CHECK_THROWS_WITH(make_chute_particles(bad), Catch::Contains(name) && Catch::Contains(value) &&
                                                         Catch::Contains("allowed range"));
    };
    { auto b = c; b.angle = 90; expect(b, "angle", "90"); }
    { auto b = c; b.angle = -1; expect(b, "angle", "-1"); }
    { auto b = c; b.small_fraction = 1.5; expect(b, "small_fraction", "1.5"); }
    { auto b = c; b.small_fraction = -0.1; expect(b, "small_fraction", "-0.1"); }
    { auto b = c; b.diameter_small = -0.75; expect(b, "diameter_small", "-0.75"); }
    { auto b = c; b.hold_up = 0; expect(b, "hold_up", "0"); }
    { auto b = c; b.polydispersity = 0.6; expect(b, "polydispersity", "0.6"); }
    { auto b = c; b.width = 1.0; expect(b, "lattice does not fit", "lattice spacing"); }
    { auto b = c; b.max_height = 5; expect(b, "lattice does not fit", "max_height = 5"); }

    MaterialPair m = paper_grain_grain();
    { auto b = m; b.normal_restitution = 1.2; CHECK_THROWS_WITH(b.validate("gg"), Catch::Contains("gg.normal_restitution = 1.2") && Catch::Contains("(0, 1]")); }
    { auto b = m; b.normal_restitution = 0; CHECK_THROWS_WITH(b.validate("gg"), Catch::Contains("normal_restitution = 0")); }
    { auto b = m; b.tangential_restitution = -0.2; CHECK_THROWS_WITH(b.validate("gg"), Catch::Contains("tangential_restitution = -0.2")); }
    { auto b = m; b.friction = -0.1; CHECK_THROWS_WITH(b.validate("gg"), Catch::Contains("friction = -0.1") && Catch::Contains("[0, inf)")); }
    { auto b = m; b.normal_stiffness = -5; CHECK_THROWS_WITH(b.validate("gg"), Catch::Contains("normal_stiffness = -5")); }
    ParticleData p;
    CHECK_THROWS_WITH(p.add(1, -0.5, 1.0, {}), Catch::Contains("radius = -0.5") && Catch::Contains("(0, inf)"));
    CHECK_THROWS_WITH(p.add(1, 0.5, 0.0, {}), Catch::Contains("mass = 0"));
    CHECK_THROWS_WITH(ChuteBoundary(20, 40, 95), Catch::Contains("angle = 95") && Catch::Contains("[0, 90)"));
    CHECK_THROWS_WITH(VerletList(-0.1), Catch::Contains("skin = -0.1"));
    CHECK_THROWS_WITH(VerletList(50), Catch::Contains("skin = 50") && Catch::Contains("(0, 5]"));
    CHECK_THROWS_WITH(FloorBoundary({0, 0, std::nan("")}), Catch::Contains("gravity z = nan"));
    CHECK_THROWS_WITH(PeriodicBox({5, 5, 5}, {std::numeric_limits<double>::infinity(), 0, 0}),
                      Catch::Contains("gravity x = inf"));

    // time step too large for the stiffest contact: the message reports t_c
    auto small = ChuteParameters::monodisperse();
    small.length = 6;
    small.width = 6;
    small.hold_up = 1;
    CHECK_THROWS_WITH(make_chute_simulation(small, paper_materials(), SimulationOptions{2e-4}),
                      Catch::Contains("time_step = 0.0002") && Catch::Contains("t_c = 0.00") &&
                          Catch::Contains("allowed range"));
    CHECK_NOTHROW(make_chute_simulation(small, paper_materials(), SimulationOptions{2e-5}));
    SimulationOptions unsafe;
    unsafe.time_step_safety = 0.0;
    CHECK_THROWS_WITH(make_chute_simulation(small, paper_materials(), unsafe),
                      Catch::Contains("time_step_safety = 0") && Catch::Contains("[1, inf)"));
}

TEST_CASE("state files: read the shared LAMMPS state, round trip, reject malformed lines", "[io]") {
    const std::string bench = std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt";
    if (std::ifstream(bench)) {
        const auto s = read_state(bench);
        CHECK(s.particles.size() == 9167);
        CHECK(header_value(s.header, "kn") == 200000.0);
        CHECK(header_value(s.header, "en", 0) == 0.972);
        CHECK(header_value(s.header, "en", 1) == 0.8);
        CHECK(header_value(s.header, "mu", 1) == 0.593);
        CHECK(header_value(s.header, "L") == 20.0);
        CHECK(header_value(s.header, "W") == 40.0);
        CHECK(header_value(s.header, "theta") == 35.0);
        // N = round(H L W rho* / m) with H = 6 (header)
        CHECK(s.particles.total_mass() / (6.0 / std::numbers::pi * 20 * 40) == Approx(6.0).epsilon(1e-3));
        double vx = 0;
        for (double v : s.particles.vx) vx += v;
        CHECK(vx / 9167 == Approx(9.49197).epsilon(1e-6));  // "mean vx = 9.49197" in the header
    } else {
        WARN("shared bench state not found at " << bench);
    }

    ChuteParameters c;
    c.length = 6;
    c.width = 6;
    c.hold_up = 1;
    const auto p = make_chute_particles(c);
    const std::string path = std::string(GRANULAR_BINARY_DIR) + "/roundtrip_state.txt";
    write_state(path, p, {" test state"});
    const auto q = read_state(path).particles;
    CHECK(q.x == p.x);
    CHECK(q.radius == p.radius);
    CHECK(q.species == p.species);
    CHECK(q.id == p.id);

    auto bad = [&](const std::string& body, const char* what) {
        const std::string f = std::string(GRANULAR_BINARY_DIR) + "/bad_state.txt";
        std::ofstream(f) << "# header\n1 0.5 1 1 1 1 0 0 0 0 0 0\n" << body;
        CHECK_THROWS_WITH(read_state(f), Catch::Contains("bad_state.txt:3") && Catch::Contains(what));
    };
    bad("2 0.5 1 1 1 1 0 0 0 0 0\n", "expected 12 or 13 columns");
    bad("2 0.5 1 1 abc 1 0 0 0 0 0 0\n", "'abc' is not a finite number");
    bad("2 0.5 1 1 nan 1 0 0 0 0 0 0\n", "not a finite number");
    bad("1 0.5 1 2 2 2 0 0 0 0 0 0\n", "duplicate id 1");
    bad("2 -0.5 1 1 1 1 0 0 0 0 0 0\n", "radius");
    bad("2 0.5 1 1 1 1 0 0 0 0 0 0 0\n", "13 columns, but earlier lines have 12");
    CHECK_THROWS_WITH(read_state("/nonexistent/state.txt"), Catch::Contains("/nonexistent/state.txt"));
}
