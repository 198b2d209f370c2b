// One test per row of docs/parameters.md (issue 7): every user-facing parameter outside its
// allowed range is refused with the documented exception (or, for the command-line programs,
// a non-zero exit status and a message on stderr), and the message names the parameter, the
// value given and the allowed range. The programs must leave nothing in their output folder
// (at most an error log).
//
// The programs are run as child processes from the build tree:
//   ${GRANULAR_BINARY_DIR}/examples/chute_flow/granular-chute
//   ${GRANULAR_BINARY_DIR}/examples/segregation_theory/segregation_theory
//   ${GRANULAR_BINARY_DIR}/benchmarks/bench_chute_step
// When the build has no examples (or benchmarks), those tests warn and pass.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <string>
#include <vector>

#include <sys/wait.h>

#include <granular/chute.hpp>
#include <granular/coarse_graining.hpp>
#include <granular/kinetic_theory.hpp>
#include <granular/regime.hpp>
#include <granular/run_driver.hpp>
#include <granular/state_check.hpp>
#include <granular/steady_state.hpp>

#ifndef GRANULAR_HAVE_EXAMPLES
#define GRANULAR_HAVE_EXAMPLES 1
#endif
#ifndef GRANULAR_HAVE_BENCHMARKS
#define GRANULAR_HAVE_BENCHMARKS 1
#endif

#include "support/refused.hpp"

using namespace granular;
namespace fs = std::filesystem;
namespace kt = granular::kinetic_theory;

