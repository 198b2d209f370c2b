// Neighbour search policies against the O(N^2) reference, and contact history carried
// across rebuilds (issue 2).
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <string>
#include <utility>

#ifdef _OPENMP
#include <omp.h>
#endif

#include <granular/chute.hpp>
#include <granular/random.hpp>

#include "support/settling_bed.hpp"

using namespace granular;

namespace {

// random polydisperse spheres (radii 0.3..0.7), overlapping allowed, in the given domain
ParticleData random_particles(std::size_t n, const Domain& d, std::uint64_t seed, double zmax) {
    random_engine rng(seed);
    ParticleData p;
    for (std::size_t i = 0; i < n; ++i) {
        const double r = uniform(rng, 0.3, 0.7);
        const double hi_z = d.periodic[2] ? d.upper[2] : zmax;
        p.add(static_cast<std::int64_t>(i + 1), r, sphere_mass(r, 1.0),
              {uniform(rng, d.lower[0], d.upper[0]), uniform(rng, d.lower[1], d.upper[1]), uniform(rng, 0.0, hi_z)});
    }
    return p;
}

// the cell list of p on 1, 2 and 3 threads against ref, the all-pairs list of the same skin:
// the same rows in the same canonical order
void check_cell_lists(const ParticleData& p, const Domain& d, double skin, const PairList& ref) {
    for (int threads : {1, 2, 3}) {
        CellGrid grid;
        grid.set_threads(threads);
        PairList cells;
        grid.build_pairs(p, d, skin, cells);
        INFO("threads " << threads);
        CHECK(cells.first == ref.first);
        CHECK(cells.second == ref.second);
    }
}

// pairs (by id) whose spheres overlap, from a candidate list
std::set<std::pair<std::int64_t, std::int64_t>> contact_set(const ParticleData& p, const Domain& d, const PairList& l) {
    const auto L = d.periods();
    const auto inv = d.inverse_periods();
    std::set<std::pair<std::int64_t, std::int64_t>> s;
    for (std::size_t k = 0; k < l.size(); ++k) {
        const auto i = l.first[k], j = l.second[k];
        REQUIRE(i < j);
        const double dx = minimum_image(p.x[i] - p.x[j], L[0], inv[0]);
        const double dy = minimum_image(p.y[i] - p.y[j], L[1], inv[1]);
        const double dz = minimum_image(p.z[i] - p.z[j], L[2], inv[2]);
        const double rs = p.radius[i] + p.radius[j];
        if (dx * dx + dy * dy + dz * dz < rs * rs) s.insert({std::min(p.id[i], p.id[j]), std::max(p.id[i], p.id[j])});
    }
    return s;
}

std::size_t duplicates(const PairList& l) {
    std::set<std::pair<std::uint32_t, std::uint32_t>> s;
    for (std::size_t k = 0; k < l.size(); ++k) s.insert({l.first[k], l.second[k]});
    return l.size() - s.size();
}

using testing::settling_bed;
using testing::settling_materials;
using testing::settling_dt;

} // namespace

TEST_CASE("linked cells and Verlet lists find exactly the all-pairs contacts", "[neighbour]") {
    const Domain chute{{0, 0, 0}, {12, 9, 0}, {true, false, false}};
    const Domain box{{0, 0, 0}, {7, 8, 9}, {true, true, true}};
    const Domain tiny{{0, 0, 0}, {3.6, 3.5, 3.45}, {true, true, true}};  // 1-2 cells per periodic axis
    int seed = 1;
    for (const Domain* d : {&chute, &box, &tiny}) {
        for (std::size_t n : {50u, 400u}) {
            const auto p = random_particles(n, *d, static_cast<std::uint64_t>(seed++), 8.0);
            PairList ref, cells, verlet;
            AllPairs().update(p, *d, ref);
            LinkedCells().update(p, *d, cells);
            VerletList vl(0.3);
            vl.update(p, *d, verlet);
            const auto s_ref = contact_set(p, *d, ref);
            REQUIRE(!s_ref.empty());
            CHECK(contact_set(p, *d, cells) == s_ref);
            CHECK(contact_set(p, *d, verlet) == s_ref);
            CHECK(cells.size() == ref.size());  // no skin: exactly the same candidate count
            CHECK(duplicates(cells) == 0);
            CHECK(duplicates(verlet) == 0);
            // move every particle by less than skin/2: no rebuild, still exact
            auto q = p;
            random_engine rng(99);
            for (std::size_t i = 0; i < q.size(); ++i) {
                q.x[i] += uniform(rng, -0.08, 0.08);
                q.y[i] += uniform(rng, -0.08, 0.08);
                q.z[i] += uniform(rng, -0.08, 0.08);
            }
            CHECK_FALSE(vl.update(q, *d, verlet));
            PairList ref2;
            AllPairs().update(q, *d, ref2);
            CHECK(contact_set(q, *d, verlet) == contact_set(q, *d, ref2));
            // a displacement beyond skin/2 triggers a rebuild
            q.z[0] += 0.2;
            CHECK(vl.update(q, *d, verlet));
        }
    }
}

