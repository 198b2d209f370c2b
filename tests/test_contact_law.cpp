// Analytic tests of the linear spring-dashpot contact law (issue 2): derived constants,
// restitution and contact duration of head-on impacts, oblique impacts (Walton's sliding
// limit), rolling and sliding on an incline.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include <granular/boundary/chute.hpp>
#include <granular/neighbour/all_pairs.hpp>
#include <granular/simulator.hpp>

using namespace granular;

TEST_CASE("derived constants of the paper's contact sets", "[contact]") {
    const auto gg = paper_grain_grain();
    const auto gw = paper_grain_wall();
    CHECK(tangential_stiffness(gg) / gg.normal_stiffness == Approx(0.341321).epsilon(2e-6));
    CHECK(tangential_stiffness(gw) / gw.normal_stiffness == Approx(0.316025).epsilon(2e-6));
    // D = 1 spheres of mass 1: m_eff = 1/2 grain-grain, 1 grain-wall
    CHECK(contact_duration(gg.normal_stiffness, gg.normal_restitution, 0.5) == Approx(4.9675e-3).epsilon(1e-4));
    CHECK(contact_duration(gw.normal_stiffness, gw.normal_restitution, 1.0) == Approx(7.0425e-3).epsilon(1e-4));
    // the tangential oscillator (mass 2/7 m_eff) has the same half-period
    for (const auto& m : {gg, gw}) {
        const double tn = contact_duration(m.normal_stiffness, m.normal_restitution, 0.5);
        const double tt = contact_duration(tangential_stiffness(m), m.tangential_restitution, 2.0 / 7.0 * 0.5);
        CHECK(tt == Approx(tn).epsilon(1e-12));
    }
    // LAMMPS-style per-unit-mass dashpots quoted in the bench state header
    CHECK(dashpot_coefficient(2e5, 0.972, 0.5) / 0.5 == Approx(11.434118234403643).epsilon(1e-12));
    CHECK(dashpot_coefficient(2e5, 0.8, 1.0) == Approx(63.370434985243826).epsilon(1e-12));
    CHECK(clipped_effective_restitution(0.972) == Approx(0.97216).margin(1e-5));
    CHECK(clipped_effective_restitution(0.8) == Approx(0.80810).margin(1e-5));
    CHECK(clipped_effective_restitution(1.0) == 1.0);
}

namespace {

struct Impact {
    double restitution;
    double duration;
};

// Two unit spheres touching at t = 0 approach with relative speed v0, no gravity.
template <class Contact>
Impact head_on_pair(double v0, const MaterialPair& mat, double dt) {
    ParticleData p;
    p.add(1, 0.5, 1.0, {10.0, 10.0, 10.0}, {0.5 * v0, 0, 0});
    p.add(2, 0.5, 1.0, {11.0, 10.0, 10.0}, {-0.5 * v0, 0, 0});
    Simulator<Contact, AllPairs, PeriodicBox> sim(p, PeriodicBox({40, 40, 40}), MaterialTable(1, mat, mat),
                                                  SimulationOptions{dt, 1, 50.0});
    std::size_t steps_in_contact = 0;
    for (int s = 0; s < 100000; ++s) {
        sim.step();
        const auto& q = sim.particles();
        if (q.x[1] - q.x[0] < 1.0) ++steps_in_contact;
        else break;
    }
    const auto& q = sim.particles();
    return {(q.vx[1] - q.vx[0]) / v0, (static_cast<double>(steps_in_contact) + 0.5) * dt};
}

// One unit sphere touching the floor at t = 0 with normal velocity -vn, tangential vt, no gravity.
template <class Contact>
std::pair<Impact, double> wall_impact(double vn, double vt, const MaterialPair& mat, double dt) {
    ParticleData p;
    p.add(1, 0.5, 1.0, {0.0, 0.0, 0.5}, {vt, 0, -vn});
    Simulator<Contact, AllPairs, FloorBoundary> sim(p, FloorBoundary({0, 0, 0}), MaterialTable(1, mat, mat),
                                                    SimulationOptions{dt, 1, 50.0});
    std::size_t steps = 0;
    for (int s = 0; s < 100000; ++s) {
        sim.step();
        if (sim.particles().z[0] < 0.5) ++steps;
        else break;
    }
    const auto& q = sim.particles();
    // contact-point velocity along x: v_x - R w_y (n = +z)
    const double ct_after = q.vx[0] - 0.5 * q.wy[0];
    return {{q.vz[0] / vn, (static_cast<double>(steps) + 0.5) * dt}, ct_after / vt};
}

} // namespace

