// Checkpoints: round trip, bit-identical continuation, atomic write, rejection of truncated and
// corrupted files (never half-loaded), time-average state, and resume of the run driver.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <fmt/format.h>

#include <granular/chute.hpp>
#include <granular/checkpoint.hpp>
#include <granular/coarse_graining.hpp>
#include <granular/run_driver.hpp>

using namespace granular;
namespace fs = std::filesystem;

namespace {

ChuteParameters small_chute() {
    ChuteParameters c;  // a small bidisperse flow at 30 deg: collisions, sliding, wall contacts
    c.length = 5;
    c.width = 5;
    c.hold_up = 2;
    c.angle = 30;
    c.diameter_small = 0.85;
    c.diameter_large = 1.15;
    c.seed = 7;
    return c;
}

ChuteSimulation make_sim(const ChuteParameters& c, double skin = default_verlet_skin) {
    return make_chute_simulation(c, paper_materials(), SimulationOptions{2e-5}, skin);
}

// a run of 0.12 time units: steady at 0.06, checkpoints at 0.05 (transient) and 0.10 (averaging)
RunPlan short_plan() {
    RunPlan plan;
    plan.max_transient = 0.1;
    plan.average_time = 0.06;
    plan.sample_every = 0.004;
    plan.cg_every = 0.004;
    plan.checkpoint_every = 0.05;
    plan.steady.window = 0.02;
    plan.snapshots_per_block = 3;
    return plan;
}

std::string scratch(const std::string& name) {
    const fs::path p = fs::path(GRANULAR_BINARY_DIR) / "test_checkpoint" / name;
    fs::remove_all(p);
    fs::create_directories(p);
    return p.string();
}

std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

std::map<std::pair<std::uint32_t, std::uint32_t>, Vec3> active_springs(const ChuteSimulation& s) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, Vec3> m;
    const auto& p = s.pairs();
    const auto h = p.history();
    for (std::size_t k = 0; k < p.size(); ++k)
        if (!(h[k] == Vec3{})) m[{p.first[k], p.second[k]}] = h[k];
    return m;
}

void require_same_state(const ChuteSimulation& a, const ChuteSimulation& b) {
    const auto &p = a.particles(), &q = b.particles();
    CHECK(a.step_count() == b.step_count());
    CHECK(a.time() == b.time());
    CHECK(p.x == q.x);
    CHECK(p.y == q.y);
    CHECK(p.z == q.z);
    CHECK(p.vx == q.vx);
    CHECK(p.vy == q.vy);
    CHECK(p.vz == q.vz);
    CHECK(p.wx == q.wx);
    CHECK(p.wy == q.wy);
    CHECK(p.wz == q.wz);
    CHECK(p.fx == q.fx);
    CHECK(p.tz == q.tz);
    // the lists may differ (rebuilt at other steps); the springs of the touching pairs may not
    CHECK(active_springs(a) == active_springs(b));
    CHECK(a.wall_history() == b.wall_history());
}

} // namespace

TEST_CASE("checkpoint round trip keeps every array bit for bit", "[checkpoint]") {
    auto sim = make_sim(small_chute());
    sim.run(3000);
    Checkpoint cp = capture(sim);
    cp.sections["study"] = std::string("\0\x01progress", 10);
    const std::string dir = scratch("roundtrip");
    write_checkpoint(dir + "/c.bin", cp);
    CHECK_FALSE(fs::exists(dir + "/c.bin.tmp"));  // written to .tmp, then renamed
    const Checkpoint back = read_checkpoint(dir + "/c.bin");
    CHECK(back.step == sim.step_count());
    CHECK(back.time == sim.time());
    CHECK(back.library_version == std::string(version_string));
    const auto &p = sim.particles(), &q = back.particles;
    CHECK(q.x == p.x);
    CHECK(q.vy == p.vy);
    CHECK(q.wz == p.wz);
    CHECK(q.fx == p.fx);
    CHECK(q.ty == p.ty);
    CHECK(q.radius == p.radius);
    CHECK(q.inv_inertia == p.inv_inertia);
    CHECK(q.species == p.species);
    CHECK(q.id == p.id);
    CHECK(back.pairs.first == sim.pairs().first);
    CHECK(back.pairs.second == sim.pairs().second);
    CHECK(back.pairs.history() == sim.pairs().history());
    CHECK(back.wall_history == sim.wall_history());
    REQUIRE(back.sections.count("study") == 1);
    CHECK(back.sections.at("study") == cp.sections.at("study"));
    CHECK_THROWS_AS([&] { Checkpoint bad = cp; bad.sections["particles"] = "x"; serialise_checkpoint(bad); }(),
                    parameter_error);
}