TEST_CASE("cell lists equal the all-pairs list pair for pair, for any thread count and stencil", "[neighbour]") {
    // half stencil (>= 3 cells on every periodic axis), exactly 3 cells on periodic axes (the
    // wrap-around edge case of the half stencil), and the full-stencil fallback (1-2 cells);
    // the half stencil's runs of cells are clipped at the ends of an open x and wrapped on a
    // periodic y and z (CellGrid::forward_runs)
    const Domain chute{{0, 0, 0}, {12, 9, 0}, {true, false, false}};
    const Domain three{{0, 0, 0}, {6.0, 6.2, 6.4}, {true, true, true}};  // 3 cells of >= 2 r_max + skin = 2
    const Domain tiny{{0, 0, 0}, {4.1, 4.2, 4.3}, {true, true, true}};  // 2 cells per axis
    const Domain open_x{{0, 0, 0}, {9, 10, 8.4}, {false, true, true}};  // 4 to 5 cells per axis
    int seed = 11;
    for (const Domain* d : {&chute, &three, &tiny, &open_x}) {
        const auto p = random_particles(300, *d, static_cast<std::uint64_t>(seed++), 8.0);
        PairList ref;
        AllPairs(0.6).update(p, *d, ref);
        REQUIRE(ref.size() > 100);
        check_cell_lists(p, *d, 0.6, ref);
    }
    SECTION("a list long enough for the threaded sort (rows split between threads)") {
        const Domain wide{{0, 0, 0}, {30, 30, 0}, {true, false, false}};
        const auto p = random_particles(4000, wide, 29, 6.0);
        PairList ref;
        AllPairs(0.6).update(p, wide, ref);
        REQUIRE(ref.size() > 8192);  // CellGrid sorts rows on several threads above this
        check_cell_lists(p, wide, 0.6, ref);
    }
}

TEST_CASE("cells crowded with small grains around one large one: the cell list equals all pairs", "[neighbour]") {
    // one grain of radius 2 sets cells of 2 (2 r_max) + skin = 4.3 D; 3 000 grains of radius
    // 0.1-0.2 put about 30 in each cell, so a grain has hundreds of candidates: many vectors
    // per candidate range, and the staged range of a cell and its forward runs (cell_grid.hpp)
    // grows several times during a scan
    const Domain box{{0, 0, 0}, {26, 22, 0}, {true, false, false}};
    random_engine rng(77);
    ParticleData p;
    p.add(1, 2.0, sphere_mass(2.0, 1.0), {13.0, 11.0, 5.0});
    for (std::size_t i = 0; i < 3000; ++i) {
        const double r = uniform(rng, 0.1, 0.2);
        p.add(static_cast<std::int64_t>(i + 2), r, sphere_mass(r, 1.0),
              {uniform(rng, 0.0, 26.0), uniform(rng, 0.0, 22.0), uniform(rng, 0.0, 10.0)});
    }
    PairList ref;
    AllPairs(0.3).update(p, box, ref);
    REQUIRE(ref.size() > 500);
    CellGrid grid;
    PairList cells;
    grid.build_pairs(p, box, 0.3, cells);
    REQUIRE(grid.dims()[0] >= 3);  // the half stencil
    check_cell_lists(p, box, 0.3, ref);
}

TEST_CASE("pairs at the cutoff are decided as in double precision, also where floats are coarse", "[neighbour]") {
    // The cell list tests candidates on a single-precision copy of the positions and decides
    // those within its rounding band in double precision. Pairs 1e-9 of the cutoff inside or
    // outside it, at x = 1, 3000 and across the periodic seam of a 6000-long cell (float
    // spacing 2.4e-4 to 4.9e-4 there, so the float test alone cannot tell them apart).
    const Domain d{{0, 0, 0}, {6000, 9, 0}, {true, false, false}};
    const double skin = 0.1, ra = 0.5, rb = 0.3, rc = ra + rb + skin;
    ParticleData p;
    std::set<std::pair<std::int64_t, std::int64_t>> expected;
    std::int64_t id = 1;
    for (const double x0 : {1.0, 2999.7, 5999.6})
        for (const Vec3 dir : {Vec3{1, 0, 0}, Vec3{0, 1, 0}, (1.0 / std::sqrt(3.0)) * Vec3{1, 1, 1}})
            for (const double rel : {-1e-9, 1e-9}) {
                const double s = rc * (1.0 + rel);
                const double y0 = 2.0 + 4.0 * static_cast<double>(id % 2), z0 = 5.0 * static_cast<double>(id);
                double xb = x0 + s * dir.x;
                if (xb >= 6000.0) xb -= 6000.0;  // the partner across the seam
                p.add(id, ra, 1.0, {x0, y0, z0});
                p.add(id + 1, rb, 1.0, {xb, y0 + s * dir.y, z0 + s * dir.z});
                if (rel < 0) expected.insert({id, id + 1});
                id += 2;
            }
    PairList ref;
    AllPairs(skin).update(p, d, ref);
    for (const int threads : {1, 2}) {
        CellGrid grid;
        grid.set_threads(threads);
        PairList cells;
        grid.build_pairs(p, d, skin, cells);
        std::set<std::pair<std::int64_t, std::int64_t>> found;
        for (std::size_t k = 0; k < cells.size(); ++k) found.insert({p.id[cells.first[k]], p.id[cells.second[k]]});
        CHECK(found == expected);
        CHECK(cells.first == ref.first);
        CHECK(cells.second == ref.second);
    }
    CHECK(expected.size() == 9);
}