TEST_CASE("head-on grain-grain impact: clipped restitution, independent of speed", "[contact]") {
    const auto mat = paper_grain_grain();
    const double dt = 2e-5;
    const double tc = contact_duration(mat.normal_stiffness, mat.normal_restitution, 0.5);
    const Impact ref = head_on_pair<LinearSpringDashpot>(1.0, mat, dt);
    for (double v0 : {0.1, 1.0, 10.0}) {
        const Impact r = head_on_pair<LinearSpringDashpot>(v0, mat, dt);
        CHECK(r.restitution == Approx(0.97216).margin(2e-4));
        CHECK(r.restitution == Approx(clipped_effective_restitution(mat.normal_restitution)).margin(2e-4));
        CHECK(r.restitution == Approx(ref.restitution).epsilon(1e-9));
        CHECK(std::abs(r.duration - tc) <= dt * 1.0000001);
    }
    // unclipped: the printed e_n itself
    const Impact u = head_on_pair<LinearSpringDashpotUnclipped>(1.0, mat, dt);
    CHECK(u.restitution == Approx(0.972).margin(2e-4));
}

TEST_CASE("normal grain-wall impact: clipped restitution of the wall set", "[contact]") {
    const auto mat = paper_grain_wall();
    const double dt = 2e-5;
    const double tc = contact_duration(mat.normal_stiffness, mat.normal_restitution, 1.0);
    const double e_clipped = clipped_effective_restitution(mat.normal_restitution);
    double first = 0;
    for (double v0 : {0.1, 1.0, 10.0}) {
        const auto [imp, ratio] = wall_impact<LinearSpringDashpot>(v0, 0.0, mat, dt);
        (void)ratio;
        if (v0 == 0.1) first = imp.restitution;
        // detecting the end of a clipped contact is first order in dt: 4.6e-4 high at dt = 2e-5
        CHECK(imp.restitution == Approx(0.80810).margin(6e-4));
        CHECK(imp.restitution == Approx(first).epsilon(1e-9));
        CHECK(std::abs(imp.duration - tc) <= dt);
    }
    // ... and converges to the analytic value at first order
    const double err1 = wall_impact<LinearSpringDashpot>(1.0, 0.0, mat, 2e-5).first.restitution - e_clipped;
    const double err2 = wall_impact<LinearSpringDashpot>(1.0, 0.0, mat, 1e-5).first.restitution - e_clipped;
    const double err3 = wall_impact<LinearSpringDashpot>(1.0, 0.0, mat, 2e-6).first.restitution - e_clipped;
    CHECK(err1 / err2 == Approx(2.0).margin(0.2));
    CHECK(std::abs(err3) < 6e-5);
    const auto [u, r2] = wall_impact<LinearSpringDashpotUnclipped>(1.0, 0.0, mat, dt);
    (void)r2;
    CHECK(u.restitution == Approx(0.8).margin(2e-4));
}