TEST_CASE("restart from a checkpoint file continues bit-identically", "[checkpoint]") {
    auto c = small_chute();
    c.angle = 18;  // a dense bed: long-lasting contacts with tangential springs
    c.hold_up = 3;
    auto a = make_sim(c);
    // until the grains have landed: many colliding, sliding and rolling contacts
    while ((a.contact_count() < 20 || a.wall_contact_count() <= 5) && a.time() < 10) a.run(1000);
    REQUIRE(a.contact_count() >= 20);
    REQUIRE(a.wall_contact_count() > 5);
    const std::string dir = scratch("continue");
    write_checkpoint(dir + "/c.bin", capture(a));
    a.run(4000);
    auto b = make_sim(c);  // fresh set-up, then the saved state
    b.run(10);             // some other state, to be overwritten
    restore(b, read_checkpoint(dir + "/c.bin"));
    b.run(4000);
    require_same_state(a, b);
    CHECK(active_springs(a).size() >= 10);
}

TEST_CASE("truncated or corrupted checkpoints are rejected with the file name, never half-loaded", "[checkpoint]") {
    auto sim = make_sim(small_chute());
    sim.run(500);
    const std::string dir = scratch("corrupt");
    const std::string good = dir + "/good.bin";
    write_checkpoint(good, capture(sim));
    const std::string bytes = slurp(good);
    auto write_bytes = [&](const std::string& name, const std::string& b) {
        std::ofstream(dir + "/" + name, std::ios::binary) << b;
        return dir + "/" + name;
    };
    auto message_of = [](const std::string& path) {
        try {
            (void)read_checkpoint(path);
        } catch (const file_error& e) {
            return std::string(e.what());
        }
        return std::string("no exception");
    };
    SECTION("truncated at several lengths") {
        for (std::size_t len : {std::size_t{0}, std::size_t{10}, std::size_t{31}, std::size_t{33}, bytes.size() / 2,
                                bytes.size() - 1}) {
            const std::string path = write_bytes("trunc.bin", bytes.substr(0, len));
            const std::string msg = message_of(path);
            INFO("length " << len << ": " << msg);
            CHECK(msg.find(path) != std::string::npos);
            CHECK(msg.find("truncated") != std::string::npos);
        }
    }
    SECTION("one flipped bit anywhere in the payload") {
        for (std::size_t at : {std::size_t{40}, bytes.size() / 3, bytes.size() - 1}) {
            std::string b = bytes;
            b[at] = static_cast<char>(b[at] ^ 0x10);
            const std::string path = write_bytes("flip.bin", b);
            const std::string msg = message_of(path);
            INFO(msg);
            CHECK(msg.find(path) != std::string::npos);
            CHECK(msg.find("checksum") != std::string::npos);
        }
    }
    SECTION("wrong magic, trailing garbage, missing file") {
        std::string b = bytes;
        b[0] = 'X';
        CHECK(message_of(write_bytes("magic.bin", b)).find("magic") != std::string::npos);
        CHECK(message_of(write_bytes("trailing.bin", bytes + "junk")).find("trailing") != std::string::npos);
        CHECK(message_of(dir + "/missing.bin").find("cannot open") != std::string::npos);
        CHECK(message_of(write_bytes("text.bin", "id radius mass x y z\n1 0.5 1 0 0 0 0 0 0 0 0 0\n")).find("magic") !=
              std::string::npos);
    }
    SECTION("a corrupted checkpoint in a run folder leaves the simulator untouched") {
        const std::string run = dir + "/run";
        fs::create_directories(run);
        std::string b = bytes;
        b[b.size() / 2] = static_cast<char>(b[b.size() / 2] ^ 1);
        std::ofstream(run + "/checkpoint.bin", std::ios::binary) << b;
        auto fresh = make_sim(small_chute());
        const ParticleData before = fresh.particles();
        cg::CoarseGrainer<cg::YZ, cg::Lucy> cgr(cg::Domain::chute(5, 5, 12), {.cutoff = 2, .grid_spacing = 0.5});
        RunPlan plan;
        plan.max_transient = 0.01;
        plan.average_time = 0.01;
        plan.sample_every = 0.002;
        plan.cg_every = 0.002;
        plan.steady.window = 0.004;
        RunDriver driver(fresh, cgr, plan, run, "test", Progress(true));
        try {
            driver.resume();
            FAIL("resume() accepted a corrupted checkpoint");
        } catch (const file_error& e) {
            CHECK(std::string(e.what()).find(run + "/checkpoint.bin") != std::string::npos);
        }
        CHECK(fresh.step_count() == 0);
        CHECK(fresh.particles().x == before.x);
        CHECK(fresh.particles().vx == before.vx);
    }
}