TEST_CASE("a cell grid reused with kept buffers builds the same lists as a fresh one", "[neighbour]") {
    // kept buffers hold the last build's bins and candidates: builds of other particle sets
    // (more, then fewer particles, other domains) must not see them
    const Domain chute{{0, 0, 0}, {12, 9, 0}, {true, false, false}};
    const Domain box{{0, 0, 0}, {6.0, 6.2, 6.4}, {true, true, true}};
    const std::pair<const Domain*, std::size_t> cases[] = {{&chute, 300}, {&box, 120}, {&chute, 500}, {&chute, 40}};
    for (int threads : {1, 2}) {
        CellGrid kept, released;
        kept.set_threads(threads);
        released.set_threads(threads);
        released.keep_buffers(false);
        REQUIRE(kept.keeps_buffers());
        std::uint64_t seed = 40;
        for (const auto& [d, n] : cases) {
            const auto p = random_particles(n, *d, seed++, 8.0);
            PairList ref, a, b;
            AllPairs(0.6).update(p, *d, ref);
            kept.build_pairs(p, *d, 0.6, a);
            released.build_pairs(p, *d, 0.6, b);
            CHECK(a.first == ref.first);
            CHECK(a.second == ref.second);
            CHECK(b.first == ref.first);
            CHECK(b.second == ref.second);
            CHECK(released.memory_bytes() < kept.memory_bytes());
        }
    }
}

TEST_CASE("a cell grid's kept buffers do not depend on which thread scans which cells", "[neighbour][threads]") {
    // The candidate scan's buffers are per part of the grid, not per thread: the memory held
    // after a build is a function of the particles and the thread count. Reference: the same
    // builds with the 2-thread grid's scan run by one thread (a nested region with one active
    // level), where one thread finds every pair. With one buffer per thread, that thread's
    // buffer grew to hold them all and the memory differed. A bed 12 high has fewer slabs
    // than parts (one part per slab); one 60 high has more (parts of modelled work, with
    // boundaries inside slabs).
    for (const double height : {12.0, 60.0}) {
        const Domain chute{{0, 0, 0}, {30, 9, 0}, {true, false, false}};
        CellGrid both, one;  // scanned by two threads, and by one thread
        both.set_threads(2);
        one.set_threads(2);
        PairList a, b, ref;
        for (std::uint64_t seed = 70; seed < 76; ++seed) {
            // dense at the base, dilute above (the scan's work is uneven in z), more grains each time
            auto p = random_particles(1200 + 150 * (seed - 70), chute, seed, height);
            for (std::size_t i = 0; i < p.size(); ++i) p.z[i] = height * std::pow(p.z[i] / height, 2.0);
            AllPairs(0.2).update(p, chute, ref);
            both.build_pairs(p, chute, 0.2, a);
#ifdef _OPENMP
            const int levels = omp_get_max_active_levels();
            omp_set_max_active_levels(1);
#pragma omp parallel num_threads(2)
            {
#pragma omp single
                one.build_pairs(p, chute, 0.2, b);
            }
            omp_set_max_active_levels(levels);
#else
            one.build_pairs(p, chute, 0.2, b);
#endif
            INFO("height " << height << ", seed " << seed << ", " << p.size() << " grains, " << ref.size() << " pairs, "
                           << both.dims()[2] << " slabs");
            CHECK(both.dims()[2] == one.dims()[2]);
            CHECK((height < 30.0 ? both.dims()[2] < 16 : both.dims()[2] > 16));
            CHECK(a.first == ref.first);
            CHECK(a.second == ref.second);
            CHECK(b.first == ref.first);
            CHECK(b.second == ref.second);
            CHECK(both.memory_bytes() == one.memory_bytes());
        }
    }
}

TEST_CASE("Verlet rebuild test is conservative with single-precision reference positions", "[neighbour]") {
    // far from the origin a float reference is off by up to |x| 2^-24 (3e-4 at x = 5000):
    // a displacement just beyond skin/2 must still trigger a rebuild, a clearly smaller one not
    const Domain open{{0, 0, 0}, {0, 0, 0}, {false, false, false}};
    const double skin = 0.1;
    for (double x0 : {0.3, 5000.3, 5000.3 + 1.0 / 3.0}) {
        ParticleData p;
        p.add(1, 0.5, 1.0, {x0, 1.0, 1.0});
        p.add(2, 0.5, 1.0, {x0 + 3.0, 1.0, 1.0});
        VerletList vl(skin);
        PairList l;
        REQUIRE(vl.update(p, open, l));
        auto q = p;
        q.x[0] = x0 + 0.5 * skin + 1e-9;  // just beyond skin/2
        CHECK(vl.moved_beyond_half_skin(q, open, 0, q.size()));
        q.x[0] = x0 - 0.5 * skin - 1e-9;
        CHECK(vl.moved_beyond_half_skin(q, open, 0, q.size()));
        q.x[0] = x0 + 0.45 * skin;  // within skin/2 by far more than the rounding
        CHECK_FALSE(vl.moved_beyond_half_skin(q, open, 0, q.size()));
        CHECK_FALSE(vl.update(q, open, l));
    }
}

