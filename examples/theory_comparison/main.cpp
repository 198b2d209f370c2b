// granular-theory-comparison: the paper's figure 7. A 50:50 mixture with r_L/r_S = 1.35
// (0.85/1.15 D) in the supported regime (35 deg): run to steady state (or the user maximum),
// time-average the coarse-grained fields, then predict the segregation index X from the
// measured temperature field with the kinetic theory ((5.23), w0 by conservation of the large
// grains over the region c > threshold, include/granular/kinetic_theory.hpp) and compare it
// with the measured X (rms, bias, correlation, the two spots' maxima). Output folder:
//   parameters.json, summary.csv, theta<angle>_phi0.50/{timeseries.csv, steady_state.csv,
//   fields.csv, fields.vti, final_state.txt, segregation_prediction.csv, result.json},
//   fig7_segregation.png (measured | predicted X), fields.png (c, V_x, c_L/c, T maps)
// Interrupted? Run the same command again: it resumes. Run it again on a finished output
// folder with other theory settings (--threshold, --temperature-factor, --c-uniform,
// --coefficients) and only the prediction is redone, from the saved fields.
#include <cmath>
#include <limits>
#include <numbers>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <granular/kinetic_theory.hpp>
#include <granular/study.hpp>

#include "../common/study_cli.hpp"

using namespace granular;
using namespace granular::study;
namespace kt = granular::kinetic_theory;