TEST_CASE("TimeAverage save/load continues the average exactly", "[checkpoint][cg]") {
    auto sim = make_sim(small_chute());
    cg::CoarseGrainer<cg::YZ, cg::Lucy> cgr(cg::Domain::chute(5, 5, 12), {.cutoff = 2, .grid_spacing = 0.5});
    cg::TimeAverage a(cgr, 3), b(cgr, 3);
    auto snap = [&] {
        const auto& p = sim.particles();
        return cg::ParticleSpans{p.x, p.y, p.z, p.vx, p.vy, p.vz, p.radius, p.mass, p.species};
    };
    std::stringstream empty(std::ios::in | std::ios::out | std::ios::binary);
    a.save(empty);
    b.load(empty);  // an empty average round-trips too
    CHECK(b.snapshots() == 0);
    for (int k = 0; k < 7; ++k) { sim.run(200); a.add(cgr, snap()); }
    std::stringstream s(std::ios::in | std::ios::out | std::ios::binary);
    a.save(s);
    b.load(s);
    CHECK(b.snapshots() == 7);
    CHECK(b.completed_blocks() == 2);
    for (int k = 0; k < 4; ++k) { sim.run(200); const auto sp = snap(); a.add(cgr, sp); b.add(cgr, sp); }
    const auto fa = a.result(), fb = b.result();
    for (const auto& info : cg::field_table) {
        INFO(info.name);
        CHECK(((fa.mean.*(info.member)) == (fb.mean.*(info.member))).all());
        CHECK(((fa.se.*(info.member)) == (fb.se.*(info.member))).all());
    }
    // another grid is refused, and b stays as it was
    cg::CoarseGrainer<cg::YZ, cg::Lucy> other(cg::Domain::chute(5, 5, 12), {.cutoff = 2, .grid_spacing = 0.25});
    cg::TimeAverage c(other, 3);
    std::stringstream s2(std::ios::in | std::ios::out | std::ios::binary);
    a.save(s2);
    CHECK_THROWS_AS(c.load(s2), std::invalid_argument);
    CHECK(c.snapshots() == 0);
    std::stringstream cut(s.str().substr(0, 100), std::ios::in | std::ios::binary);
    cg::TimeAverage d(cgr, 3);
    CHECK_THROWS(d.load(cut));
    CHECK(d.snapshots() == 0);
}