TEST_CASE("the one-step-ahead rebuild bound never misses a rebuild that the next test makes", "[neighbour]") {
    // may_move_beyond_half_skin(max2, drift, U_then) must say yes whenever some particle,
    // displaced by at most sqrt(max2) from its reference (frame shift U_then removed), moves by
    // at most `drift` more and the next rebuild test (with the frame shift of then) fires. Random
    // displacements and steps along a periodic x (with the frame shift following a uniform
    // drift, wrapped past L/2) and across it; and it must not say yes far inside skin/2.
    const Domain chute{{0, 0, 0}, {12, 9, 0}, {true, false, false}};
    const auto p = random_particles(300, chute, 11, 8.0);
    const double skin = 0.2;
    random_engine rng(3);
    std::size_t fired = 0, said_no = 0;
    for (int trial = 0; trial < 400; ++trial) {
        VerletList vl(skin);
        PairList list;
        REQUIRE(vl.update(p, chute, list));
        // a uniform drift of the flow, learned by the frame estimate over a few updates
        const double flow = uniform(rng, 0.0, 0.02);
        auto q = p;
        auto shift_all = [&](double by) {
            for (std::size_t i = 0; i < q.size(); ++i) q.x[i] = q.x[i] + by - 12.0 * std::floor((q.x[i] + by) / 12.0);
        };
        const int updates = static_cast<int>(uniform(rng, 1.0, 400.0));
        for (int t = 0; t < updates; ++t) {
            shift_all(flow);
            if (vl.moved_beyond_half_skin(q, chute, 0, q.size())) break;
            vl.keep(q, chute);
        }
        if (vl.moved_beyond_half_skin(q, chute, 0, q.size())) continue;  // the flow alone outran the estimate
        // random extra displacements within the allowed half skin
        for (std::size_t i = 0; i < q.size(); i += 7) {
            q.y[i] += uniform(rng, -0.5, 0.5) * 0.1 * skin;
            q.z[i] += uniform(rng, -0.5, 0.5) * 0.1 * skin;
        }
        if (vl.moved_beyond_half_skin(q, chute, 0, q.size())) continue;
        const double max2 = vl.max_displacement2(q, chute, 0, q.size());
        const auto shift_then = vl.frame_shift();
        // one more step: the flow, plus a random move of up to `drift` for some particles
        const double drift = uniform(rng, 0.0, 0.6 * skin);
        auto r = q;
        double moved2 = 0.0;  // the largest squared move of a particle in this step
        for (std::size_t i = 0; i < r.size(); ++i) {
            Vec3 m{flow, 0.0, 0.0};
            if (i % 5 == 0) {
                const Vec3 dir{uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0)};
                const double len = std::sqrt(dot(dir, dir));
                if (len > 0.0) m = m + (uniform(rng, 0.0, drift) / len) * dir;
            }
            moved2 = std::max(moved2, dot(m, m));
            const double x = r.x[i] + m.x;
            r.x[i] = x - 12.0 * std::floor(x / 12.0);
            r.y[i] += m.y;
            r.z[i] += m.z;
        }
        vl.keep(q, chute);  // the frame estimate moves on before the next test, as in the simulator
        const bool next_test_fires = vl.moved_beyond_half_skin(r, chute, 0, r.size());
        const bool may = vl.may_move_beyond_half_skin(max2, std::sqrt(moved2), shift_then, chute);
        if (next_test_fires) {
            ++fired;
            CHECK(may);
        }
        if (!may) ++said_no;
        // far inside: the bound is not trivially "always yes"
        const double inside = 0.5 * skin - std::sqrt(max2) - 0.01 * skin;
        if (inside > 0.0) CHECK_FALSE(vl.may_move_beyond_half_skin(max2, 0.5 * inside, vl.frame_shift(), chute));
    }
    CHECK(fired > 20);    // the cases that matter occurred
    CHECK(said_no > 20);  // and the bound let many steps go on

    // The frame shift alone: after a uniform flow the estimate goes on moving when the grains
    // stop, so a grain that does not move at all can pass skin/2 in the frame: the bound must
    // count the shift's change even with no drift.
    VerletList vl(skin);
    PairList list;
    REQUIRE(vl.update(p, chute, list));
    auto q = p;
    for (int t = 0; t < 6; ++t) {
        for (std::size_t i = 0; i < q.size(); ++i) q.x[i] = q.x[i] + 0.02 - 12.0 * std::floor((q.x[i] + 0.02) / 12.0);
        vl.keep(q, chute);
    }
    const double U = vl.frame_shift()[0];
    VerletList after = vl;
    after.keep(q, chute);  // the grains stood still: the estimate moves on
    const double dU = after.frame_shift()[0] - U;
    REQUIRE(std::abs(dU) > 0.015);
    // grain 1 (not in the estimate's sample) 0.09 from the frame, on the side the frame leaves
    const double x1 = p.x[1] + U - std::copysign(0.09, dU);
    q.x[1] = x1 - 12.0 * std::floor(x1 / 12.0);
    REQUIRE_FALSE(vl.moved_beyond_half_skin(q, chute, 0, q.size()));
    const double max2 = vl.max_displacement2(q, chute, 0, q.size());
    const auto shift_then = vl.frame_shift();
    vl.keep(q, chute);
    REQUIRE(vl.frame_shift()[0] == after.frame_shift()[0]);
    CHECK(vl.moved_beyond_half_skin(q, chute, 0, q.size()));           // the next test fires
    CHECK(vl.may_move_beyond_half_skin(max2, 0.0, shift_then, chute));  // and the bound saw it coming
}