namespace {

using testing::refused;

/// Small monodisperse chute: fast to set up.
ChuteParameters small_chute() {
    ChuteParameters c = ChuteParameters::monodisperse();
    c.length = 6;
    c.width = 6;
    c.hold_up = 1;
    return c;
}

// ---- command-line programs ----

fs::path scratch(const std::string& name) {
    const fs::path d = fs::path(GRANULAR_BINARY_DIR) / "test_parameters" / name;
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

struct Run {
    int status = -1;  ///< exit status (-1: did not exit normally)
    std::string err;  ///< stderr
    fs::path out;     ///< the output folder given to the program
};

std::string quote(const std::string& s) {
    std::string q = "'";
    for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
    return q + "'";
}

/// Run `exe args` with stdout and stderr to files of `dir`; --output (or -o) is `dir/out`.
Run run(const fs::path& exe, const fs::path& dir, const std::string& args, bool pass_output = true) {
    Run r;
    r.out = dir / "out";
    const std::string cmd = quote(exe.string()) + " " + args +
                            (pass_output ? " --output " + quote(r.out.string()) : std::string()) + " > " +
                            quote((dir / "stdout.txt").string()) + " 2> " + quote((dir / "stderr.txt").string());
    const int w = std::system(cmd.c_str());
    if (w != -1 && WIFEXITED(w)) r.status = WEXITSTATUS(w);
    std::ifstream in(dir / "stderr.txt");
    std::ostringstream s;
    s << in.rdbuf();
    r.err = s.str();
    return r;
}

/// Non-zero exit, every part on stderr, nothing in the output folder but (at most) error.log.
void check_refused(const Run& r, std::initializer_list<std::string> parts) {
    INFO("stderr: " << r.err);
    CHECK(r.status != 0);
    CHECK(r.status != -1);
    for (const auto& p : parts) CHECK_THAT(r.err, Catch::Contains(p));
    if (fs::exists(r.out)) {
        for (const auto& e : fs::recursive_directory_iterator(r.out)) {
            INFO("left in the output folder: " << e.path());
            CHECK(e.path().filename() == "error.log");
        }
    }
}

bool have(const fs::path& exe, bool built) {
    if (!built) {
        WARN("not built in this configuration: " << exe);
        return false;
    }
    REQUIRE(fs::exists(exe));
    return true;
}

const fs::path chute_exe = fs::path(GRANULAR_BINARY_DIR) / "examples/chute_flow/granular-chute";
const fs::path kt_exe = fs::path(GRANULAR_BINARY_DIR) / "examples/segregation_theory/segregation_theory";
const fs::path bench_exe = fs::path(GRANULAR_BINARY_DIR) / "benchmarks/bench_chute_step";
const fs::path scaling_exe = fs::path(GRANULAR_BINARY_DIR) / "benchmarks/bench_scaling";

/// granular-chute with `args` (plus --quiet --no-plot --output DIR/out).
void chute_refused(const std::string& name, const std::string& args, std::initializer_list<std::string> parts) {
    if (!have(chute_exe, GRANULAR_HAVE_EXAMPLES)) return;
    const fs::path d = scratch(name);
    check_refused(run(chute_exe, d, "--quiet --no-plot " + args), parts);
}

/// A valid synthetic fields CSV for segregation_theory, in dir.
fs::path synthetic_csv(const fs::path& dir) {
    const fs::path csv = dir / "synthetic_fields.csv";
    const std::string cmd = quote(kt_exe.string()) + " --write-synthetic " + quote(csv.string()) + " > /dev/null";
    REQUIRE(std::system(cmd.c_str()) == 0);
    return csv;
}

/// segregation_theory --input <valid synthetic CSV> --no-plot `args`.
void kt_refused(const std::string& name, const std::string& args, std::initializer_list<std::string> parts) {
    if (!have(kt_exe, GRANULAR_HAVE_EXAMPLES)) return;
    const fs::path d = scratch(name);
    const fs::path csv = synthetic_csv(d);
    check_refused(run(kt_exe, d, "--no-plot --input " + quote(csv.string()) + " " + args), parts);
}

void write_file(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

const char* bench_header =
    "# particle-particle: en = 0.972  et = 0.25  kn = 200000  mu = 0.593\n"
    "# particle-wall: en = 0.8  et = 0.35  kn = 200000  mu = 0.593\n"
    "# geometry: L = 10 ; W = 10 ; theta = 35 deg\n";

} // namespace

// =======================================================================================
// Chute set-up: ChuteParameters (make_chute_particles), parameter_error
// =======================================================================================

TEST_CASE("setup: 0 <= angle < 90", "[parameters][setup]") {
    ChuteParameters c; c.angle = 90;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"angle = 90", "[0, 90)"});
}
TEST_CASE("setup: 0 < length", "[parameters][setup]") {
    ChuteParameters c; c.length = 0;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"length = 0", "(0, inf)"});
}
TEST_CASE("setup: 0 < width", "[parameters][setup]") {
    ChuteParameters c; c.width = -4;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"width = -4", "(0, inf)"});
}
TEST_CASE("setup: 0 < hold_up", "[parameters][setup]") {
    ChuteParameters c; c.hold_up = 0;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"hold_up = 0", "(0, inf)"});
}
TEST_CASE("setup: 0 < diameter_small", "[parameters][setup]") {
    ChuteParameters c; c.diameter_small = -0.75;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"diameter_small = -0.75", "(0, inf)"});
}
TEST_CASE("setup: 0 < diameter_large, NaN refused", "[parameters][setup]") {
    ChuteParameters c; c.diameter_large = std::nan("");
    refused<parameter_error>([&] { make_chute_particles(c); }, {"diameter_large = nan", "(0, inf)"});
}
TEST_CASE("setup: 0 <= small_fraction <= 1", "[parameters][setup]") {
    ChuteParameters c; c.small_fraction = 1.5;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"small_fraction = 1.5", "[0, 1]"});
}
TEST_CASE("setup: 0 <= polydispersity < 0.5", "[parameters][setup]") {
    ChuteParameters c; c.polydispersity = 0.5;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"polydispersity = 0.5", "[0, 0.5)"});
}
TEST_CASE("setup: 0 < density", "[parameters][setup]") {
    ChuteParameters c; c.density = 0;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"density = 0", "(0, inf)"});
}
TEST_CASE("setup: -1000 <= initial_velocity <= 1000", "[parameters][setup]") {
    ChuteParameters c; c.initial_velocity = 2000;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"initial_velocity = 2000", "[-1000, 1000]"});
}
TEST_CASE("setup: 0 <= drop_height", "[parameters][setup]") {
    ChuteParameters c; c.drop_height = -0.1;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"drop_height = -0.1", "[0, inf)"});
}
TEST_CASE("setup: 0 <= lattice_gap <= 10", "[parameters][setup]") {
    ChuteParameters c; c.lattice_gap = 11;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"lattice_gap = 11", "[0, 10]"});
}
TEST_CASE("setup: 0 <= lattice_jitter < gap/2 x largest diameter", "[parameters][setup]") {
    ChuteParameters c; c.lattice_jitter = 0.5;  // defaults: 0.5 x 0.05 x 1.5 x 1.08 = 0.0405
    refused<parameter_error>([&] { make_chute_particles(c); }, {"lattice_jitter = 0.5", "[0, 0.0405)"});
}
TEST_CASE("setup: 0 < max_height", "[parameters][setup]") {
    ChuteParameters c; c.max_height = -1;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"max_height = -1", "(0, inf)"});
}
TEST_CASE("setup: the lattice spacing must fit into length and width", "[parameters][setup]") {
    ChuteParameters c; c.length = 1;  // spacing (1 + 0.05) x 1.62 = 1.701
    refused<parameter_error>([&] { make_chute_particles(c); },
                             {"lattice spacing = 1.701", "(0, min(length, width) = 1]"});
}
TEST_CASE("setup: the lattice must fit below max_height", "[parameters][setup]") {
    ChuteParameters c; c.max_height = 2;
    refused<parameter_error>([&] { make_chute_particles(c); }, {"lattice height = ", "(0, max_height = 2]"});
}

// =======================================================================================
// Boundary, materials, particles: parameter_error
// =======================================================================================

