// A run that goes wrong part-way (issue 7): the driver stops with a message naming the
// particle, step and time, leaves the state of the failing step for post-mortem, and the last
// periodic checkpoint stays intact and loadable.
#include <catch2/catch.hpp>

#include <filesystem>

#include <granular/checkpoint.hpp>
#include <granular/chute.hpp>
#include <granular/coarse_graining.hpp>
#include <granular/run_driver.hpp>

using namespace granular;
namespace fs = std::filesystem;

TEST_CASE("a failing run leaves its failed state and an intact last checkpoint", "[postmortem][driver]") {
    ChuteParameters c = ChuteParameters::monodisperse();
    c.length = 5;
    c.width = 5;
    c.hold_up = 1;
    auto sim = make_chute_simulation(c, paper_materials(), SimulationOptions{2e-5});
    // one grain far above, thrown at the floor at 4000 sqrt(gD): 0.08 D per step, it reaches the
    // bed at t ~ 0.03 and overlaps a grain or the floor by more than 0.1 of the radius
    auto& p = sim.particles();
    p.x[0] = 2.5;
    p.y[0] = 2.5;
    p.z[0] = 0.5 + 4000.0 * 0.03;
    p.vx[0] = p.vy[0] = 0.0;
    p.vz[0] = -4000.0;
    const auto id = p.id[0];
    sim.refresh();
    RunPlan plan;
    plan.max_transient = 1.0;
    plan.average_time = 0.1;
    plan.sample_every = 0.002;
    plan.cg_every = 0.01;
    plan.checkpoint_every = 0.01;
    plan.detect_steady = false;
    cg::CoarseGrainer<cg::YZ, cg::Lucy> cgr(cg::Domain::chute(c.length, c.width, 10), {.cutoff = 2, .grid_spacing = 0.5});
    const fs::path dir = fs::path(GRANULAR_BINARY_DIR) / "test_postmortem";
    fs::remove_all(dir);
    RunDriver driver(sim, cgr, plan, dir.string(), "postmortem", Progress(true));
    CHECK_THROWS_WITH(driver.run(), Catch::Contains("overlap too large") &&
                                        Catch::Contains(fmt::format("id {}", id)) &&
                                        Catch::Contains("step ") && Catch::Contains("time 0.0"));
    REQUIRE(fs::exists(dir / "failed_state.txt"));
    const auto failed = read_state((dir / "failed_state.txt").string()).particles;
    CHECK(failed.size() == sim.particles().size());
    REQUIRE(fs::exists(dir / "checkpoint.bin"));
    const Checkpoint cp = read_checkpoint((dir / "checkpoint.bin").string());  // checksum verified
    CHECK(cp.time > 0.0);
    CHECK(cp.time < sim.time());
    CHECK(sim.time() - cp.time <= plan.checkpoint_every + 1e-12);  // at most one interval lost
}