TEST_CASE("Verlet list in the moving frame: a uniform drift along a periodic axis needs no rebuild",
          "[neighbour]") {
    // Distances do not change when all particles move by the same U along the periodic axis,
    // so the rebuild test measures displacements from the flow (see verlet_list.hpp). Here the
    // grains drift by 0.05 D per update, 10 D in all (past L/2: the wrap of x and of U), each with
    // a fixed offset of up to 0.03 D per axis: the list must never be rebuilt and must hold every
    // contact of the all-pairs reference at every update; a grain moving skin/2 against the
    // flow, or across it, forces a rebuild.
    const Domain chute{{0, 0, 0}, {12, 9, 0}, {true, false, false}};
    const auto p = random_particles(400, chute, 7, 8.0);
    VerletList vl(0.3);
    PairList list;
    REQUIRE(vl.update(p, chute, list));
    random_engine rng(5);
    std::vector<Vec3> offset(p.size());
    for (auto& o : offset) o = {uniform(rng, -0.03, 0.03), uniform(rng, -0.03, 0.03), uniform(rng, -0.03, 0.03)};
    auto q = p;
    auto place = [&](int t) {
        for (std::size_t i = 0; i < q.size(); ++i) {
            const double x = p.x[i] + offset[i].x + 0.05 * t;
            q.x[i] = x - 12.0 * std::floor(x / 12.0);
            q.y[i] = p.y[i] + offset[i].y;
            q.z[i] = p.z[i] + offset[i].z;
        }
    };
    std::size_t mismatches = 0;
    for (int t = 1; t <= 200; ++t) {
        place(t);
        CHECK_FALSE(vl.update(q, chute, list));
        PairList ref;
        AllPairs().update(q, chute, ref);
        if (contact_set(q, chute, list) != contact_set(q, chute, ref)) ++mismatches;
    }
    CHECK(mismatches == 0);
    CHECK(vl.rebuild_count() == 1);
    CHECK(std::abs(vl.frame_shift()[0] - (10.05 - 12.0)) < 0.06);  // U wrapped into [-L/2, L/2]
    CHECK(vl.frame_shift()[1] == 0.0);                              // no shift across the flow
    auto against = q;
    against.x[3] = q.x[3] - 0.2;  // 0.2 back against the flow: beyond skin/2 = 0.15 from U
    CHECK(vl.update(against, chute, list));
    place(200);
    REQUIRE(vl.update(q, chute, list));  // fresh build at the drifted positions
    place(201);
    auto across = q;
    across.y[5] += 0.2;
    CHECK(vl.update(across, chute, list));
}

TEST_CASE("the frame sample checks its range and the list's reference", "[neighbour]") {
    const Domain chute{{0, 0, 0}, {12, 9, 0}, {true, false, false}};
    const auto p = random_particles(100, chute, 5, 8.0);
    VerletList vl(0.3);
    PairList list;
    VerletList::FrameSample s;
    // no list yet: no reference to measure deviations from
    CHECK_THROWS_WITH(vl.sample_frame(p, chute, 0, 10, s), Catch::Contains("no reference"));
    vl.keep(p, chute);  // nothing to follow: the shift stays
    CHECK(vl.frame_shift()[0] == 0.0);
    REQUIRE(vl.update(p, chute, list));
    CHECK_NOTHROW(vl.sample_frame(p, chute, 0, 100, s));
    CHECK_NOTHROW(vl.sample_frame(p, chute, 100, 100, s));
    CHECK_THROWS_WITH(vl.sample_frame(p, chute, 0, 101, s), Catch::Contains("[0, 101)") && Catch::Contains("<= 100"));
    CHECK_THROWS_AS(vl.sample_frame(p, chute, 7, 6, s), parameter_error);
    // another particle set than the list's: no reference for it
    const auto other = random_particles(101, chute, 6, 8.0);
    CHECK_THROWS_WITH(vl.sample_frame(other, chute, 0, 1, s), Catch::Contains("101 particles"));
}

TEST_CASE("the frame estimate sampled in pieces equals the one sampled at once", "[neighbour]") {
    // Grains drifting along the periodic x by 0.05 D per update, each with its own offset. One
    // list follows the flow from all particles at once (keep(p, d)); the other from samples of
    // uneven ranges (most not starting at a multiple of the sample stride, some shorter than
    // it), taken in a shuffled order and merged, as the simulator's cache-blocked and threaded
    // begin pass takes them: the same shift, bit for bit, at every update, and the flow's drift.
    const Domain chute{{0, 0, 0}, {12, 9, 0}, {true, false, false}};
    const auto p = random_particles(400, chute, 11, 8.0);
    VerletList whole(0.3), pieces(0.3);
    PairList list_whole, list_pieces;
    REQUIRE(whole.update(p, chute, list_whole));
    REQUIRE(pieces.update(p, chute, list_pieces));
    random_engine rng(17);
    auto q = p;
    std::vector<double> offset(p.size());
    for (auto& o : offset) o = uniform(rng, -0.03, 0.03);
    std::size_t differ = 0;
    for (int t = 1; t <= 100; ++t) {
        for (std::size_t i = 0; i < q.size(); ++i) {
            const double x = p.x[i] + offset[i] + 0.05 * t;
            q.x[i] = x - 12.0 * std::floor(x / 12.0);
        }
        whole.keep(q, chute);
        std::vector<std::size_t> cuts{0, q.size()};
        for (int k = 0; k < 9; ++k) cuts.push_back(static_cast<std::size_t>(uniform(rng, 0.0, 400.0)));
        cuts.push_back(122);  // [122, 122 + a few): a short range, maybe without a sample
        cuts.push_back(125);
        std::sort(cuts.begin(), cuts.end());
        std::vector<std::pair<std::size_t, std::size_t>> ranges;
        for (std::size_t k = 0; k + 1 < cuts.size(); ++k) ranges.emplace_back(cuts[k], cuts[k + 1]);
        std::shuffle(ranges.begin(), ranges.end(), rng);
        VerletList::FrameSample total;
        for (const auto& [b, e] : ranges) {
            VerletList::FrameSample s;
            pieces.sample_frame(q, chute, b, e, s);
            total.merge(s);
        }
        pieces.keep(total, chute);
        if (whole.frame_shift() != pieces.frame_shift()) ++differ;
    }
    CHECK(differ == 0);
    CHECK(std::abs(pieces.frame_shift()[0] - 5.05) < 0.06);  // 100 updates of 0.05, one ahead
    CHECK(pieces.frame_shift()[1] == 0.0);
    // no particle sampled: the estimate stays
    const auto before = pieces.frame_shift();
    pieces.keep(VerletList::FrameSample{}, chute);
    CHECK(pieces.frame_shift() == before);
}

