// granular-regime-map: the paper's figures 2 and 4 (and 3). Monodisperse (D = 1 +- 8 %) and
// 50:50 bidisperse (0.75/1.5 D) chute flows over a list of inclinations; for each: run to steady
// state (or the user maximum), time-average the coarse-grained fields, record the centre-of-mass
// heights of mixture, small and large grains, the mean velocity and the mass flow rate, and
// classify the regime (dense / rolls / supported, criterion in include/granular/regime.hpp);
// report the critical angle of the supported state. Output folder:
//   parameters.json, summary.csv, results.json, <mixture>_theta<angle>/{timeseries.csv,
//   steady_state.csv, fields.csv, fields.vti, final_state.txt, result.json},
//   fig2_mono_maps.png, fig3_bi_maps.png, fig3_bi_profiles.png, fig4_centre_of_mass.png
// Interrupted (Ctrl-C, kill -9, power cut)? Run the same command again: it resumes. Run it
// again on a finished folder with other --support-dilution or --roll-ratio and the regimes are
// decided again from the measured D_b, R and <V_x>, without running the cases.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <granular/regime.hpp>
#include <granular/study.hpp>

#include "../common/study_cli.hpp"

using namespace granular;
using namespace granular::study;

int main(int argc, char** argv) {
    CLI::App app{"granular-regime-map: flow regimes vs inclination, monodisperse and 50:50 bidisperse (paper figs 2-4)"};
    StudyCli cli;
    cli.add(app, "out/regime_map");
    std::string angles_text = "19,25,30,35", mixtures_text = "mono,bi";
    RegimeCriteria criteria;
    app.add_option("--angles", angles_text, "inclinations [deg], comma separated (paper: 19 to 50)")->capture_default_str();
    app.add_option("--mixtures", mixtures_text, "mono (D = 1), bi (50:50 of 0.75/1.5 D), or both")->capture_default_str();
    app.add_option("--support-dilution", criteria.support_dilution, "regime criterion: basal dilution of a supported flow")
        ->capture_default_str();
    app.add_option("--roll-ratio", criteria.roll_ratio, "regime criterion: transverse/streamwise velocity of rolls")
        ->capture_default_str();
    CLI11_PARSE(app, argc, argv);
    try {
        const ScaleSettings scale = cli.settings();
        criteria.validate();
        const std::vector<double> angles = parse_list(angles_text, "--angles");
        for (double a : angles) require_range("--angles", a, 0.0, bound::open, 90.0, bound::open);
        std::vector<std::string> mixtures;
        for (const char* m : {"mono", "bi"})
            if (("," + mixtures_text + ",").find(std::string(",") + m + ",") != std::string::npos) mixtures.push_back(m);
        if (mixtures.empty())
            throw parameter_error(fmt::format("--mixtures = '{}' is outside the allowed values: mono, bi, mono,bi", mixtures_text));
        std::vector<CaseSpec> cases;
        for (const auto& mix : mixtures)
            for (double a : angles) {
                CaseSpec c = cli.base_case(scale);
                const auto cell = c.chute;
                c.chute = mix == "mono" ? ChuteParameters::monodisperse(1.0) : ChuteParameters{};
                c.chute.length = cell.length;
                c.chute.width = cell.width;
                c.chute.hold_up = cell.hold_up;
                c.chute.seed = cell.seed;
                c.chute.angle = a;
                c.name = fmt::format("{}_theta{:g}", mix, a);
                cases.push_back(c);
            }
        Record study = cli.study_record(scale);
        study.set("angles", angles_text);
        study.set("mixtures", mixtures_text);
        study.set("regime_band", criteria.band);
        study.set("regime_support_dilution", criteria.support_dilution);
        study.set("regime_roll_ratio", criteria.roll_ratio);
        study.set("regime_arrested_velocity", criteria.arrested_velocity);
        const std::string out = cli.options.output;
        if (cli.options.fresh && fs::exists(out)) fs::remove_all(out);
        write_parameters(out + "/parameters.json", "granular-regime-map", scale, command_line(argc, argv), study, cases);
        if (!cli.options.quiet) fmt::print(stderr, "{}\n{} cases into {}\n", scale.description, cases.size(), out);

        auto records = run_cases(cases, cli.options, [&](const CaseSpec& spec, const RunResult& r,
                                                         const std::string&, Record& rec) {
            const RegimeMetrics m = classify_regime(r.fields, criteria);
            rec.set("mixture", spec.name.substr(0, spec.name.find('_')));
            rec.set("tan_angle", std::tan(spec.chute.angle * std::numbers::pi / 180));
            rec.set("regime", to_string(m.regime));
            rec.set("rolls", m.rolls);
            rec.set("basal_dilution", m.basal_dilution);
            rec.set("c_base", m.c_base);
            rec.set("z_base", m.z_base);
            rec.set("c_core", m.c_core);
            rec.set("z_core", m.z_core);
            rec.set("roll_strength", m.roll_strength);
            rec.set("section_mean_vx", m.mean_vx);
            rec.set("psi_min", m.psi_min);
            rec.set("psi_max", m.psi_max);
        });
        // the regime decided with this command's thresholds (--support-dilution, --roll-ratio),
        // which are not part of a case's fingerprint: a case that finished earlier keeps its
        // measured D_b, R and <V_x> and is decided again, its result.json re-written
        for (std::size_t q = 0; q < records.size(); ++q) {
            Record& rec = records[q];
            const RegimeDecision d = decide_regime(rec.number("basal_dilution"), rec.number("roll_strength"),
                                                   rec.number("section_mean_vx"), criteria);
            if (rec.text("regime") == to_string(d.regime) && (rec.number("rolls") != 0) == d.rolls) continue;
            rec.set("regime", to_string(d.regime));
            rec.set("rolls", d.rolls);
            rec.write(case_result_path(cli.options, cases[q]));
        }
        const std::vector<std::string> keys{
            "name", "mixture", "angle", "tan_angle", "particles", "regime", "rolls", "basal_dilution", "roll_strength",
            "c_core", "z_core", "com_height", "com_height_small", "com_height_large", "mean_vx", "mass_flow",
            "mass_flow_small", "mass_flow_large", "steady_reached", "steady_time", "transient_end", "end_time",
            "wall_seconds"};
        Record results;
        results.set("scale", scale.name);
        results.set("scale_description", scale.description);
        std::vector<std::string> comments{"granular-regime-map " + std::string(version_string) + ", " + scale.description,
                                          "centre-of-mass heights and flow rates: averages over the averaging phase; "
                                          "regime criterion: include/granular/regime.hpp"};
        fmt::print("{}\n", scale.description);
        fmt::print("{:<16} {:>6} {:>10} {:>6} {:>7} {:>7} {:>7} {:>7} {:>7} {:>9} {:>8}\n", "case", "angle", "regime",
                   "D_b", "R", "z_mix", "z_S", "z_L", "<v_x>", "Q", "steady");
        for (const auto& mix : mixtures) {
            std::vector<double> a, dil;
            for (const auto& r : records) {
                if (r.text("mixture") != mix) continue;
                a.push_back(r.number("angle"));
                dil.push_back(r.number("basal_dilution"));
                fmt::print("{:<16} {:>6g} {:>10} {:>6.2f} {:>7.3f} {:>7.3f} {:>7.3f} {:>7.3f} {:>7.3f} {:>9.4g} {:>8}\n",
                           r.text("name"), r.number("angle"), r.text("regime"), r.number("basal_dilution"),
                           r.number("roll_strength"), r.number("com_height"), r.number("com_height_small"),
                           r.number("com_height_large"), r.number("mean_vx"), r.number("mass_flow"),
                           r.number("steady_reached") != 0 ? fmt::format("{:g}", r.number("steady_time")) : "no");
            }
            const double tc = critical_angle(a, dil, criteria.support_dilution);
            const std::string text = std::isnan(tc) ? "not reached in the angle range"
                                     : std::isinf(tc) ? fmt::format("below {:g} deg (first angle already supported)", a.front())
                                                      : fmt::format("{:.1f} deg", tc);
            results.set("critical_angle_" + mix, tc);
            results.set("critical_angle_" + mix + "_text", text);
            comments.push_back(fmt::format("critical angle of the supported state, {}: {}", mix, text));
            fmt::print("critical angle of the supported state ({}): {} (paper, monodisperse, W = 40: 27 deg)\n", mix, text);
        }
        write_summary(out + "/summary.csv", records, keys, comments);
        results.write(out + "/results.json");
        fmt::print("wrote {}/summary.csv, results.json, parameters.json and one folder per case\n", out);
        if (!cli.no_plot) run_plot(scripts_dir() + "/plot_regime_map.py", {out}, cli.options.quiet);
        else fmt::print("pictures: /usr/bin/python3 {}/plot_regime_map.py {}\n", scripts_dir(), out);
    } catch (const std::exception& e) {
        fmt::print(stderr, "granular-regime-map: error: {}\n", e.what());
        return 1;
    }
    return 0;
}