TEST_CASE("oblique wall impact: sticking gives e_t, gross sliding follows Walton", "[contact]") {
    auto mat = paper_grain_wall();
    const double tc = contact_duration(mat.normal_stiffness, mat.normal_restitution, 1.0);
    const double dt = tc / 500.0;
    SECTION("mu huge, unclipped normal force: contact-point tangential velocity reverses with ratio e_t") {
        mat.friction = 1e6;
        for (double vt : {0.1, 1.0}) {
            const auto [imp, ratio] = wall_impact<LinearSpringDashpotUnclipped>(1.0, vt, mat, dt);
            (void)imp;
            CHECK(ratio == Approx(-0.35).margin(3e-3));
        }
    }
    SECTION("mu huge, clipped normal force: the contact ends early, at omega t* = pi - atan(2b/(1-b^2))") {
        // The clipped normal force vanishes before the half period; the tangential oscillator
        // (same period, damping b_t = -ln(e_t)/pi in units of omega) is then at
        // v(t*)/v0 = exp(-b_t t*) (cos t* - b_t sin t*).
        mat.friction = 1e6;
        const double bn = -std::log(mat.normal_restitution) / std::numbers::pi;
        const double bt = -std::log(mat.tangential_restitution) / std::numbers::pi;
        const double ts = std::numbers::pi - std::atan2(2 * bn, 1 - bn * bn);
        const double expected = std::exp(-bt * ts) * (std::cos(ts) - bt * std::sin(ts));
        CHECK(expected == Approx(-0.38064).margin(1e-5));
        const auto [imp, ratio] = wall_impact<LinearSpringDashpot>(1.0, 1.0, mat, dt);
        (void)imp;
        CHECK(ratio == Approx(expected).margin(3e-3));
    }
    SECTION("gross sliding, v_t/v_n = 20, mu = 0.593") {
        mat.friction = 0.593;
        const auto [imp, ratio] = wall_impact<LinearSpringDashpot>(1.0, 20.0, mat, dt);
        // Walton: contact-point velocity ratio = 1 - 3.5 mu (1 + e_n) v_n / v_t, i.e. beta = -0.812
        const double walton = 1.0 - 3.5 * mat.friction * (1.0 + imp.restitution) / 20.0;
        CHECK(ratio == Approx(0.812).margin(2e-3));
        CHECK(ratio == Approx(walton).margin(1e-4));
    }
}

namespace {
// Sphere resting on an inclined floor (gravity tilted by theta), returns mean acceleration
// measured between t = 0.5 and t = 1.5 after release from rest at the equilibrium overlap.
double incline_acceleration(double theta_deg, double mu) {
    auto wall = paper_grain_wall();
    wall.friction = mu;
    const double th = theta_deg * std::numbers::pi / 180.0;
    const Vec3 g{std::sin(th), 0, -std::cos(th)};
    ParticleData p;
    p.add(1, 0.5, 1.0, {0.0, 0.0, 0.5 - std::cos(th) / wall.normal_stiffness});
    Simulator<LinearSpringDashpot, AllPairs, FloorBoundary> sim(p, FloorBoundary(g), MaterialTable(1, wall, wall),
                                                                SimulationOptions{2e-5, 100, 50.0});
    sim.run(25000);
    const double v1 = sim.particles().vx[0];
    sim.run(50000);
    const double v2 = sim.particles().vx[0];
    return (v2 - v1) / 1.0;
}
} // namespace

TEST_CASE("sphere on an incline: rolls without slip below tan(theta) = 3.5 mu, slides above", "[contact]") {
    const double th = 20.0 * std::numbers::pi / 180.0;
    CHECK(incline_acceleration(20.0, 0.593) == Approx(5.0 / 7.0 * std::sin(th)).epsilon(0.01));
    const double th2 = 30.0 * std::numbers::pi / 180.0;
    CHECK(incline_acceleration(30.0, 0.1) == Approx(std::sin(th2) - 0.1 * std::cos(th2)).epsilon(0.01));
}