TEST_CASE("no frame shift along an axis that a wall is normal to", "[neighbour]") {
    // The simulator forbids the shift across its walls (the wall candidate lists need the
    // displacements relative to the wall): the chute's walls are normal to y and z, so only x
    // may shift; a list told that x has a wall too rebuilds under a uniform drift along x.
    const ChuteParameters c = testing::settling_bed(6, 6, 1);
    auto sim = make_chute_simulation(c);
    CHECK(sim.neighbours().frame_shift_allowed() == std::array<bool, 3>{true, false, false});
    const Domain chute{{0, 0, 0}, {12, 9, 0}, {true, false, false}};
    const auto p = random_particles(200, chute, 3, 8.0);
    VerletList vl(0.3);
    vl.allow_frame_shift({false, true, true});
    PairList list;
    REQUIRE(vl.update(p, chute, list));
    auto q = p;
    bool rebuilt = false;
    for (int t = 1; t <= 10 && !rebuilt; ++t) {
        for (std::size_t i = 0; i < q.size(); ++i) q.x[i] = std::fmod(p.x[i] + 0.05 * t, 12.0);
        rebuilt = vl.update(q, chute, list);
    }
    CHECK(rebuilt);
    CHECK(vl.frame_shift()[0] == 0.0);
}

TEST_CASE("periodic length shorter than two cutoffs is rejected", "[neighbour]") {
    const Domain d{{0, 0, 0}, {1.5, 9, 0}, {true, false, false}};
    const auto p = random_particles(10, d, 3, 4.0);
    PairList l;
    CHECK_THROWS_WITH(LinkedCells().update(p, d, l), Catch::Contains("periodic length") && Catch::Contains("1.5"));
}

TEST_CASE("contact history survives rebuilds and particle reordering", "[neighbour][history]") {
    auto sim = make_chute_simulation(settling_bed(6, 6, 3), settling_materials(), SimulationOptions{settling_dt});
    sim.run(25000);  // grains have landed and are in sustained contact
    REQUIRE(sim.contact_count() > 50);
    const auto& p = sim.particles();
    std::map<std::pair<std::int64_t, std::int64_t>, Vec3> before;
    const auto h = sim.pairs().history();
    for (std::size_t k = 0; k < sim.pairs().size(); ++k)
        if (!(h[k] == Vec3{})) before[{p.id[sim.pairs().first[k]], p.id[sim.pairs().second[k]]}] = h[k];
    REQUIRE(before.size() > 50);

    SECTION("forced rebuild keeps every spring bit for bit") {
        PairList copy = sim.pairs();
        CellGrid grid;
        grid.build_pairs(p, sim.boundary().domain(), 0.1, copy);
        REQUIRE(copy.invariant_violation().empty());
        const auto ch = copy.history();
        std::size_t matched = 0;
        for (std::size_t k = 0; k < copy.size(); ++k) {
            auto it = before.find({p.id[copy.first[k]], p.id[copy.second[k]]});
            if (it != before.end()) {
                CHECK(ch[k] == it->second);
                ++matched;
            } else {
                CHECK(ch[k] == Vec3{});
            }
        }
        CHECK(matched == before.size());
    }
    SECTION("after a permutation and remap, springs follow the ids (sign flips with orientation)") {
        ParticleData q = p;
        std::vector<std::size_t> order(q.size());
        for (std::size_t i = 0; i < order.size(); ++i) order[i] = order.size() - 1 - i;  // reverse
        q.permute(order);
        std::vector<std::size_t> new_of_old(order.size());
        for (std::size_t k = 0; k < order.size(); ++k) new_of_old[order[k]] = k;
        PairList l = sim.pairs();
        l.remap(new_of_old);
        CellGrid grid;
        grid.build_pairs(q, sim.boundary().domain(), 0.1, l);
        REQUIRE(l.invariant_violation().empty());
        const auto lh = l.history();
        std::size_t matched = 0;
        for (std::size_t k = 0; k < l.size(); ++k) {
            const auto a = q.id[l.first[k]], b = q.id[l.second[k]];
            if (auto it = before.find({a, b}); it != before.end()) { CHECK(lh[k] == it->second); ++matched; }
            if (auto it = before.find({b, a}); it != before.end()) { CHECK(lh[k] == -it->second); ++matched; }
        }
        CHECK(matched == before.size());
    }
}

