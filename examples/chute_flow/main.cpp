// granular-chute: the paper's chute flow (section 2) from the command line.
//
// Defaults are a small demo (50:50 mixture 0.85/1.15 at 35 deg in a 10 x 20 cell, H = 4,
// 20 time units, fields averaged over the last third) that runs in about a minute on one
// core; --paper switches to the paper's cell (L = 20, W = 40, H = 6) and times, and
// --d-small 0.75 --d-large 1.5 to the paper's main mixture. Writes to --output:
//   parameters.json, timeseries.csv, fields.csv (+ fields.vti), final_state.txt, fields.png
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/os.h>

#include <granular/chute.hpp>
#include <granular/coarse_graining.hpp>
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
    double total_time = 20, dt = 2e-5, sample_every = 0.1, cg_start = -1, cg_every = 0.05, grid = 0.25, skin = 0.1;
    double cutoff = -1, cg_zmax = -1;
    std::string output = "out/chute", state;
    bool paper = false, mono = false, quiet = false, plot = true;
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
        fs::create_directories(output);  // only now: a refused input leaves no output folder
        const auto& p = sim.particles();
        const std::size_t n = p.size();
        {
            auto j = fmt::output_file(output + "/parameters.json");
            j.print("{{\n  \"library\": \"granular\", \"version\": \"0.1.0\",\n");
            j.print("  \"angle\": {}, \"length\": {}, \"width\": {}, \"hold_up\": {},\n", c.angle, c.length, c.width, c.hold_up);
            j.print("  \"diameter_small\": {}, \"diameter_large\": {}, \"small_fraction\": {}, \"polydispersity\": {},\n",
                    c.diameter_small, c.diameter_large, c.small_fraction, c.polydispersity);
            j.print("  \"initial_velocity\": {}, \"seed\": {}, \"state\": \"{}\", \"particles\": {},\n", c.initial_velocity,
                    c.seed, state, n);
            const auto& gg = materials.pair(0, 0);
            const auto& gw = materials.wall(0);
            j.print("  \"grain_grain\": {{\"kn\": {}, \"en\": {}, \"et\": {}, \"mu\": {}, \"kt\": {}}},\n", gg.normal_stiffness,
                    gg.normal_restitution, gg.tangential_restitution, gg.friction, tangential_stiffness(gg));
            j.print("  \"grain_wall\": {{\"kn\": {}, \"en\": {}, \"et\": {}, \"mu\": {}, \"kt\": {}}},\n", gw.normal_stiffness,
                    gw.normal_restitution, gw.tangential_restitution, gw.friction, tangential_stiffness(gw));
            j.print("  \"time\": {}, \"dt\": {}, \"skin\": {}, \"cg_start\": {}, \"cg_every\": {}, \"grid\": {}\n}}\n",
                    total_time, dt, skin, cg_start, cg_every, grid);
        }
        cg::TimeAverage average(cgr, 10);
        std::vector<int> species;

        auto ts = fmt::output_file(output + "/timeseries.csv");
        ts.print("{}\n", flow_csv_header());
        const auto steps = static_cast<std::size_t>(std::llround(total_time / dt));
        const auto sample_steps = std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(sample_every / dt)));
        const auto cg_steps = std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(cg_every / dt)));
        const auto cg_first = static_cast<std::size_t>(std::llround(cg_start / dt));
        const auto t0 = std::chrono::steady_clock::now();
        auto last_report = t0;
        for (std::size_t s = 1; s <= steps; ++s) {
            sim.step();
            if (s % sample_steps == 0)
                ts.print("{}\n", flow_csv_row(measure_flow(p, c.length, sim.time(), sim.contact_count())));
            if (s >= cg_first && s % cg_steps == 0) {
                cg::ParticleSpans spans{p.x, p.y, p.z, p.vx, p.vy, p.vz, p.radius, p.mass, p.species};
                average.add(cgr.moments(spans));
            }
            const auto now = std::chrono::steady_clock::now();
            if (!quiet && (now - last_report > std::chrono::seconds(2) || s == steps)) {
                last_report = now;
                const double el = std::chrono::duration<double>(now - t0).count();
                const double rate = static_cast<double>(n) * static_cast<double>(s) / el;
                fmt::print(stderr, "\rt = {:8.3f} / {:g}  ({:5.1f} %)  {:.3g} particle-steps/s  ETA {:6.0f} s   ",
                           sim.time(), total_time, 100.0 * static_cast<double>(s) / static_cast<double>(steps), rate,
                           el / static_cast<double>(s) * static_cast<double>(steps - s));
            }
        }
        if (!quiet) fmt::print(stderr, "\n");
        ts.close();
        write_state(output + "/final_state.txt", p,
                    {fmt::format(" granular-chute final state, time {}, angle {}, L = {}, W = {}", sim.time(), c.angle,
                                 c.length, c.width)});
        const auto fields = average.result();
        cg::write_csv(fields, output + "/fields.csv");
        cg::write_vti(fields, output + "/fields.vti");
        const auto o = measure_flow(p, c.length, sim.time(), sim.contact_count());
        fmt::print("particles: {}  time: {:g}  mass flow Q = {:.4g} (small {:.4g}, large {:.4g})\n", n, sim.time(),
                   o.mass_flow, o.mass_flow_small, o.mass_flow_large);
        fmt::print("centre of mass z: mixture {:.3f}, small {:.3f}, large {:.3f}; mean v_x {:.3f}\n", o.com_height,
                   o.com_height_small, o.com_height_large, o.mean_vx);
        fmt::print("fields averaged over {} snapshots from t = {:g}\n", fields.snapshots, cg_start);
        fmt::print("wrote {}/{{parameters.json,timeseries.csv,fields.csv,fields.vti,final_state.txt}}\n", output);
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