TEST_CASE("boundary: 0 <= gravity", "[parameters][boundary]") {
    refused<parameter_error>([] { ChuteBoundary(20, 40, 35, -1); }, {"gravity = -1", "[0, inf)"});
}
TEST_CASE("boundary: ChuteBoundary 0 <= angle < 90", "[parameters][boundary]") {
    refused<parameter_error>([] { ChuteBoundary(20, 40, -5); }, {"angle = -5", "[0, 90)"});
}
TEST_CASE("material: 0 < normal_stiffness", "[parameters][material]") {
    MaterialPair m = paper_grain_grain(); m.normal_stiffness = 0;
    refused<parameter_error>([&] { MaterialTable(2, m, paper_grain_wall()); },
                             {"grain-grain material.normal_stiffness = 0", "(0, inf)"});
}
TEST_CASE("material: 0 < normal_restitution <= 1", "[parameters][material]") {
    MaterialPair m = paper_grain_wall(); m.normal_restitution = 1.2;
    refused<parameter_error>([&] { MaterialTable(2, paper_grain_grain(), m); },
                             {"grain-wall material.normal_restitution = 1.2", "(0, 1]"});
}
TEST_CASE("material: 0 < tangential_restitution <= 1", "[parameters][material]") {
    MaterialPair m = paper_grain_grain(); m.tangential_restitution = 0;
    refused<parameter_error>([&] { MaterialTable(2, m, paper_grain_wall()); },
                             {"tangential_restitution = 0", "(0, 1]"});
}
TEST_CASE("material: 0 <= friction", "[parameters][material]") {
    MaterialPair m = paper_grain_grain(); m.friction = -0.33;
    refused<parameter_error>([&] { MaterialTable(2, m, paper_grain_wall()); }, {"friction = -0.33", "[0, inf)"});
}
TEST_CASE("material: tangential_stiffness_ratio negative (paper relation) or > 0", "[parameters][material]") {
    MaterialPair m = paper_grain_grain(); m.tangential_stiffness_ratio = 0;
    refused<parameter_error>([&] { MaterialTable(2, m, paper_grain_wall()); },
                             {"tangential_stiffness_ratio = 0", "(0, inf)"});
    m.tangential_stiffness_ratio = std::nan("");
    refused<parameter_error>([&] { MaterialTable(2, m, paper_grain_wall()); }, {"tangential_stiffness_ratio = nan"});
}
TEST_CASE("material: 1 <= species_count <= 1e9", "[parameters][material]") {
    refused<parameter_error>([] { MaterialTable(0, paper_grain_grain(), paper_grain_wall()); },
                             {"species_count = 0", "[1, 1e+09]"});
}
TEST_CASE("material: 0 <= species index of a material table <= species_count - 1", "[parameters][material]") {
    MaterialTable t = MaterialTable::paper(2);
    refused<parameter_error>([&] { t.set_pair(2, 0, paper_grain_grain()); }, {"species = 2", "[0, 1]"});
}
TEST_CASE("particles: 0 < radius", "[parameters][particles]") {
    ParticleData p;
    refused<parameter_error>([&] { p.add(1, -0.5, 1.0, {}); }, {"radius = -0.5", "(0, inf)"});
}
TEST_CASE("particles: 0 < mass", "[parameters][particles]") {
    ParticleData p;
    refused<parameter_error>([&] { p.add(1, 0.5, 0.0, {}); }, {"mass = 0", "(0, inf)"});
}
TEST_CASE("particles: 0 <= species", "[parameters][particles]") {
    ParticleData p;
    refused<parameter_error>([&] { p.add(1, 0.5, 1.0, {}, {}, {}, -1); }, {"species = -1", "[0, inf)"});
}
TEST_CASE("particles: position and velocities finite", "[parameters][particles]") {
    ParticleData p;
    refused<parameter_error>([&] { p.add(1, 0.5, 1.0, {1, std::nan(""), 1}); }, {"y = nan", "(-inf, inf)"});
    refused<parameter_error>([&] { p.add(1, 0.5, 1.0, {1, 1, 1}, {0, 0, INFINITY}); }, {"vz = inf", "(-inf, inf)"});
    refused<parameter_error>([&] { p.add(1, 0.5, 1.0, {1, 1, 1}, {}, {-INFINITY, 0, 0}); }, {"wx = -inf"});
    CHECK(p.empty());
}

// =======================================================================================
// Simulation options and neighbour search: parameter_error
// =======================================================================================

