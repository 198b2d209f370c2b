// Kill -9 during a run (issue 7): a child process runs a short chute simulation through the run
// driver with frequent checkpoints and is killed with SIGKILL mid-run (twice: the second child
// resumes from the first one's checkpoint). Each time the last checkpoint must be intact and
// at most one checkpoint interval old; the run resumed from it must give files and a final
// state bit-identical to an uninterrupted run.
#include <catch2/catch.hpp>

#include <csignal>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <granular/chute.hpp>
#include <granular/checkpoint.hpp>
#include <granular/coarse_graining.hpp>
#include <granular/run_driver.hpp>

using namespace granular;
namespace fs = std::filesystem;

namespace {

ChuteParameters chute() {
    ChuteParameters c = ChuteParameters::monodisperse();
    c.length = 6;
    c.width = 6;
    c.hold_up = 3;
    c.angle = 25;
    c.seed = 3;
    return c;
}

RunPlan plan() {
    RunPlan p;
    p.max_transient = 1.6;
    p.average_time = 0.8;
    p.detect_steady = false;
    p.sample_every = 0.01;
    p.cg_every = 0.02;
    p.checkpoint_every = 0.1;  // 5000 steps
    p.steady.window = 0.2;
    p.snapshots_per_block = 5;
    return p;
}

using CG = cg::CoarseGrainer<cg::YZ, cg::Lucy>;
CG make_cg() { return CG(cg::Domain::chute(6, 6, 16), {.cutoff = 2, .grid_spacing = 0.5}); }
ChuteSimulation make_sim() { return make_chute_simulation(chute(), paper_materials(), SimulationOptions{2e-5}); }

std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

/// Fork a child that runs (or resumes) the run in `folder`, reporting its step count through a
/// pipe after every sample; SIGKILL it once it reports `kill_at` steps. Returns the last step
/// the child reported.
std::uint64_t run_child_and_kill(const std::string& folder, std::uint64_t kill_at) {
    int fds[2];
    REQUIRE(::pipe(fds) == 0);
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {  // child: no Catch2 here, only _exit
        ::close(fds[0]);
        try {
            auto sim = make_sim();
            const CG cgr = make_cg();
            RunDriver d(sim, cgr, plan(), folder, "kill-test", Progress(true));
            d.resume();
            d.set_observer([&](const ChuteSimulation& s) {
                const std::uint64_t step = s.step_count();
                if (::write(fds[1], &step, sizeof step) != sizeof step) ::_exit(3);
            });
            d.run();
        } catch (...) {
            ::_exit(2);
        }
        ::_exit(0);  // finished before it was killed: the parent fails the test
    }
    ::close(fds[1]);
    std::uint64_t step = 0, last = 0;
    while (::read(fds[0], &step, sizeof step) == sizeof step) {
        last = step;
        if (step >= kill_at) {
            ::kill(pid, SIGKILL);
            break;
        }
    }
    while (::read(fds[0], &step, sizeof step) == sizeof step) last = step;  // drain
    ::close(fds[0]);
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    INFO("child exit status " << status);
    REQUIRE(WIFSIGNALED(status));
    REQUIRE(WTERMSIG(status) == SIGKILL);
    return last;
}

} // namespace

TEST_CASE("kill -9 mid-run: the last checkpoint is intact and the resumed run is bit-identical", "[checkpoint][kill]") {
    const fs::path base = fs::path(GRANULAR_BINARY_DIR) / "test_checkpoint_kill";
    fs::remove_all(base);
    const std::string ref = (base / "reference").string(), killed = (base / "killed").string();
    // the uninterrupted run
    auto a = make_sim();
    const CG cgr = make_cg();
    RunResult ra;
    {
        RunDriver d(a, cgr, plan(), ref, "kill-test", Progress(true));
        ra = d.run();
    }
    const std::uint64_t total = a.step_count(), interval = 5000, sample = 500;
    REQUIRE(total == 120000);
    // two children killed at about 40 % and 75 % of the run, the second resuming from the first
    for (const double frac : {0.4, 0.75}) {
        const auto at = static_cast<std::uint64_t>(frac * static_cast<double>(total)) + 1234;
        const std::uint64_t last = run_child_and_kill(killed, at);
        INFO("killed after step " << last);
        CHECK(last >= at);
        const Checkpoint cp = read_checkpoint(killed + "/checkpoint.bin");  // intact, or this throws
        CHECK(cp.step <= last + sample);
        CHECK(cp.step + interval >= last);  // at most one checkpoint interval lost
        CHECK(cp.step % interval == 0);
    }
    // resume here and finish
    auto b = make_sim();
    RunDriver d(b, cgr, plan(), killed, "kill-test", Progress(true));
    REQUIRE(d.resume());
    const RunResult rb = d.run();
    CHECK(rb.resumed);
    CHECK(b.step_count() == a.step_count());
    CHECK(b.particles().x == a.particles().x);
    CHECK(b.particles().vz == a.particles().vz);
    CHECK(b.particles().wy == a.particles().wy);
    CHECK(b.particles().fx == a.particles().fx);
    CHECK(b.wall_history() == a.wall_history());
    CHECK(rb.mean.mass_flow == ra.mean.mass_flow);
    for (const char* f : {"timeseries.csv", "fields.csv", "fields.vti", "final_state.txt", "steady_state.csv"}) {
        INFO(f);
        CHECK(slurp(ref + "/" + f) == slurp(killed + "/" + f));
    }
}