TEST_CASE("LAMMPS's form of the tangential law: the same analytic impacts", "[contact][lammps]") {
    // LammpsHookeHistory (unclipped normal force, spring projected as in gran/hooke/history)
    // obeys the analytic limits: e_t while sticking, the unclipped restitution e_n head-on, and in
    // gross sliding Walton's ratio with the impulse of |F_n|: the attractive end of the unclipped
    // contact also rubs. Per unit m v_n, int |F_n| dt = (1 - e_n) + 2 e_c, where e_c (the clipped
    // restitution) is minus the normal velocity when F_n changes sign.
    auto mat = paper_grain_wall();
    const double dt = contact_duration(mat.normal_stiffness, mat.normal_restitution, 1.0) / 500.0;
    mat.friction = 1e6;
    for (double vt : {0.1, 1.0}) CHECK(wall_impact<LammpsHookeHistory>(1.0, vt, mat, dt).second == Approx(-0.35).margin(3e-3));
    const double e = wall_impact<LammpsHookeHistory>(1.0, 0.0, mat, dt).first.restitution;
    CHECK(e == Approx(0.8).margin(1e-3));  // first order in dt: +6e-4 at tc/500
    CHECK(e == wall_impact<LinearSpringDashpotUnclipped>(1.0, 0.0, mat, dt).first.restitution);
    mat.friction = 0.593;
    const double impulse = (1.0 - mat.normal_restitution) + 2.0 * clipped_effective_restitution(mat.normal_restitution);
    CHECK(wall_impact<LammpsHookeHistory>(1.0, 20.0, mat, dt).second ==
          Approx(1.0 - 3.5 * mat.friction * impulse / 20.0).margin(1e-4));
}

TEMPLATE_TEST_CASE("Coulomb bound with an attractive normal force: |F_t| = mu |F_n|, against the slip",
                   "[contact]", CoulombSpringDashpot, ProjectedCoulombSpringDashpot) {
    // An unclipped normal force is attractive at the end of a contact; the bound is mu |F_n|
    // and the friction still opposes the slip (it used to flip with the sign of F_n).
    const typename TestType::parameters p{1e5, 10.0, 0.5};
    const Vec3 n{0, 0, 1}, vt{2.0, 1.0, 0.0};
    for (double fn : {3.0, -3.0}) {
        Vec3 spring{1e-4, 0.0, 0.0};
        const Vec3 f = TestType::force(p, n, vt, fn, 1.0, spring, 1e-5);
        INFO("F_n = " << fn);
        CHECK(norm(f) == Approx(0.5 * 3.0).epsilon(1e-12));
        CHECK(dot(f, vt) < 0.0);
        // the spring is consistent with the capped force: F_t = -k_t xi - gamma_t v_t
        const Vec3 back = -p.stiffness * spring - p.damping_per_sqrt_mass * vt;
        CHECK(norm(back - f) == Approx(0.0).margin(1e-9));
    }
}

TEST_CASE("projected spring: sticking contact accumulates v_t dt; a tilted spring loses its normal part",
          "[contact][lammps]") {
    const ProjectedCoulombSpringDashpot::parameters p{2e4, 3.0, 1e6};
    const Vec3 n{0, 0, 1}, vt{0.1, -0.2, 0.0};
    const double dt = 1e-4;
    Vec3 spring{};
    for (int k = 0; k < 50; ++k) (void)ProjectedCoulombSpringDashpot::force(p, n, vt, 1.0, 1.0, spring, dt);
    CHECK(norm(spring - (50 * dt) * vt) == Approx(0.0).margin(1e-15));
    // LAMMPS projects (length not kept); the paper's law turns the spring (length kept)
    Vec3 projected{3e-3, 0.0, 4e-3}, turned = projected;
    const Vec3 f = ProjectedCoulombSpringDashpot::force(p, n, Vec3{}, 1.0, 1.0, projected, 0.0);
    (void)CoulombSpringDashpot::force(p, n, Vec3{}, 1.0, 1.0, turned, 0.0);
    CHECK(projected.x == Approx(3e-3).epsilon(1e-14));
    CHECK(projected.z == 0.0);
    CHECK(norm(f - Vec3{-p.stiffness * 3e-3, 0, 0}) == Approx(0.0).margin(1e-12));
    CHECK(turned.x == Approx(5e-3).epsilon(1e-14));
    // a zero spring over the bound (a new sliding contact at dt = 0, LAMMPS's setup) gives no force
    Vec3 zero{};
    const ProjectedCoulombSpringDashpot::parameters weak{2e4, 3.0, 0.1};
    CHECK(ProjectedCoulombSpringDashpot::force(weak, n, vt, 1.0, 1.0, zero, 0.0) == Vec3{});
}
