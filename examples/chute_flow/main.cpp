// granular-chute: the paper's chute flow (section 2) from the command line.
//
// Defaults are a small demo (50:50 mixture 0.85/1.15 at 35 deg in a 10 x 20 cell, H = 4,
// 20 time units, fields averaged over the last third) that runs in about a minute on one
// core; --paper switches to the paper's cell (L = 20, W = 40, H = 6) and times, and
// --d-small 0.75 --d-large 1.5 to the paper's main mixture. Writes to --output:
//   parameters.json, timeseries.csv, steady_state.csv, fields.csv (+ fields.vti), final_state.txt,
//   fields.png. The run goes through granular::RunDriver (include/granular/run_driver.hpp):
//   progress on stderr, checkpoints every --checkpoint-every time units, and an interrupted run
//   resumes from its checkpoint when the same command is run again.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <granular/chute.hpp>
#include <granular/coarse_graining.hpp>
#include <granular/run_driver.hpp>
#include <granular/study.hpp>
#include <granular/state_check.hpp>

namespace fs = std::filesystem;
using namespace granular;

int main(int argc, char** argv) {
    CLI::App app{"granular-chute: DEM of an inclined chute flow of a binary mixture (Neveu et al.)"};
    ChuteParameters c;
    c.length = 10;
    c.width = 20;
    c.hold_up = 4;
    c.diameter_small = 0.85;  // the paper's r_L / r_S = 1.35 mixture (figure 7)
    c.diameter_large = 1.15;
    double mu_gg = paper_grain_grain().friction;
    double total_time = 20, dt = 2e-5, sample_every = 0.1, cg_start = -1, cg_every = 0.05, grid = 0.25, skin = granular::default_verlet_skin;
    double cutoff = -1, cg_zmax = -1;
    std::string output = "out/chute", state;
    bool paper = false, mono = false, quiet = false, plot = true, steady = false, fresh = false, keep_checkpoint = false;
    double steady_window = 2.0, checkpoint_every = 5.0;
    app.add_flag("--paper", paper, "paper scale: L = 20, W = 40, H = 6, time 1200, fields averaged over the last 200, 0.75/1.5 mixture");
    app.add_option("--angle", c.angle, "inclination theta [deg], [0, 90)")->capture_default_str();
    app.add_option("--length", c.length, "periodic length L [D]")->capture_default_str();
    app.add_option("--width", c.width, "channel width W [D]")->capture_default_str();
    app.add_option("--hold-up", c.hold_up, "mass hold-up H [D]")->capture_default_str();
    app.add_option("--d-small", c.diameter_small, "mean diameter of small grains [D]")->capture_default_str();
    app.add_option("--d-large", c.diameter_large, "mean diameter of large grains [D]")->capture_default_str();
    app.add_option("--phi-s", c.small_fraction, "volume fraction of small grains Phi_S, [0, 1]")->capture_default_str();
    app.add_flag("--mono", mono, "monodisperse grains of diameter 1 (+- polydispersity)");
    app.add_option("--polydispersity", c.polydispersity, "relative half-width of the diameter spread")->capture_default_str();
    app.add_option("--initial-velocity", c.initial_velocity, "initial V_x [sqrt(gD)]")->capture_default_str();
    app.add_option("--mu-gg", mu_gg, "grain-grain friction (not printed in the paper)")->capture_default_str();
    app.add_option("--seed", c.seed, "random seed of the initial state")->capture_default_str();
    app.add_option("--time", total_time, "simulated time [sqrt(D/g)]")->capture_default_str();
    app.add_option("--dt", dt, "time step [sqrt(D/g)]")->capture_default_str();
    app.add_option("--skin", skin, "Verlet-list skin [D]")->capture_default_str();
    app.add_option("--sample-every", sample_every, "time between time-series rows")->capture_default_str();
    app.add_option("--cg-start", cg_start, "start of the field averaging (default: last third)");
    app.add_option("--cg-every", cg_every, "time between coarse-graining snapshots")->capture_default_str();
    app.add_option("--grid", grid, "coarse-graining grid spacing [D]")->capture_default_str();
    app.add_option("--cutoff", cutoff, "Lucy cutoff [D] (default: 2 (r_S + r_L), the paper's window)");
    app.add_option("--cg-zmax", cg_zmax, "top of the coarse-graining grid [D] (default: 4 H + 4)");
    app.add_option("--state", state, "start from this state file instead of the lattice")->check(CLI::ExistingFile);
    app.add_option("--output", output, "output folder")->capture_default_str();
    app.add_flag("--quiet", quiet, "no progress on stderr");
    app.add_flag("--steady", steady, "end the transient at steady state (1 % criterion, docs/studies.md); --cg-start is then the maximum");
    app.add_option("--steady-window", steady_window, "window of the steady-state criterion [time units]")->capture_default_str();
    app.add_option("--checkpoint-every", checkpoint_every, "checkpoint interval [time units] (0: none); a run with a checkpoint in --output resumes")->capture_default_str();
    app.add_flag("--fresh", fresh, "ignore a checkpoint left in --output by an interrupted run");
    app.add_flag("--keep-checkpoint", keep_checkpoint, "keep the last checkpoint.bin after the run");
    app.add_flag("!--no-plot", plot, "do not call scripts/plot_fields.py");
    CLI11_PARSE(app, argc, argv);
    if (paper) {
        c.length = 20; c.width = 40; c.hold_up = 6;
        if (app.count("--d-small") == 0) c.diameter_small = 0.75;
        if (app.count("--d-large") == 0) c.diameter_large = 1.5;
        if (app.count("--time") == 0) total_time = 1200;
        if (app.count("--cg-start") == 0) cg_start = total_time - 200;
    }
    if (mono) { c.diameter_small = c.diameter_large = 1.0; c.small_fraction = 1.0; }
    try {
        // options whose default is computed: a value given explicitly must be valid
        if (app.count("--cutoff") != 0) require_positive("cutoff", cutoff);
        if (app.count("--cg-zmax") != 0) require_positive("cg-zmax", cg_zmax);
        if (app.count("--cg-start") == 0 && cg_start < 0) cg_start = total_time * 2.0 / 3.0;
        require_positive("time", total_time);
        require_positive("sample-every", sample_every);
        require_positive("cg-every", cg_every);
        require_range("cg-start", cg_start, 0.0, bound::closed, total_time, bound::open);
        const MaterialTable materials = paper_materials(mu_gg);
        ParticleData particles;
        if (!state.empty()) {
            const double threshold = 0.25 * (c.diameter_small + c.diameter_large);
            auto loaded = read_state(state, species_by_radius(threshold));
            validate_state_geometry(loaded, ChuteBoundary(c.length, c.width, c.angle));
            particles = std::move(loaded.particles);
        } else {
            particles = make_chute_particles(c);
        }
        ChuteSimulation sim(std::move(particles), ChuteBoundary(c.length, c.width, c.angle), materials,
                            SimulationOptions{dt}, VerletList(skin));
        // coarse graining of the y-z section (averaged along x), Lucy kernel
        double rs = 0.5 * c.diameter_small, rl = 0.5 * c.diameter_large;
        if (app.count("--cutoff") == 0) cutoff = cg::default_cutoff(rs, rl);
        if (app.count("--cg-zmax") == 0) cg_zmax = 4 * c.hold_up + 4;
        cg::CoarseGrainer<cg::YZ, cg::Lucy> cgr(cg::Domain::chute(c.length, c.width, cg_zmax),
                                                {.cutoff = cutoff, .grid_spacing = grid});
        RunPlan plan;  // fixed-length transient (or to steady state with --steady), then averaging
        plan.max_transient = cg_start;
        plan.average_time = total_time - cg_start;
        plan.detect_steady = steady;
        plan.steady.window = steady_window;
        plan.sample_every = sample_every;
        plan.cg_every = cg_every;
        plan.checkpoint_every = checkpoint_every;
        plan.snapshots_per_block = 10;
        plan.validate();
        study::CaseSpec spec;  // for the parameters record and the checkpoint fingerprint
        spec.name = fs::path(output).filename().string();
        spec.chute = c;
        spec.mu_gg = mu_gg;
        spec.dt = dt;
        spec.skin = skin;
        spec.grid_spacing = grid;
        spec.zmax = cg_zmax;
        spec.state = state;
        spec.plan = plan;
        const std::string fingerprint = spec.fingerprint() + fmt::format(" cutoff={:.17g}", cutoff);
        if (fresh && fs::exists(output + "/checkpoint.bin")) fs::remove(output + "/checkpoint.bin");
        fs::create_directories(output);  // only now: a refused input leaves no output folder
        const auto& p = sim.particles();
        const std::size_t n = p.size();
        write_file_atomically(output + "/parameters.json",
                              fmt::format("{{\n  \"program\": \"granular-chute\", \"library\": \"granular\", "
                                          "\"version\": \"{}\",\n  \"particles\": {}, \"cutoff\": {:.17g},\n  "
                                          "\"case\": {}\n}}\n",
                                          version_string, n, cutoff, study::case_json(spec)));
        RunDriver driver(sim, cgr, plan, output, fingerprint, Progress(quiet));
        if (driver.resume() && !quiet)
            fmt::print(stderr, "resumed from {} at t = {:g}\n", driver.checkpoint_path(), sim.time());
        const RunResult r = driver.run();
        if (fs::exists(driver.checkpoint_path()) && !keep_checkpoint) fs::remove(driver.checkpoint_path());
        const auto& fields = r.fields;
        const auto o = measure_flow(p, c.length, sim.time(), sim.contact_count());
        fmt::print("particles: {}  time: {:g}  mass flow Q = {:.4g} (small {:.4g}, large {:.4g})\n", n, sim.time(),
                   o.mass_flow, o.mass_flow_small, o.mass_flow_large);
        fmt::print("centre of mass z: mixture {:.3f}, small {:.3f}, large {:.3f}; mean v_x {:.3f}\n", o.com_height,
                   o.com_height_small, o.com_height_large, o.mean_vx);
        fmt::print("fields averaged over {} snapshots from t = {:g}{}\n", fields.snapshots, r.transient_end,
                   steady ? (r.steady_reached ? fmt::format(" (steady state at t = {:g})", r.steady_time)
                                              : std::string(" (steady state not reached: --cg-start is the maximum)"))
                          : std::string());
        fmt::print("{:.3g} particle-steps/s, {:.0f} s\n", r.particle_steps_per_second, r.wall_seconds);
        fmt::print("wrote {}/{{parameters.json,timeseries.csv,steady_state.csv,fields.csv,fields.vti,final_state.txt}}\n",
                   output);
        const std::string script = std::string(GRANULAR_SCRIPTS_DIR) + "/plot_fields.py";
        if (plot && fs::exists(script) && fs::exists("/usr/bin/python3")) {
            const std::string cmd = fmt::format("/usr/bin/python3 '{}' '{}/fields.csv' -o '{}/fields.png' --profile-y {}",
                                                script, output, output, c.width / 4);
            if (std::system(cmd.c_str()) == 0) fmt::print("wrote {}/fields.png\n", output);
            else fmt::print(stderr, "warning: plotting failed ({}); install python3-matplotlib\n", cmd);
        }
    } catch (const std::exception& e) {
        fmt::print(stderr, "granular-chute: error: {}\n", e.what());
        return 1;
    }
    return 0;
}