TEST_CASE("simulation: 0 < time_step <= t_c/50", "[parameters][simulation]") {
    refused<parameter_error>([] { make_chute_simulation(small_chute(), paper_materials(), SimulationOptions{0.01}); },
                             {"time_step = 0.01", "(0, t_c/50 = ", "t_c = 0.00"});
    refused<parameter_error>([] { make_chute_simulation(small_chute(), paper_materials(), SimulationOptions{-2e-5}); },
                             {"time_step = -2e-05", "allowed range (0, t_c/50"});
}
TEST_CASE("simulation: 0 <= check_every <= 1e9", "[parameters][simulation]") {
    SimulationOptions o; o.check_every = -1;
    refused<parameter_error>([&] { make_chute_simulation(small_chute(), paper_materials(), o); },
                             {"check_every = -1", "[0, 1e+09]"});
}
TEST_CASE("simulation: 1 <= threads <= 1024", "[parameters][simulation]") {
    SimulationOptions o; o.threads = 0;
    refused<parameter_error>([&] { make_chute_simulation(small_chute(), paper_materials(), o); },
                             {"threads = 0", "[1, 1024]"});
}
TEST_CASE("simulation: 0 < max_overlap_fraction <= 1", "[parameters][simulation]") {
    SimulationOptions o; o.max_overlap_fraction = 0;
    refused<parameter_error>([&] { make_chute_simulation(small_chute(), paper_materials(), o); },
                             {"max_overlap_fraction = 0", "(0, 1]"});
}
TEST_CASE("simulation: 1 < kinetic_energy_growth", "[parameters][simulation]") {
    SimulationOptions o; o.kinetic_energy_growth = 1;
    refused<parameter_error>([&] { make_chute_simulation(small_chute(), paper_materials(), o); },
                             {"kinetic_energy_growth = 1", "(1, inf)"});
}
TEST_CASE("simulation: particle species within the material table", "[parameters][simulation]") {
    auto p = make_chute_particles(small_chute());
    p.species[3] = 2;
    refused<parameter_error>(
        [&] { ChuteSimulation(p, ChuteBoundary(6, 6, 35), paper_materials()); },
        {"species = 2", "[0, 1] of the material table"});
}
TEST_CASE("neighbours: Verlet 0 < skin", "[parameters][neighbours]") {
    refused<parameter_error>([] { VerletList(0.0); }, {"skin = 0", "(0, 5]"});
}
TEST_CASE("neighbours: periodic length >= 2 (2 r_max + skin)", "[parameters][neighbours]") {
    ChuteParameters c = small_chute();
    c.length = 2;  // one lattice column; cutoff 2 x 0.5 (1 +- 0.08) + 0.1
    refused<parameter_error>([&] { make_chute_simulation(c); },
                             {"periodic length along axis 0 = 2", "allowed range [2 (2 r_max + skin) = 2.", ", inf)"});
}
TEST_CASE("neighbours: AllPairs 0 <= skin", "[parameters][neighbours]") {
    refused<parameter_error>([] { AllPairs(-0.1); }, {"skin = -0.1", "[0, inf)"});
}
TEST_CASE("state check: 0 <= overlap_tolerance <= 1", "[parameters][state]") {
    const auto p = make_chute_particles(small_chute());
    refused<parameter_error>([&] { validate_state_geometry(p, ChuteBoundary(6, 6, 35), 1.5); },
                             {"overlap_tolerance = 1.5", "[0, 1]"});
}

// =======================================================================================
// Run driver (RunPlan), steady-state detector, regime criteria: parameter_error
// =======================================================================================

TEST_CASE("run plan: 0 <= max_transient", "[parameters][run]") {
    RunPlan p; p.max_transient = -1;
    refused<parameter_error>([&] { p.validate(); }, {"max_transient = -1", "[0, inf)"});
}
TEST_CASE("run plan: 0 < average_time", "[parameters][run]") {
    RunPlan p; p.average_time = 0;
    refused<parameter_error>([&] { p.validate(); }, {"average_time = 0", "(0, inf)"});
}
TEST_CASE("run plan: sample_every and 0 < cg_every", "[parameters][run]") {
    RunPlan p; p.sample_every = -0.1;
    refused<parameter_error>([&] { p.validate(); }, {"sample_every = -0.1", "(0, inf)"});
    RunPlan q; q.cg_every = 0;
    refused<parameter_error>([&] { q.validate(); }, {"cg_every = 0", "(0, inf)"});
}
TEST_CASE("run plan: 0 <= checkpoint_every", "[parameters][run]") {
    RunPlan p; p.checkpoint_every = -5;
    refused<parameter_error>([&] { p.validate(); }, {"checkpoint_every = -5", "[0, inf)"});
}
TEST_CASE("run plan: 1 <= snapshots_per_block", "[parameters][run]") {
    RunPlan p; p.snapshots_per_block = 0;
    refused<parameter_error>([&] { p.validate(); }, {"snapshots_per_block = 0", "[1, inf)"});
}
TEST_CASE("steady state: 0 < window", "[parameters][run]") {
    SteadyStateOptions o; o.window = 0;
    refused<parameter_error>([&] { o.validate(); }, {"steady window = 0", "(0, inf)"});
}
TEST_CASE("steady state: 0 < tolerance < 1", "[parameters][run]") {
    SteadyStateOptions o; o.tolerance = 1;
    refused<parameter_error>([&] { o.validate(); }, {"steady tolerance = 1", "(0, 1)"});
}
TEST_CASE("steady state: 1 <= consecutive <= 1000", "[parameters][run]") {
    SteadyStateOptions o; o.consecutive = 0;
    refused<parameter_error>([&] { o.validate(); }, {"steady consecutive = 0", "[1, 1000]"});
}
TEST_CASE("regime: 0 < band <= 1", "[parameters][regime]") {
    RegimeCriteria k; k.band = 0;
    refused<parameter_error>([&] { k.validate(); }, {"regime band = 0", "(0, 1]"});
}
TEST_CASE("regime: 0 < support_dilution < 1", "[parameters][regime]") {
    RegimeCriteria k; k.support_dilution = 1;
    refused<parameter_error>([&] { k.validate(); }, {"regime support_dilution = 1", "(0, 1)"});
}
TEST_CASE("regime: 0 < roll_ratio", "[parameters][regime]") {
    RegimeCriteria k; k.roll_ratio = -0.02;
    refused<parameter_error>([&] { k.validate(); }, {"regime roll_ratio = -0.02", "(0, inf)"});
}
TEST_CASE("regime: 0 <= arrested_velocity", "[parameters][regime]") {
    RegimeCriteria k; k.arrested_velocity = -1;
    refused<parameter_error>([&] { k.validate(); }, {"regime arrested_velocity = -1", "[0, inf)"});
}

