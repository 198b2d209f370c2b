// granular-composition-sweep: the paper's figures 5 and 6. 0.75/1.5 D mixtures with the volume
// (= mass) fraction of small grains Phi_S over a list, at a dense angle (20 deg) and a supported
// angle (35 deg). For each case: run to steady state (or the user maximum), time-average the
// coarse-grained fields, write the vertical profiles of V_x, c (and c_L/c, T) at the channel
// centre y = W/2, and the mass flow rate, total and per species. Output folder:
//   parameters.json, summary.csv, theta<angle>_phi<phi>/{timeseries.csv, steady_state.csv,
//   fields.csv, fields.vti, profile_centre.csv, final_state.txt, result.json},
//   fig5_profiles.png, fig6_mass_flow.png
// Phi_S = 0 or 1 are monodisperse flows of large or small grains; their flow is reported
// under the species that is present.
// Interrupted? Run the same command again: it resumes.
#include <cmath>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <granular/study.hpp>

#include "../common/study_cli.hpp"

using namespace granular;
using namespace granular::study;

int main(int argc, char** argv) {
    CLI::App app{"granular-composition-sweep: profiles and mass flow rate vs fraction of small grains (paper figs 5, 6)"};
    StudyCli cli;
    cli.add(app, "out/composition_sweep");
    std::string phi_text = "0,0.25,0.5,0.75,1", angles_text = "20,35";
    double d_small = 0.75, d_large = 1.5;
    app.add_option("--phi", phi_text, "fractions of small grains Phi_S in [0, 1], comma separated")->capture_default_str();
    app.add_option("--angles", angles_text, "inclinations [deg] (paper: 20 dense, 35 supported)")->capture_default_str();
    app.add_option("--d-small", d_small, "mean diameter of the small grains [D]")->capture_default_str();
    app.add_option("--d-large", d_large, "mean diameter of the large grains [D]")->capture_default_str();
    CLI11_PARSE(app, argc, argv);
    try {
        const ScaleSettings scale = cli.settings();
        const auto phis = parse_list(phi_text, "--phi");
        const auto angles = parse_list(angles_text, "--angles");
        for (double p : phis) require_range("--phi", p, 0.0, bound::closed, 1.0, bound::closed);
        for (double a : angles) require_range("--angles", a, 0.0, bound::open, 90.0, bound::open);
        std::vector<CaseSpec> cases;
        for (double a : angles)
            for (double p : phis) {
                CaseSpec c = cli.base_case(scale);
                c.chute.angle = a;
                c.chute.small_fraction = p;
                c.chute.diameter_small = d_small;
                c.chute.diameter_large = d_large;
                c.name = fmt::format("theta{:g}_phi{:.2f}", a, p);
                cases.push_back(c);
            }
        Record study = cli.study_record(scale);
        study.set("phi", phi_text);
        study.set("angles", angles_text);
        study.set("diameter_small", d_small);
        study.set("diameter_large", d_large);
        study.set("profile_y", "W/2 (channel centre)");
        const std::string out = cli.options.output;
        if (cli.options.fresh && fs::exists(out)) fs::remove_all(out);
        write_parameters(out + "/parameters.json", "granular-composition-sweep", scale, command_line(argc, argv), study,
                         cases);
        if (!cli.options.quiet) fmt::print(stderr, "{}\n{} cases into {}\n", scale.description, cases.size(), out);

        const auto records = run_cases(cases, cli.options, [&](const CaseSpec& spec, const RunResult& r,
                                                               const std::string& folder, Record& /*rec*/) {
            const double yc = 0.5 * spec.chute.width;
            const auto prof = cg::vertical_profile(r.fields, yc);
            std::string csv = fmt::format("# vertical profiles at the channel centre y = {:g}, {} (Phi_S = {:g}, theta = "
                                          "{:g}); {} snapshots\nz,c,c_S,c_L,Vx,Vx_S,Vx_L,cL_over_c,T,rhoVx\n",
                                          yc, scale.description, spec.chute.small_fraction, spec.chute.angle,
                                          r.fields.snapshots);
            for (std::size_t k = 0; k < prof.z.size(); ++k) {
                const auto e = static_cast<Eigen::Index>(k);
                csv += fmt::format("{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g}\n", prof.z[k],
                                   prof.mean.c(e), prof.mean.c_S(e), prof.mean.c_L(e), prof.mean.Vx(e),
                                   prof.mean.Vx_S(e), prof.mean.Vx_L(e), prof.mean.cL_over_c(e), prof.mean.T(e),
                                   prof.mean.rhoVx(e));
            }
            write_file_atomically(folder + "/profile_centre.csv", csv);
        });
        const std::vector<std::string> keys{
            "name", "angle", "small_fraction", "particles", "mass_flow", "mass_flow_small", "mass_flow_large",
            "cg_mass_flow", "cg_mass_flow_small", "cg_mass_flow_large", "com_height", "com_height_small",
            "com_height_large", "mean_vx", "steady_reached", "steady_time", "transient_end", "end_time", "wall_seconds"};
        write_summary(out + "/summary.csv", records, keys,
                      {"granular-composition-sweep " + std::string(version_string) + ", " + scale.description,
                       "mass_flow*: sum m v_x / L averaged over the averaging phase [m* sqrt(g/D)]; cg_mass_flow*: "
                       "integral of rho V_x over the coarse-grained section (kernel mass past the walls lost)"});
        fmt::print("{}\n{:<18} {:>6} {:>6} {:>10} {:>10} {:>10} {:>8}\n", scale.description, "case", "angle", "Phi_S",
                   "Q", "Q_S", "Q_L", "steady");
        for (const auto& r : records)
            fmt::print("{:<18} {:>6g} {:>6.2f} {:>10.4g} {:>10.4g} {:>10.4g} {:>8}\n", r.text("name"), r.number("angle"),
                       r.number("small_fraction"), r.number("mass_flow"), r.number("mass_flow_small"),
                       r.number("mass_flow_large"),
                       r.number("steady_reached") != 0 ? fmt::format("{:g}", r.number("steady_time")) : "no");
        fmt::print("wrote {}/summary.csv, parameters.json and one folder per case\n", out);
        if (!cli.no_plot) run_plot(scripts_dir() + "/plot_composition.py", {out}, cli.options.quiet);
        else fmt::print("pictures: /usr/bin/python3 {}/plot_composition.py {}\n", scripts_dir(), out);
    } catch (const std::exception& e) {
        fmt::print(stderr, "granular-composition-sweep: error: {}\n", e.what());
        return 1;
    }
    return 0;
}