TEST_CASE("run driver: resume from its last checkpoint gives the uninterrupted run's files", "[checkpoint][driver]") {
    const auto c = small_chute();
    const RunPlan plan = short_plan();
    const cg::CoarseGrainer<cg::YZ, cg::Lucy> cgr(cg::Domain::chute(c.length, c.width, 12), {.cutoff = 2, .grid_spacing = 0.5});
    const std::string a_dir = scratch("driver_a"), b_dir = scratch("driver_b");
    auto a = make_sim(c);
    RunDriver da(a, cgr, plan, a_dir, "fp", Progress(true));
    const RunResult ra = da.run();
    // the falling grains satisfy the 1 % criterion early: steady at 0.06, the run ends at 0.12
    CHECK(ra.steady_reached);
    CHECK(ra.end_time == Approx(ra.transient_end + 0.06));
    CHECK(ra.checkpoints_written == 2);  // t = 0.05 (transient) and 0.10 (averaging)
    // "crash" after the last checkpoint: copy the folder with its checkpoint and the longer time series
    fs::copy(a_dir, b_dir, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
    for (const char* f : {"fields.csv", "fields.vti", "final_state.txt", "steady_state.csv"}) fs::remove(b_dir + "/" + f);
    auto b = make_sim(c);
    RunDriver db(b, cgr, plan, b_dir, "fp", Progress(true));
    REQUIRE(db.resume());
    CHECK(b.time() == Approx(0.10));
    const RunResult rb = db.run();
    CHECK(rb.resumed);
    require_same_state(a, b);
    for (const char* f : {"timeseries.csv", "fields.csv", "fields.vti", "final_state.txt", "steady_state.csv"}) {
        INFO(f);
        CHECK(slurp(a_dir + "/" + f) == slurp(b_dir + "/" + f));
    }
    CHECK(ra.mean.mass_flow == rb.mean.mass_flow);
    // a checkpoint of other parameters is refused, naming the file
    auto e = make_sim(c);
    RunDriver de(e, cgr, plan, b_dir, "other parameters", Progress(true));
    CHECK_THROWS_WITH(de.resume(), Catch::Contains("checkpoint.bin") && Catch::Contains("other parameters"));
}

TEST_CASE("a run's fingerprint leaves out the Verlet skin: a checkpoint of another skin resumes to the same files",
          "[checkpoint][driver]") {
    CHECK(result_fingerprint("granular 0.1.0 | dt=2e-05 skin=0.029999999999999999 grid=0.25 | plan") ==
          "granular 0.1.0 | dt=2e-05 grid=0.25 | plan");
    CHECK(result_fingerprint("a skin=0.03 b skin=0.05") == "a b");
    CHECK(result_fingerprint("last skin=0.05") == "last");
    CHECK(result_fingerprint("no skin here: dt=1") == "no skin here: dt=1");  // ("skin" without " skin=")
    CHECK(result_fingerprint("dt=2e-05 skin=0.03") != result_fingerprint("dt=3e-05 skin=0.03"));
    // The trajectory does not depend on the skin, so a run checkpointed with the skin 0.03 D
    // (the default until the twenty-first session) and resumed with 0.05 D gives the files of
    // an uninterrupted run with 0.05 D.
    const auto c = small_chute();
    const RunPlan plan = short_plan();
    const cg::CoarseGrainer<cg::YZ, cg::Lucy> cgr(cg::Domain::chute(c.length, c.width, 12), {.cutoff = 2, .grid_spacing = 0.5});
    const std::string old_dir = scratch("skin_old"), new_dir = scratch("skin_new");
    auto fingerprint = [](double skin) { return fmt::format("case dt=2e-05 skin={:.17g} grid=0.5", skin); };
    auto a = make_sim(c, 0.03);
    RunDriver da(a, cgr, plan, old_dir, fingerprint(0.03), Progress(true));
    da.run();
    auto u = make_sim(c, 0.05);
    RunDriver du(u, cgr, plan, new_dir, fingerprint(0.05), Progress(true));
    du.run();
    for (const char* f : {"fields.csv", "fields.vti", "final_state.txt", "steady_state.csv"}) fs::remove(old_dir + "/" + f);
    auto b = make_sim(c, 0.05);
    RunDriver db(b, cgr, plan, old_dir, fingerprint(0.05), Progress(true));
    REQUIRE(db.resume());
    db.run();
    require_same_state(u, b);
    for (const char* f : {"timeseries.csv", "fields.csv", "fields.vti", "final_state.txt", "steady_state.csv"}) {
        INFO(f);
        CHECK(slurp(new_dir + "/" + f) == slurp(old_dir + "/" + f));
    }
    // another time step is still refused
    auto e = make_sim(c, 0.05);
    RunDriver de(e, cgr, plan, old_dir, "case dt=3e-05 skin=0.05 grid=0.5", Progress(true));
    CHECK_THROWS_WITH(de.resume(), Catch::Contains("other parameters"));
}