// =======================================================================================
// Coarse graining: std::invalid_argument "granular::cg: NAME = VALUE is invalid; allowed: RANGE"
// =======================================================================================

namespace {
using YZLucy = cg::CoarseGrainer<cg::YZ, cg::Lucy>;
YZLucy make_cg(double cutoff, double grid) {
    cg::CoarseGrainingParameters p;
    p.cutoff = cutoff;
    p.grid_spacing = grid;
    return YZLucy(cg::Domain::chute(10, 20, 10), p);
}
} // namespace

TEST_CASE("coarse graining: cutoff finite, > 0", "[parameters][cg]") {
    refused<std::invalid_argument>([] { make_cg(-1, 0.25); }, {"granular::cg: cutoff = -1", "allowed: finite, > 0"});
}
TEST_CASE("coarse graining: grid_spacing finite, > 0", "[parameters][cg]") {
    refused<std::invalid_argument>([] { make_cg(2, 0); }, {"grid_spacing = 0", "allowed: finite, > 0"});
}
TEST_CASE("coarse graining: at most 2e8 grid points", "[parameters][cg]") {
    refused<std::invalid_argument>([] { make_cg(2, 1e-4); }, {"grid_spacing = 0.0001", "at most 2e8 grid points"});
}
TEST_CASE("coarse graining: domain lengths finite, > 0", "[parameters][cg]") {
    refused<std::invalid_argument>([] { (void)cg::Domain::chute(10, 20, 0); },
                                   {"domain length along z = 0", "allowed: finite, > 0"});
}
TEST_CASE("coarse graining: snapshots_per_block >= 1", "[parameters][cg]") {
    const auto g = make_cg(2, 1);
    refused<std::invalid_argument>([&] { cg::TimeAverage(g, 0); }, {"snapshots_per_block = 0", "allowed: >= 1"});
}
TEST_CASE("coarse graining: default_cutoff radii finite, > 0", "[parameters][cg]") {
    refused<std::invalid_argument>([] { (void)cg::default_cutoff(-0.5, 0.5); },
                                   {"radius_small = -0.5", "allowed: finite, > 0"});
}
TEST_CASE("coarse graining: particle species 0 or 1, radius and mass >= 0", "[parameters][cg]") {
    const auto g = make_cg(2, 1);
    std::vector<double> x{1}, y{5}, z{1}, v{0}, r{0.5}, m{1}, bad_m{-1};
    std::vector<int> sp{2}, sp_ok{0};
    refused<std::invalid_argument>([&] { (void)g.moments(cg::ParticleSpans{x, y, z, v, v, v, r, m, sp}); },
                                   {"species[0] = 2", "allowed: 0 (small) or 1 (large)"});
    refused<std::invalid_argument>([&] { (void)g.moments(cg::ParticleSpans{x, y, z, v, v, v, r, bad_m, sp_ok}); },
                                   {"mass[0] = -1", "allowed: finite, >= 0"});
}
TEST_CASE("coarse graining: vertical profile at 0 <= y <= W", "[parameters][cg]") {
    const auto g = make_cg(2, 1);
    std::vector<double> x{1}, y{5}, z{1}, v{0}, r{0.5}, m{1};
    std::vector<int> sp{0};
    const auto f = cg::snapshot_fields(g, cg::ParticleSpans{x, y, z, v, v, v, r, m, sp});
    refused<std::invalid_argument>([&] { (void)cg::vertical_profile(f, 25); }, {"y = 25", "allowed: 0 <= y <= 20"});
}
TEST_CASE("coarse graining: steady-state tolerance finite, > 0", "[parameters][cg]") {
    refused<std::invalid_argument>([] { cg::SteadyStateMonitor(1, 10, 0.0); },
                                   {"tolerance = 0", "allowed: finite, > 0"});
}

// =======================================================================================
// Kinetic theory: std::invalid_argument "granular::kinetic_theory::FN: NAME = VALUE is outside
// the allowed range RANGE"
// =======================================================================================