TEST_CASE("Verlet lists, linked cells and all pairs give bit-identical trajectories", "[neighbour][history]") {
    const auto c = settling_bed(6, 6, 2);
    const auto p0 = make_chute_particles(c);
    const ChuteBoundary b(c.length, c.width, c.angle);
    const auto m = settling_materials();
    const SimulationOptions o{settling_dt};
    Simulator<LinearSpringDashpot, VerletList, ChuteBoundary> a(p0, b, m, o, VerletList(0.2));
    Simulator<LinearSpringDashpot, LinkedCells, ChuteBoundary> l(p0, b, m, o);
    Simulator<LinearSpringDashpot, AllPairs, ChuteBoundary> r(p0, b, m, o);
    for (int s = 0; s < 25000; ++s) {
        a.step();
        l.step();
        r.step();
    }
    REQUIRE(a.neighbours().rebuild_count() > 5);
    REQUIRE(a.neighbours().rebuild_count() < 25000 / 4);
    REQUIRE(a.contact_count() > 10);
    CHECK(a.particles().x == r.particles().x);
    CHECK(a.particles().vz == r.particles().vz);
    CHECK(a.particles().wy == r.particles().wy);
    CHECK(l.particles().x == r.particles().x);
    CHECK(l.particles().wx == r.particles().wx);
}

TEST_CASE("sparse pair history: springs only for touched pairs, in any segmentation", "[neighbour][history]") {
    // a list of 40 pairs over 20 particles, every third pair with a spring
    PairList l;
    for (PairList::index_type i = 0; i < 20; ++i)
        for (PairList::index_type j = i + 1; j < std::min<PairList::index_type>(20, i + 3); ++j) {
            l.first.push_back(i);
            l.second.push_back(j);
        }
    std::vector<Vec3> dense(l.size());
    std::size_t with_spring = 0;
    for (std::size_t k = 0; k < l.size(); k += 3) {
        dense[k] = {1.0 + static_cast<double>(k), -0.5 * static_cast<double>(k), 1e-3};
        ++with_spring;
    }
    l.set_history(dense);
    REQUIRE(l.invariant_violation().empty());
    CHECK(l.spring_count() == with_spring);
    CHECK(l.history() == dense);
    CHECK_THROWS_WITH(l.set_history(std::vector<Vec3>(3)), Catch::Contains("3 springs") && Catch::Contains("pairs"));

    SECTION("resegmenting keeps every spring with its pair") {
        const std::vector<std::size_t> bounds{0, 7, 7, 20, l.size()};  // an empty segment too
        CHECK_FALSE(l.segmented_as(bounds));
        l.resegment(bounds);
        CHECK(l.segmented_as(bounds));
        CHECK(l.segment_count() == 4);
        CHECK(l.segment(1).count == 0);
        CHECK(l.invariant_violation().empty());
        CHECK(l.history() == dense);
        CHECK_THROWS(l.resegment(std::vector<std::size_t>{0, 30, 10, l.size()}));
        CHECK_THROWS(l.resegment(std::vector<std::size_t>{1, l.size()}));
        SECTION("a rebuild from several segments carries every spring (brute-force match by pair)") {
            // the new list: every other old pair kept, plus pairs (i, i + 3) that are new
            std::vector<PairList::index_type> f, s;
            for (std::size_t k = 0; k < l.size(); ++k) {
                if (k % 2 == 0) { f.push_back(l.first[k]); s.push_back(l.second[k]); }
                if (k + 1 == l.size() || l.first[k + 1] != l.first[k])
                    if (l.first[k] + 3 < 20) { f.push_back(l.first[k]); s.push_back(l.first[k] + 3); }
            }
            std::map<std::pair<PairList::index_type, PairList::index_type>, Vec3> old;
            for (std::size_t k = 0; k < l.size(); ++k) old[{l.first[k], l.second[k]}] = dense[k];
            l.assign(std::move(f), std::move(s), 20);
            REQUIRE(l.invariant_violation().empty());
            CHECK(l.segment_count() == 1);
            const auto h = l.history();
            std::size_t carried = 0;
            for (std::size_t k = 0; k < l.size(); ++k) {
                const auto it = old.find({l.first[k], l.second[k]});
                const Vec3 expected = it == old.end() ? Vec3{} : it->second;
                CHECK(h[k] == expected);
                carried += expected == Vec3{} ? 0 : 1;
            }
            CHECK(carried == l.spring_count());
            CHECK(carried > 3);
        }
        SECTION("a new list out of canonical order is matched pair by pair too") {
            // the old list is in order (the merge starts), the new one is reversed: the carry
            // must fall back to the row lookup and still find every old spring
            std::vector<PairList::index_type> f(l.first.rbegin(), l.first.rend()), s(l.second.rbegin(), l.second.rend());
            std::map<std::pair<PairList::index_type, PairList::index_type>, Vec3> old;
            for (std::size_t k = 0; k < l.size(); ++k) old[{l.first[k], l.second[k]}] = dense[k];
            l.assign(std::move(f), std::move(s), 20);
            const auto h = l.history();
            std::size_t carried = 0;
            for (std::size_t k = 0; k < l.size(); ++k) {
                CHECK(h[k] == old.at({l.first[k], l.second[k]}));
                carried += h[k] == Vec3{} ? 0 : 1;
            }
            CHECK(carried == with_spring);
            CHECK(l.spring_count() == with_spring);
        }
        SECTION("remap over several segments flips the springs of re-oriented pairs") {
            std::vector<std::size_t> reverse(20);
            for (std::size_t a = 0; a < 20; ++a) reverse[a] = 19 - a;
            const auto f0 = l.first, s0 = l.second;
            l.remap(reverse);
            const auto h = l.history();
            for (std::size_t k = 0; k < l.size(); ++k) {
                CHECK(l.first[k] == 19 - s0[k]);
                CHECK(l.second[k] == 19 - f0[k]);
                CHECK(h[k] == -dense[k]);  // every pair flips under a reversal
            }
        }
    }
    SECTION("a broken invariant is reported") {
        l.touched[1] = 1;  // a touched pair without a spring
        CHECK_THAT(l.invariant_violation(), Catch::Contains("touched pairs"));
        l.touched.pop_back();
        CHECK_THAT(l.invariant_violation(), Catch::Contains("differ in length"));
    }
}