int main(int argc, char** argv) {
    CLI::App app{"granular-theory-comparison: measured vs kinetic-theory segregation index X (paper fig 7)"};
    StudyCli cli;
    cli.add(app, "out/theory_comparison");
    double angle = 35, d_small = 0.85, d_large = 1.15, threshold = 0.5, temperature_factor = 1.0, c_uniform = 0.59;
    std::string coefficients = "paper";
    app.add_option("--angle", angle, "inclination [deg] (supported regime)")->capture_default_str();
    app.add_option("--d-small", d_small, "mean diameter of the small grains [D]")->capture_default_str();
    app.add_option("--d-large", d_large, "mean diameter of the large grains [D]")->capture_default_str();
    app.add_option("--threshold", threshold, "theory region: c > threshold (lowered to 0.9 max c if empty)")
        ->capture_default_str();
    app.add_option("--temperature-factor", temperature_factor, "multiply T before use (see docs/kinetic_theory.md)")
        ->capture_default_str();
    app.add_option("--c-uniform", c_uniform, "uniform core concentration of section 5")->capture_default_str();
    app.add_option("--coefficients", coefficients, "paper (as printed) or exact")
        ->check(CLI::IsMember({"paper", "exact"}))
        ->capture_default_str();
    CLI11_PARSE(app, argc, argv);
    try {
        const ScaleSettings scale = cli.settings();
        require_range("--angle", angle, 0.0, bound::open, 90.0, bound::open);
        require_range("--threshold", threshold, 0.0, bound::closed, 1.0, bound::open);
        require_positive("--temperature-factor", temperature_factor);
        CaseSpec c = cli.base_case(scale);
        c.chute.angle = angle;
        c.chute.small_fraction = 0.5;
        c.chute.diameter_small = d_small;
        c.chute.diameter_large = d_large;
        c.name = fmt::format("theta{:g}_phi0.50", angle);
        Record study = cli.study_record(scale);
        study.set("threshold", threshold);
        study.set("temperature_factor", temperature_factor);
        study.set("c_uniform", c_uniform);
        study.set("coefficients", coefficients);
        const std::string out = cli.options.output;
        if (cli.options.fresh && fs::exists(out)) fs::remove_all(out);
        write_parameters(out + "/parameters.json", "granular-theory-comparison", scale, command_line(argc, argv), study, {c});
        if (!cli.options.quiet) fmt::print(stderr, "{}\none case into {}\n", scale.description, out);

        // the prediction from the case's time-averaged fields, with this command's theory
        // settings (threshold, temperature factor, c_uniform, coefficients); they are not part
        // of the case's fingerprint, so a case that finished earlier is analysed again and its
        // result.json re-written: a changed setting is never reported with an earlier prediction
        auto analyse = [&](const CaseSpec& spec, const std::string& folder, Record& rec) {
            const kt::FieldsTable table = kt::read_fields_csv(folder + "/fields.csv");
            const kt::Field T = table.field("T") * temperature_factor;
            const kt::Field& cf = table.field("c");
            const kt::Field& n = table.field("n");
            const kt::Field& X = table.field("X");
            kt::SegregationModel model;
            model.r_S = 0.5 * spec.chute.diameter_small;
            model.r_L = 0.5 * spec.chute.diameter_large;
            model.m_S = 8 * model.r_S * model.r_S * model.r_S;  // m* units, rho = rho*
            model.m_L = 8 * model.r_L * model.r_L * model.r_L;
            model.cos_theta = std::cos(spec.chute.angle * std::numbers::pi / 180);
            model.c_uniform = c_uniform;
            model.coefficients = coefficients == "exact" ? kt::Coefficients::exact : kt::Coefficients::paper;
            double used = threshold;
            // the largest concentration over the cells that have one (a loop rather than
            // maxCoeff: Eigen's AVX-512 max packets draw GCC 12's false -Wmaybe-uninitialized,
            // and maxCoeff leaves NaN cells undefined)
            double cmax = -std::numeric_limits<double>::infinity();
            for (const double value : std::span(cf.data(), static_cast<std::size_t>(cf.size())))
                if (value > cmax) cmax = value;
            if (!std::isfinite(cmax))
                throw std::runtime_error(folder + "/fields.csv: no cell has a finite concentration c");
            if (!(cmax > threshold)) {
                used = 0.9 * cmax;
                fmt::print(stderr, "note: no cell has c > {:g} (max c = {:.3f}); the theory region is c > {:.3f}\n",
                           threshold, cmax, used);
            }
            model.threshold = used;
            const kt::Field w = kt::dimensionless_temperature(T, model.m_S + model.m_L);
            const auto pred = kt::predict_segregation(table.grid, w, cf, n, X, model);
            const auto met = kt::compare_segregation(table.grid, X, pred.X, pred.region);
            std::string csv = fmt::format(
                "# granular-theory-comparison: predicted segregation index, paper section 5, eq. (5.23)\n"
                "# input = {}/fields.csv; {}\n# r_S = {:g} D, r_L = {:g} D, delta_r = {:.6g}, c_uniform = {:g}, "
                "coefficients = {}, exponent a = {:.6g}\n# threshold = {:g}, region_cells = {}, temperature_factor = "
                "{:g}\n# w0 = {:.6g} (solved by conservation of large grains)\n# rms = {:.4g}, bias = {:.4g}, "
                "correlation = {:.4g}, cells = {}\ny,z,X_measured,X_predicted,w,in_region,c\n",
                folder, scale.description, model.r_S, model.r_L, model.r_L / model.r_S - 1, c_uniform, coefficients,
                pred.exponent, used, pred.region_cells, temperature_factor, pred.w0, met.rms, met.bias,
                met.correlation, met.cells);
            for (std::size_t i = 0; i < table.grid.ny(); ++i)
                for (std::size_t k = 0; k < table.grid.nz(); ++k) {
                    const auto I = static_cast<Eigen::Index>(i), K = static_cast<Eigen::Index>(k);
                    csv += fmt::format("{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{},{:.9g}\n", table.grid.y[i],
                                       table.grid.z[k], X(I, K), pred.X(I, K), w(I, K), pred.region(I, K) ? 1 : 0,
                                       cf(I, K));
                }
            write_file_atomically(folder + "/segregation_prediction.csv", csv);
            rec.set("threshold_used", used);
            rec.set("region_cells", pred.region_cells);
            rec.set("w0", pred.w0);
            rec.set("exponent", pred.exponent);
            rec.set("conservation_residual", pred.residual);
            rec.set("rms", met.rms);
            rec.set("bias", met.bias);
            rec.set("correlation", met.correlation);
            rec.set("max_X_measured", met.max_measured.value);
            rec.set("max_X_predicted", met.max_predicted.value);
            rec.set("spot_left_measured_y", met.max_measured_left.y);
            rec.set("spot_left_measured_z", met.max_measured_left.z);
            rec.set("spot_right_measured_y", met.max_measured_right.y);
            rec.set("spot_right_measured_z", met.max_measured_right.z);
            rec.set("spot_left_predicted_y", met.max_predicted_left.y);
            rec.set("spot_left_predicted_z", met.max_predicted_left.z);
            rec.set("spot_right_predicted_y", met.max_predicted_right.y);
            rec.set("spot_right_predicted_z", met.max_predicted_right.z);
        };
        std::vector<Record> records = run_cases({c}, cli.options);
        const std::string folder = case_folder(cli.options, c);
        analyse(c, folder, records.front());
        records.front().write(case_result_path(cli.options, c));
        const Record& r = records.front();
        write_summary(out + "/summary.csv", records,
                      {"name", "angle", "particles", "threshold_used", "region_cells", "w0", "exponent", "rms", "bias",
                       "correlation", "max_X_measured", "max_X_predicted", "com_height_small", "com_height_large",
                       "mass_flow", "steady_reached", "steady_time", "end_time", "wall_seconds"},
                      {"granular-theory-comparison " + std::string(version_string) + ", " + scale.description});
        fmt::print("{}\n", scale.description);
        fmt::print("case {}: {} grains, steady {}, averaged to t = {:g}\n", r.text("name"), r.number("particles"),
                   r.number("steady_reached") != 0 ? fmt::format("at t = {:g}", r.number("steady_time")) : "not reached",
                   r.number("end_time"));
        fmt::print("theory region c > {:.3g}: {} cells; w0 = {:.4g}, exponent a = {:.4g}\n", r.number("threshold_used"),
                   r.number("region_cells"), r.number("w0"), r.number("exponent"));
        fmt::print("X predicted vs measured: rms = {:.4f}, bias = {:.4f}, correlation = {:.3f}; max X measured {:.3f}, "
                   "predicted {:.3f}\n", r.number("rms"), r.number("bias"), r.number("correlation"),
                   r.number("max_X_measured"), r.number("max_X_predicted"));
        fmt::print("spots (y, z): measured ({:.1f}, {:.1f}) and ({:.1f}, {:.1f}); predicted ({:.1f}, {:.1f}) and ({:.1f}, {:.1f})\n",
                   r.number("spot_left_measured_y"), r.number("spot_left_measured_z"), r.number("spot_right_measured_y"),
                   r.number("spot_right_measured_z"), r.number("spot_left_predicted_y"), r.number("spot_left_predicted_z"),
                   r.number("spot_right_predicted_y"), r.number("spot_right_predicted_z"));
        fmt::print("wrote {}/summary.csv, parameters.json, {}/\n", out, c.name);
        if (!cli.no_plot) {
            run_plot(scripts_dir() + "/plot_segregation.py",
                     {folder + "/segregation_prediction.csv", "-o", out + "/fig7_segregation.png"}, cli.options.quiet);
            run_plot(scripts_dir() + "/plot_fields.py",
                     {folder + "/fields.csv", "-o", out + "/fields.png", "--profile-y", fmt::format("{:g}", c.chute.width / 4)},
                     cli.options.quiet);
        } else {
            fmt::print("pictures: /usr/bin/python3 {0}/plot_segregation.py {1}/segregation_prediction.csv -o "
                       "{2}/fig7_segregation.png\n", scripts_dir(), folder, out);
        }
    } catch (const std::exception& e) {
        fmt::print(stderr, "granular-theory-comparison: error: {}\n", e.what());
        return 1;
    }
    return 0;
}