TEST_CASE("kinetic theory: 0 < c < c_M", "[parameters][kt]") {
    refused<std::invalid_argument>([] { (void)kt::radial_distribution(0.75); },
                                   {"radial_distribution: c = 0.75", "allowed range (0, c_M) = (0, 0.697156"});
}
TEST_CASE("kinetic theory: 0.49 < c_M < 1", "[parameters][kt]") {
    refused<std::invalid_argument>([] { (void)kt::radial_distribution(0.3, 0.4); },
                                   {"c_M = 0.4", "allowed range (0.49, 1)"});
}
TEST_CASE("kinetic theory: 0 < radii", "[parameters][kt]") {
    refused<std::invalid_argument>([] { (void)kt::delta_r(-1, 0.5); }, {"delta_r: r_S = -1", "(0, inf)"});
}
TEST_CASE("kinetic theory: volume fraction of 0 < number_density < 1", "[parameters][kt]") {
    refused<std::invalid_argument>([] { (void)kt::number_density(1.2, 0.5); }, {"c = 1.2", "allowed range (0, 1)"});
}
TEST_CASE("kinetic theory: 0 < temperature", "[parameters][kt]") {
    refused<std::invalid_argument>([] { (void)kt::dimensionless_temperature(-1.0, 1.0); },
                                   {"dimensionless_temperature: T = -1", "(0, inf)"});
}
TEST_CASE("kinetic theory: 0 < w0", "[parameters][kt]") {
    refused<std::invalid_argument>([] { (void)kt::segregation_index(1.0, 0.0, 2.0); }, {"w0 = 0", "(0, inf)"});
}
TEST_CASE("kinetic theory: theory region 0 <= threshold <= 1", "[parameters][kt]") {
    const kt::Field c = kt::Field::Constant(2, 2, 0.5);
    refused<std::invalid_argument>([&] { (void)kt::theory_region(c, 1.5); }, {"threshold = 1.5", "[0, 1]"});
}
TEST_CASE("kinetic theory: 0 < cos_theta <= 1 for different materials", "[parameters][kt]") {
    kt::Grid g;
    g.y = {0, 1};
    g.z = {0, 1};
    const kt::Field one = kt::Field::Constant(2, 2, 1.0), c = kt::Field::Constant(2, 2, 0.59);
    const kt::Field X = kt::Field::Zero(2, 2);
    kt::SegregationModel m;
    m.same_material = false;
    m.cos_theta = 0;
    refused<std::invalid_argument>([&] { (void)kt::predict_segregation(g, one, c, one, X, m); },
                                   {"cos_theta = 0", "allowed range (0, 1"});
}
TEST_CASE("kinetic theory: inclination -pi/2 <= theta <= pi/2", "[parameters][kt]") {
    kt::Grid g;
    g.y = {0, 1};
    g.z = {0, 1};
    const kt::Field T = kt::Field::Constant(2, 2, 1.0), c = kt::Field::Constant(2, 2, 0.59);
    const kt::Field X = kt::Field::Zero(2, 2);
    refused<std::invalid_argument>([&] { (void)kt::diffusion_velocity(g, T, c, X, kt::SegregationModel{}, 2.0); },
                                   {"theta (rad) = 2", "[-1.570796327, 1.570796327]"});
}

// =======================================================================================
// granular-chute: exit status 1 (CLI11 parse errors: its own codes), message on stderr,
// no output folder
// =======================================================================================

