// The optimised simulator against a straightforward reference (issue 5): from the shared
// flowing state, the first force evaluation is compared with an independent O(N^2) scalar
// implementation of the paper's contact law written out here, and 100 steps with the Verlet
// list (sorting, touch pass, wall candidates) against the all-pairs simulator.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <numbers>
#include <set>
#include <unordered_map>

#include <granular/bench_state.hpp>

using namespace granular;

namespace {

const std::string bench_path = std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt";

struct Reference {
    std::vector<Vec3> force, torque;
    std::set<std::pair<std::int64_t, std::int64_t>> contacts;
};

// Linear spring-dashpot with clipping and Coulomb friction for a fresh contact whose spring has
// grown by v_t dt (dt = 0 in the evaluation at construction, which advances no spring).
void reference_contact(const MaterialPair& m, double meff, const Vec3& n, double overlap, const Vec3& vrel,
                       double dt, Vec3& f, Vec3& ft) {
    const double pi2 = std::numbers::pi * std::numbers::pi;
    const double len = std::log(m.normal_restitution), let = std::log(m.tangential_restitution);
    const double kn = m.normal_stiffness;
    const double kt = 2.0 * kn * (pi2 + let * let) / (7.0 * (pi2 + len * len));
    const double gn = -2.0 * len * std::sqrt(meff * kn / (pi2 + len * len));
    const double gt = -2.0 * let * std::sqrt(2.0 / 7.0 * meff * kt / (pi2 + let * let));
    const double vn = dot(vrel, n);
    const double fn = std::max(0.0, kn * overlap - gn * vn);
    const Vec3 vt = vrel - vn * n;
    ft = -kt * (dt * vt) - gt * vt;
    const double ftm = norm(ft);
    if (ftm > m.friction * fn) ft = (m.friction * fn / ftm) * ft;
    f = fn * n + ft;
}

Reference reference_forces(const ParticleData& p, const MaterialTable& mat, double L, double W, double angle,
                           double dt) {
    const std::size_t n = p.size();
    Reference r;
    r.force.assign(n, {});
    r.torque.assign(n, {});
    const double th = angle * std::numbers::pi / 180.0;
    const Vec3 g{std::sin(th), 0.0, -std::cos(th)};
    for (std::size_t i = 0; i < n; ++i) r.force[i] = p.mass[i] * g;
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t j = i + 1; j < n; ++j) {
            Vec3 d = p.position(i) - p.position(j);
            d.x -= L * std::round(d.x / L);
            const double dist = norm(d);
            const double ri = p.radius[i], rj = p.radius[j];
            if (dist >= ri + rj) continue;
            r.contacts.insert({std::min(p.id[i], p.id[j]), std::max(p.id[i], p.id[j])});
            const Vec3 nn = (1.0 / dist) * d;
            const Vec3 vrel = p.velocity(i) - p.velocity(j) - cross(ri * p.angular_velocity(i) + rj * p.angular_velocity(j), nn);
            Vec3 f, ft;
            reference_contact(mat.pair(0, 0), p.mass[i] * p.mass[j] / (p.mass[i] + p.mass[j]), nn, ri + rj - dist,
                              vrel, dt, f, ft);
            r.force[i] += f;
            r.force[j] -= f;
            r.torque[i] -= ri * cross(nn, ft);
            r.torque[j] -= rj * cross(nn, ft);
        }
    // walls: y = 0 (normal +y), y = W (-y), floor z = 0 (+z)
    for (std::size_t i = 0; i < n; ++i) {
        const double ri = p.radius[i];
        const double dists[3] = {p.y[i], W - p.y[i], p.z[i]};
        const Vec3 normals[3] = {{0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
        for (int w = 0; w < 3; ++w) {
            if (dists[w] >= ri) continue;
            const Vec3 vrel = p.velocity(i) - ri * cross(p.angular_velocity(i), normals[w]);
            Vec3 f, ft;
            reference_contact(mat.wall(0), p.mass[i], normals[w], ri - dists[w], vrel, dt, f, ft);
            r.force[i] += f;
            r.torque[i] -= ri * cross(normals[w], ft);
        }
    }
    return r;
}

} // namespace

TEST_CASE("first force evaluation equals an independent scalar O(N^2) reference", "[reference]") {
    if (!std::ifstream(bench_path)) { WARN("shared bench state not found: " << bench_path); return; }
    auto s = setup_from_state_file(bench_path);
    const double dt = 2e-5;
    // the state file carries no springs, and the evaluation at construction does not advance them
    const Reference ref = reference_forces(s.state.particles, s.materials, s.length, s.width, s.angle, 0.0);
    ChuteSimulation sim(s.state.particles, ChuteBoundary(s.length, s.width, s.angle), s.materials,
                        SimulationOptions{dt}, VerletList(0.1));
    const auto& p = sim.particles();  // spatially sorted: match by id
    std::unordered_map<std::int64_t, std::size_t> input_index;
    for (std::size_t i = 0; i < s.state.particles.size(); ++i) input_index[s.state.particles.id[i]] = i;
    std::set<std::pair<std::int64_t, std::int64_t>> contacts;
    // the pairs of the simulator's list that overlap (the springs are all zero: nothing to tell
    // touching pairs by); the reference set comes from all N^2 pairs
    for (std::size_t k = 0; k < sim.pairs().size(); ++k) {
        const std::size_t i = sim.pairs().first[k], j = sim.pairs().second[k];
        Vec3 d = p.position(i) - p.position(j);
        d.x -= s.length * std::round(d.x / s.length);
        if (norm(d) < p.radius[i] + p.radius[j])
            contacts.insert({std::min(p.id[sim.pairs().first[k]], p.id[sim.pairs().second[k]]),
                             std::max(p.id[sim.pairs().first[k]], p.id[sim.pairs().second[k]])});
    }
    REQUIRE(ref.contacts.size() > 1000);
    CHECK(sim.contact_count() == ref.contacts.size());
    CHECK(contacts == ref.contacts);
    double worst = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
        const std::size_t q = input_index.at(p.id[i]);
        const Vec3 df = p.force(i) - ref.force[q], dtq = p.torque(i) - ref.torque[q];
        worst = std::max({worst, norm(df) / (norm(ref.force[q]) + 1.0), norm(dtq) / (norm(ref.torque[q]) + 1.0)});
    }
    CHECK(worst < 1e-12);
}

TEST_CASE("100 optimised steps agree with the all-pairs simulator", "[reference]") {
    if (!std::ifstream(bench_path)) { WARN("shared bench state not found: " << bench_path); return; }
    auto s = setup_from_state_file(bench_path);
    const ChuteBoundary b(s.length, s.width, s.angle);
    Simulator<LinearSpringDashpot, VerletList, ChuteBoundary> fast(s.state.particles, b, s.materials, {}, VerletList(0.1));
    SimulationOptions plain;
    plain.sort_every = 0;  // the reference keeps the input order
    Simulator<LinearSpringDashpot, AllPairs, ChuteBoundary> slow(s.state.particles, b, s.materials, plain);
    fast.run(100);
    slow.run(100);
    const auto a = measure_flow(fast.particles(), s.length), r = measure_flow(slow.particles(), s.length);
    CHECK(a.kinetic_translational == Approx(r.kinetic_translational).epsilon(1e-9));
    CHECK(a.kinetic_rotational == Approx(r.kinetic_rotational).epsilon(1e-9));
    CHECK(a.mass_flow == Approx(r.mass_flow).epsilon(1e-9));
    CHECK(a.com_height == Approx(r.com_height).epsilon(1e-9));
    CHECK(fast.contact_count() == slow.contact_count());
}