TEST_CASE("a long list's springs are carried on several threads as on one (brute-force match)",
          "[neighbour][history][threads]") {
    // 30 000 pairs over 6 000 particles (above PairList's threshold for the threaded carry),
    // every seventh with a spring, in three segments as a three-thread simulator holds them;
    // the new list keeps two pairs in three and adds new ones. Each carried spring must be the
    // old spring of the same (first, second), found here by a map.
    static constexpr PairList::index_type n = 6000;
    auto make_old = [] {
        PairList l;
        for (PairList::index_type i = 0; i < n; ++i)
            for (PairList::index_type j = i + 1; j < std::min<PairList::index_type>(n, i + 6); ++j) {
                l.first.push_back(i);
                l.second.push_back(j);
            }
        std::vector<Vec3> dense(l.size());
        for (std::size_t k = 0; k < l.size(); k += 7)
            dense[k] = {1.0 + static_cast<double>(k), -0.25 * static_cast<double>(k), 1e-3 * static_cast<double>(k % 11)};
        l.set_history(dense);
        const std::size_t np = l.size();
        l.resegment(std::vector<std::size_t>{0, np / 3 + 5, 2 * np / 3 - 4, np});
        REQUIRE(l.segment_count() == 3);
        return l;
    };
    const PairList old = make_old();
    REQUIRE(old.size() > 16384 * 3 / 2);
    std::map<std::pair<PairList::index_type, PairList::index_type>, Vec3> spring_of;
    old.for_each_spring([&](std::size_t k, const Vec3& h) { spring_of[{old.first[k], old.second[k]}] = h; });
    auto new_pairs = [&](bool reversed) {
        std::vector<PairList::index_type> f, s;
        for (std::size_t k = 0; k < old.size(); ++k) {
            if (k % 3 != 2) { f.push_back(old.first[k]); s.push_back(old.second[k]); }
            if ((k + 1 == old.size() || old.first[k + 1] != old.first[k]) && old.first[k] + 7 < n) {
                f.push_back(old.first[k]);  // a new pair, after the row's old ones
                s.push_back(old.first[k] + 7);
            }
        }
        if (reversed) { std::reverse(f.begin(), f.end()); std::reverse(s.begin(), s.end()); }
        return std::pair{f, s};
    };
    auto check_carried = [&](const PairList& l) {
        REQUIRE(l.invariant_violation().empty());
        const auto h = l.history();
        std::size_t wrong = 0, expected_carried = 0;
        for (std::size_t k = 0; k < l.size(); ++k) {
            const auto it = spring_of.find({l.first[k], l.second[k]});
            const Vec3 expected = it == spring_of.end() ? Vec3{} : it->second;
            if (!(h[k] == expected)) {  // (a CHECK per mismatch only: 30 000 pairs)
                ++wrong;
                CHECK(h[k] == expected);
            }
            expected_carried += it == spring_of.end() ? 0 : 1;
        }
        CHECK(wrong == 0);
        CHECK(l.spring_count() == expected_carried);
        CHECK(expected_carried > 2000);
    };
    for (const int threads : {1, 2, 3, 4}) {
        INFO("threads " << threads);
        SECTION("both lists in canonical order (the merge), threads " + std::to_string(threads)) {
            PairList l = old;
            auto [f, s] = new_pairs(false);
            l.assign(std::move(f), std::move(s), n, threads);
            check_carried(l);
        }
        SECTION("a new list out of order (the row lookup), threads " + std::to_string(threads)) {
            PairList l = old;
            auto [f, s] = new_pairs(true);
            l.assign(std::move(f), std::move(s), n, threads);
            check_carried(l);
        }
    }
}

TEST_CASE("the simulator stores a spring for exactly the pairs that touch, one segment per thread",
          "[neighbour][history][threads]") {
    for (const int threads : {1, 3}) {
        SimulationOptions o{settling_dt};
        o.threads = threads;
        auto sim = make_chute_simulation(settling_bed(6, 6, 3), settling_materials(), o);
        sim.run(20000);
        REQUIRE(sim.contact_count() > 50);
        const PairList& l = sim.pairs();
        CHECK(l.invariant_violation().empty());
        CHECK(l.segment_count() == static_cast<std::size_t>(threads));
        // every pair that touched at the last evaluation, and only those, holds a spring
        CHECK(l.spring_count() == sim.contact_count());
        CHECK(l.spring_count() < l.size());
    }
}