TEST_CASE("granular-chute: 0 <= --angle < 90", "[parameters][cli][chute]") {
    chute_refused("chute_angle", "--angle 95", {"granular-chute: error: angle = 95", "[0, 90)"});
}
TEST_CASE("granular-chute: 0 <= --phi-s <= 1", "[parameters][cli][chute]") {
    chute_refused("chute_phi_s", "--phi-s 1.5", {"small_fraction = 1.5", "[0, 1]"});
}
TEST_CASE("granular-chute: 0 < --hold-up", "[parameters][cli][chute]") {
    chute_refused("chute_hold_up", "--hold-up 0", {"hold_up = 0", "(0, inf)"});
}
TEST_CASE("granular-chute: 0 <= --polydispersity < 0.5", "[parameters][cli][chute]") {
    chute_refused("chute_poly", "--polydispersity 0.7", {"polydispersity = 0.7", "[0, 0.5)"});
}
TEST_CASE("granular-chute: 0 <= --mu-gg", "[parameters][cli][chute]") {
    chute_refused("chute_mu", "--mu-gg -0.1", {"grain-grain material.friction = -0.1", "[0, inf)"});
}
TEST_CASE("granular-chute: 0 < --dt <= t_c/50", "[parameters][cli][chute]") {
    chute_refused("chute_dt", "--dt 0.01", {"time_step = 0.01", "(0, t_c/50 = "});
}
TEST_CASE("granular-chute: 0 < --skin", "[parameters][cli][chute]") {
    chute_refused("chute_skin", "--skin 0", {"skin = 0", "(0, 5]"});
}
TEST_CASE("granular-chute: 0 < --time", "[parameters][cli][chute]") {
    chute_refused("chute_time", "--time 0", {"time = 0", "(0, inf)"});
}
TEST_CASE("granular-chute: 0 < --sample-every", "[parameters][cli][chute]") {
    chute_refused("chute_sample", "--sample-every -1", {"sample-every = -1", "(0, inf)"});
}
TEST_CASE("granular-chute: 0 < --cg-every", "[parameters][cli][chute]") {
    chute_refused("chute_cg_every", "--cg-every 0", {"cg-every = 0", "(0, inf)"});
}
TEST_CASE("granular-chute: 0 <= --cg-start < time", "[parameters][cli][chute]") {
    chute_refused("chute_cg_start", "--time 20 --cg-start 25", {"cg-start = 25", "[0, 20)"});
    chute_refused("chute_cg_start_neg", "--cg-start -3", {"cg-start = -3", "[0, 20)"});
}
TEST_CASE("granular-chute: --grid finite, > 0 (before any output)", "[parameters][cli][chute]") {
    chute_refused("chute_grid", "--grid 0", {"grid_spacing = 0", "allowed: finite, > 0"});
}
TEST_CASE("granular-chute: --cutoff finite, > 0 when given", "[parameters][cli][chute]") {
    chute_refused("chute_cutoff", "--cutoff -2", {"cutoff = -2", "(0, inf)"});
}
TEST_CASE("granular-chute: --cg-zmax finite, > 0 when given", "[parameters][cli][chute]") {
    chute_refused("chute_cg_zmax", "--cg-zmax 0", {"cg-zmax = 0", "(0, inf)"});
}
TEST_CASE("granular-chute: a non-numeric value is refused by the parser", "[parameters][cli][chute]") {
    chute_refused("chute_nonnumeric", "--angle abc", {"--angle", "abc"});
}
TEST_CASE("granular-chute: an unknown option is refused", "[parameters][cli][chute]") {
    chute_refused("chute_unknown", "--anlge 30", {"--anlge"});
}
TEST_CASE("granular-chute: --state must exist", "[parameters][cli][chute]") {
    chute_refused("chute_state_missing", "--state /nonexistent/state.txt",
                  {"--state", "/nonexistent/state.txt", "does not exist"});
}
TEST_CASE("granular-chute: --state malformed line refused with file:line", "[parameters][cli][chute][state]") {
    if (!have(chute_exe, GRANULAR_HAVE_EXAMPLES)) return;
    const fs::path d = scratch("chute_state_malformed");
    const fs::path s = d / "state.txt";
    write_file(s, "# test\n1 0.5 1 2 2 0.5 0 0 0 0 0 0\n2 0.5 1 4 x 0.5 0 0 0 0 0 0\n");
    check_refused(run(chute_exe, d, "--quiet --no-plot --state " + quote(s.string())),
                  {s.string() + ":3", "column 5 (y) = 'x' is not a finite number"});
}
TEST_CASE("granular-chute: --state particles inside the cell", "[parameters][cli][chute][state]") {
    if (!have(chute_exe, GRANULAR_HAVE_EXAMPLES)) return;
    const fs::path d = scratch("chute_state_outside");
    const fs::path s = d / "state.txt";
    write_file(s, "# made for L = 20\n1 0.5 1 2 2 0.5 0 0 0 0 0 0\n2 0.5 1 15 2 0.5 0 0 0 0 0 0\n");
    check_refused(run(chute_exe, d, "--quiet --no-plot --length 10 --state " + quote(s.string())),
                  {s.string() + ":3", "particle id 2 is outside the cell", "x = 15", "[0, L = 10]"});
}
TEST_CASE("granular-chute: --state particles overlapping by at most the tolerance", "[parameters][cli][chute][state]") {
    if (!have(chute_exe, GRANULAR_HAVE_EXAMPLES)) return;
    const fs::path d = scratch("chute_state_overlap");
    const fs::path s = d / "state.txt";
    write_file(s, "1 0.5 1 2 2 0.5 0 0 0 0 0 0\n2 0.5 1 2.5 2 0.5 0 0 0 0 0 0\n");
    check_refused(run(chute_exe, d, "--quiet --no-plot --state " + quote(s.string())),
                  {s.string() + ":2", "particle id 2 overlaps particle id 1 (line 1)", "overlap / smaller radius = 1",
                   "[0, overlap_tolerance = 0.05]"});
}

// =======================================================================================
// segregation_theory: exit status 1, message on stderr, no output folder
// =======================================================================================

TEST_CASE("segregation_theory: 0 < --r-small", "[parameters][cli][kt]") {
    kt_refused("kt_r_small", "--r-small -1", {"--r-small = -1", "(0, inf)"});
}
TEST_CASE("segregation_theory: 0 < --r-large", "[parameters][cli][kt]") {
    kt_refused("kt_r_large", "--r-large 0", {"--r-large = 0", "(0, inf)"});
}
TEST_CASE("segregation_theory: 0 < --density", "[parameters][cli][kt]") {
    kt_refused("kt_density", "--density -2", {"--density = -2", "(0, inf)"});
}
TEST_CASE("segregation_theory: 0 < --density-large", "[parameters][cli][kt]") {
    kt_refused("kt_density_large", "--density-large 0", {"--density-large = 0", "(0, inf)"});
}
TEST_CASE("segregation_theory: -90 < --theta < 90", "[parameters][cli][kt]") {
    kt_refused("kt_theta", "--theta 95", {"--theta = 95", "(-90, 90)"});
}
TEST_CASE("segregation_theory: 0 < --g-cos-theta <= 1", "[parameters][cli][kt]") {
    kt_refused("kt_gcos", "--g-cos-theta 1.5", {"--g-cos-theta = 1.5", "allowed range (0, 1"});
}
TEST_CASE("segregation_theory: 0.49 < --c-M < 1", "[parameters][cli][kt]") {
    kt_refused("kt_c_M", "--c-M 0.3", {"c_M = 0.3", "(0.49, 1)"});
}
TEST_CASE("segregation_theory: 0 < --c-uniform < c_M", "[parameters][cli][kt]") {
    kt_refused("kt_c_uniform", "--c-uniform 0.8", {"c = 0.8", "(0, c_M) = (0, 0.697156"});
}
TEST_CASE("segregation_theory: 0 <= --threshold <= 1", "[parameters][cli][kt]") {
    kt_refused("kt_threshold", "--threshold 2", {"threshold = 2", "[0, 1]"});
}
TEST_CASE("segregation_theory: 0 < --w0", "[parameters][cli][kt]") {
    kt_refused("kt_w0", "--w0 -1", {"w0 = -1", "(0, inf)"});
}
TEST_CASE("segregation_theory: 0 < --temperature-factor", "[parameters][cli][kt]") {
    kt_refused("kt_tfactor", "--temperature-factor 0", {"--temperature-factor = 0", "(0, inf)"});
}
TEST_CASE("segregation_theory: --coefficients paper or exact", "[parameters][cli][kt]") {
    kt_refused("kt_coefficients", "--coefficients printed", {"--coefficients", "printed", "paper", "exact"});
}
TEST_CASE("segregation_theory: --input must be a readable fields CSV", "[parameters][cli][kt]") {
    if (!have(kt_exe, GRANULAR_HAVE_EXAMPLES)) return;
    const fs::path d = scratch("kt_input_missing");
    check_refused(run(kt_exe, d, "--no-plot --input /nonexistent/fields.csv"),
                  {"/nonexistent/fields.csv", "cannot open"});
}
TEST_CASE("segregation_theory: --input malformed CSV refused with file:line", "[parameters][cli][kt]") {
    if (!have(kt_exe, GRANULAR_HAVE_EXAMPLES)) return;
    const fs::path d = scratch("kt_input_malformed");
    const fs::path csv = d / "fields.csv";
    write_file(csv, "y,z,n,c,T,X\n0,0,1,0.5,1,0\n0,1,1,0.5,oops,0\n");
    check_refused(run(kt_exe, d, "--no-plot --input " + quote(csv.string())),
                  {csv.string() + ":3", "column 'T': 'oops' is not a number"});
}

// =======================================================================================
// bench_chute_step
// =======================================================================================

TEST_CASE("bench_chute_step: --steps a positive number", "[parameters][cli][bench]") {
    if (!have(bench_exe, GRANULAR_HAVE_BENCHMARKS)) return;
    const fs::path d = scratch("bench_steps");
    check_refused(run(bench_exe, d, "--steps 0", false), {"--steps", "Value 0 not in range 0"});
}
TEST_CASE("bench_chute_step: --check-every in [0, 1e9]", "[parameters][cli][bench]") {
    if (!have(bench_exe, GRANULAR_HAVE_BENCHMARKS)) return;
    const fs::path d = scratch("bench_check_every");
    check_refused(run(bench_exe, d, "--steps 1 --check-every -1", false), {"--check-every", "-1", "not in range"});
}
TEST_CASE("bench_scaling: --threads in [1, 1024]", "[parameters][cli][bench]") {
    if (!have(scaling_exe, GRANULAR_HAVE_BENCHMARKS)) return;
    const fs::path d = scratch("scaling_threads");
    check_refused(run(scaling_exe, d, "--threads 0", false), {"--threads", "0", "not in range"});
}
TEST_CASE("bench_chute_step: --state header must carry the contact parameters", "[parameters][cli][bench]") {
    if (!have(bench_exe, GRANULAR_HAVE_BENCHMARKS)) return;
    const fs::path d = scratch("bench_header");
    const fs::path s = d / "state.txt";
    write_file(s, "# no parameters\n1 0.5 1 2 2 0.5 0 0 0 0 0 0\n");
    check_refused(run(bench_exe, d, "--steps 1 --state " + quote(s.string()), false),
                  {s.string(), "header has no 'kn = <number>'"});
}
TEST_CASE("bench_chute_step: --state particles must not overlap", "[parameters][cli][bench][state]") {
    if (!have(bench_exe, GRANULAR_HAVE_BENCHMARKS)) return;
    const fs::path d = scratch("bench_overlap");
    const fs::path s = d / "state.txt";
    write_file(s, std::string(bench_header) + "1 0.5 1 2 2 0.5 0 0 0 0 0 0\n2 0.5 1 8 8 0.5 0 0 0 0 0 0\n"
                                              "3 0.5 1 2.6 2.2 0.5 0 0 0 0 0 0\n");
    check_refused(run(bench_exe, d, "--steps 1 --state " + quote(s.string()), false),
                  {s.string() + ":6", "particle id 3 overlaps particle id 1 (line 4)", "overlap_tolerance = 0.05"});
}
