// segregation_theory -- predicted vs measured segregation index on the chute cross-section
// (paper section 5, figure 7).
//
// Reads a coarse-grained fields CSV (columns y, z, n, c, T, X by name; T in m* g D, lengths
// in D), predicts X from the temperature field with (5.23) (or (5.21) integrated along z
// for different materials), chooses w0 by conservation of the large grains over the
// region c > threshold unless --w0 is given, and writes DIR/segregation_prediction.csv
// (y,z,X_measured,X_predicted,w,... with a '#' header holding w0 and the metrics). Then it
// calls scripts/plot_segregation.py to draw DIR/segregation.png (measured and predicted X
// side by side), unless --no-plot.
//
//   segregation_theory --input fields.csv --output out/ [--r-small 0.425 --r-large 0.575]
//   segregation_theory --write-synthetic synthetic_fields.csv   # demo input
#include <granular/kinetic_theory.hpp>

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <numbers>
#include <optional>
#include <sstream>
#include <string>

#ifndef GRANULAR_KT_PLOT_SCRIPT
#define GRANULAR_KT_PLOT_SCRIPT "scripts/plot_segregation.py"
#endif

namespace kt = granular::kinetic_theory;
namespace fs = std::filesystem;

namespace {

/// Demo input: 40 D x 20 D section on a 0.5 D grid, dense core with two cool spots at
/// y = 13 and 27, z = 9, empty above z = 17; X from (5.23) with w0 = 1.1, a = 10.2 G dr.
void write_synthetic(const std::string& path, double r_S, double r_L) {
  if (fs::path(path).has_parent_path()) fs::create_directories(fs::path(path).parent_path());
  std::ofstream o(path);
  if (!o) throw std::runtime_error(path + ": cannot open for writing");
  const double m_S = 8 * r_S * r_S * r_S, m_L = 8 * r_L * r_L * r_L, m = m_S + m_L;
  const double r = 0.5 * (r_S + r_L), dr = r_L / r_S - 1, a = 10.2 * 6.49 * dr, w0 = 1.1;
  o << "# synthetic fields CSV written by segregation_theory --write-synthetic\n"
    << "# units: lengths D, T m* g D; X from (5.23) with w0 = 1.1, a = 10.2*6.49*delta_r\n"
    << "y,z,n,n_S,n_L,c,c_S,c_L,rho,Vx,Vy,Vz,T,T_S,T_L,cL_over_c,X\n";
  o.precision(12);
  for (int i = 0; i <= 80; ++i)
    for (int k = 0; k <= 40; ++k) {
      const double y = 0.5 * i, z = 0.5 * k;
      if (z > 17.0) {
        o << y << ',' << z << ",0,0,0,0,0,0,0,0,0,0,0,0,0,nan,nan\n";
        continue;
      }
      const double w = 1.3 - 0.35 * (std::exp(-((y - 13) * (y - 13) / 20 + (z - 9) * (z - 9) / 8)) +
                                     std::exp(-((y - 27) * (y - 27) / 20 + (z - 9) * (z - 9) / 8)));
      const double c = 0.3 + 0.32 * std::exp(-((y - 20) * (y - 20) / 200 + (z - 9) * (z - 9) / 20));
      const double n = 3 * c / (4 * std::numbers::pi * r * r * r);
      const double X = 0.5 * (std::pow(w0, a) - std::pow(w, a)) / (std::pow(w0, a) + std::pow(w, a));
      const double nL = n * (0.5 + X), nS = n * (0.5 - X);
      const double cS = nS * 4 * std::numbers::pi * r_S * r_S * r_S / 3, cL = nL * 4 * std::numbers::pi * r_L * r_L * r_L / 3;
      const double T = 0.5 * m * w * w;
      o << y << ',' << z << ',' << n << ',' << nS << ',' << nL << ',' << c << ',' << cS << ',' << cL << ','
        << nS * m_S + nL * m_L << ",10,0,0," << T << ',' << T << ',' << T << ',' << cL / (cS + cL) << ',' << X << '\n';
    }
  std::cout << "wrote " << path << " (81 x 41 grid, w0 = 1.1)\n";
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return q + "'";
}

std::string fmt_extremum(const kt::Extremum& e) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(4) << e.value << " at (y, z) = (" << std::setprecision(2) << e.y << ", " << e.z << ")";
  return s.str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Predicted vs measured segregation index X on the chute cross-section (paper section 5, fig. 7)"};
  std::string input, output, synthetic;
  double r_S = 0.425, r_L = 0.575, density = 1.0, theta_deg = 35.0, c_M = kt::default_c_M, c_uniform = 0.59;
  double threshold = 0.5, temperature_factor = 1.0;
  std::optional<double> density_L, g_cos_theta, w0, z_ref;
  std::string coefficients = "paper", python = "/usr/bin/python3", plot_script = GRANULAR_KT_PLOT_SCRIPT;
  bool no_plot = false;

  auto* in_opt = app.add_option("--input,-i", input, "coarse-grained fields CSV (columns y,z,n,c,T,X)");
  auto* out_opt = app.add_option("--output,-o", output, "output folder");
  auto* syn_opt = app.add_option("--write-synthetic", synthetic, "write a synthetic fields CSV to this file and exit");
  in_opt->excludes(syn_opt);
  out_opt->excludes(syn_opt);
  app.add_option("--r-small", r_S, "radius of the small spheres r_S in D")->capture_default_str();
  app.add_option("--r-large", r_L, "radius of the large spheres r_L in D")->capture_default_str();
  app.add_option("--density", density, "material density of the spheres in units of rho* = 6 m*/(pi D^3)")
      ->capture_default_str();
  app.add_option("--density-large", density_L,
                 "material density of the large spheres if it differs (different materials: (5.21) "
                 "integrated along z)");
  auto* th = app.add_option("--theta", theta_deg, "inclination in degrees")->capture_default_str();
  auto* gc = app.add_option("--g-cos-theta", g_cos_theta, "g cos(theta) in units of g (instead of --theta)");
  th->excludes(gc);
  app.add_option("--c-M", c_M, "critical volume fraction c_M of G (default from G(0.59) = 6.49)")->capture_default_str();
  app.add_option("--c-uniform", c_uniform, "uniform core concentration of section 5")->capture_default_str();
  app.add_option("--threshold", threshold, "region of the theory: c > threshold")->capture_default_str();
  app.add_option("--w0", w0, "w0 of (5.23); default: chosen by conservation of the large grains");
  app.add_option("--z-ref", z_ref, "reference height of the z integration (different materials)");
  app.add_option("--coefficients", coefficients, "paper (5.1, 6.2, 4.2 as printed) or exact (from lambda)")
      ->check(CLI::IsMember({"paper", "exact"}))
      ->capture_default_str();
  app.add_option("--temperature-factor", temperature_factor,
                 "multiply the T column by this before use (2/3 converts T = m<C^2>/2 to the kinetic "
                 "theory's m<C^2>/3)")
      ->capture_default_str();
  app.add_flag("--no-plot", no_plot, "do not call the plotting script");
  app.add_option("--python", python, "python interpreter for the plot")->capture_default_str();
  app.add_option("--plot-script", plot_script, "plot_segregation.py")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  try {
    if (!synthetic.empty()) {
      write_synthetic(synthetic, r_S, r_L);
      return 0;
    }
    if (input.empty() || output.empty()) throw std::invalid_argument("--input and --output are required");

    kt::detail::require_positive("segregation_theory", "--density", density);
    kt::detail::require_positive("segregation_theory", "--temperature-factor", temperature_factor);
    kt::SegregationModel model;
    model.r_S = r_S;
    model.r_L = r_L;
    kt::detail::require_positive("segregation_theory", "--r-small", r_S);
    kt::detail::require_positive("segregation_theory", "--r-large", r_L);
    if (density_L) kt::detail::require_positive("segregation_theory", "--density-large", *density_L);
    model.m_S = 8 * r_S * r_S * r_S * density;  // in m*: (4/3) pi r^3 rho, rho* = 6 m*/(pi D^3)
    model.m_L = 8 * r_L * r_L * r_L * density_L.value_or(density);
    model.same_material = !density_L || *density_L == density;
    double theta = theta_deg * std::numbers::pi / 180.0;
    if (g_cos_theta) {
      kt::detail::require_open("segregation_theory", "--g-cos-theta", *g_cos_theta, 0.0, 1.0 + 1e-15);
      theta = std::acos(std::min(1.0, *g_cos_theta));
    } else {
      kt::detail::require_open("segregation_theory", "--theta", theta_deg, -90.0, 90.0);
    }
    model.cos_theta = std::cos(theta);
    model.c_M = c_M;
    model.c_uniform = c_uniform;
    model.threshold = threshold;
    model.coefficients = coefficients == "exact" ? kt::Coefficients::exact : kt::Coefficients::paper;
    model.z_ref = z_ref;

    const kt::FieldsTable table = kt::read_fields_csv(input);
    const kt::Field T = table.field("T") * temperature_factor;
    const kt::Field& c = table.field("c");
    const kt::Field& n = table.field("n");
    const kt::Field& X = table.field("X");
    const double m = model.m_S + model.m_L;
    const kt::Field w = kt::dimensionless_temperature(T, m);

    const auto pred = kt::predict_segregation(table.grid, w, c, n, X, model, w0);
    const auto metrics = kt::compare_segregation(table.grid, X, pred.X, pred.region);
    const auto v = kt::diffusion_velocity(table.grid, T, c, X, model, theta);

    fs::create_directories(output);
    const std::string csv = (fs::path(output) / "segregation_prediction.csv").string();
    std::ofstream o(csv);
    if (!o) throw std::runtime_error(csv + ": cannot open for writing");
    o << std::setprecision(10);
    o << "# segregation_theory: predicted segregation index, paper section 5, eq. "
      << (model.same_material ? "(5.23)" : "(5.21) integrated along z") << "\n"
      << "# input = " << input << "\n"
      << "# r_S = " << r_S << " D, r_L = " << r_L << " D, delta_r = " << r_L / r_S - 1
      << ", m_S = " << model.m_S << " m*, m_L = " << model.m_L << " m*, same_material = " << model.same_material << "\n"
      << "# c_uniform = " << c_uniform << ", c_M = " << c_M << ", G = " << kt::radial_distribution(c_uniform, c_M)
      << ", coefficients = " << coefficients << ", bG = " << pred.bG << ", exponent a = " << pred.exponent
      << ", beta = " << pred.beta << ", cos_theta = " << model.cos_theta << "\n"
      << "# threshold = " << threshold << ", region_cells = " << pred.region_cells
      << ", temperature_factor = " << temperature_factor << "\n"
      << "# w0 = " << pred.w0 << " (" << (pred.w0_solved ? "solved by conservation of large grains" : "given") << ")\n"
      << "# conservation residual (N_L_pred - N_L_meas)/N_L_meas = " << pred.residual << "\n"
      << "# rms = " << metrics.rms << ", bias = " << metrics.bias << ", correlation = " << metrics.correlation
      << ", cells = " << metrics.cells << "\n"
      << "# max X measured = " << fmt_extremum(metrics.max_measured) << "; predicted = " << fmt_extremum(metrics.max_predicted) << "\n"
      << "# min X measured = " << fmt_extremum(metrics.min_measured) << "; predicted = " << fmt_extremum(metrics.min_predicted) << "\n"
      << "# spot maxima measured: left " << fmt_extremum(metrics.max_measured_left) << ", right "
      << fmt_extremum(metrics.max_measured_right) << "\n"
      << "# spot maxima predicted: left " << fmt_extremum(metrics.max_predicted_left) << ", right "
      << fmt_extremum(metrics.max_predicted_right) << "\n"
      << "# columns: X_* dimensionless, w = sqrt(2T/(m g D)), in_region = c > threshold, "
         "vy_LS, vz_LS = v_L - v_S from (5.20) with the measured X, in sqrt(g D)\n"
      << "y,z,X_measured,X_predicted,w,in_region,c,vy_LS,vz_LS\n";
    for (std::size_t i = 0; i < table.grid.ny(); ++i)
      for (std::size_t k = 0; k < table.grid.nz(); ++k) {
        const auto I = static_cast<Eigen::Index>(i), K = static_cast<Eigen::Index>(k);
        o << table.grid.y[i] << ',' << table.grid.z[k] << ',' << X(I, K) << ',' << pred.X(I, K) << ',' << w(I, K)
          << ',' << (pred.region(I, K) ? 1 : 0) << ',' << c(I, K) << ',' << v.vy(I, K) << ',' << v.vz(I, K) << '\n';
      }
    o.close();

    std::cout << std::fixed << std::setprecision(8);
    std::cout << "read " << input << ": " << table.grid.ny() << " x " << table.grid.nz() << " grid\n"
              << "model: " << (model.same_material ? "same material, (5.23)" : "different materials, (5.21) along z")
              << ", coefficients " << coefficients << ", G(" << c_uniform << ") = " << kt::radial_distribution(c_uniform, c_M)
              << ", exponent a = " << pred.exponent << "\n"
              << "region c > " << threshold << ": " << pred.region_cells << " cells\n"
              << "w0 = " << pred.w0 << (pred.w0_solved ? " (conservation of large grains)" : " (given)") << "\n"
              << std::scientific << std::setprecision(3)
              << "conservation residual = " << pred.residual << "\n"
              << "rms(X_pred - X_meas) = " << metrics.rms << std::fixed << std::setprecision(6)
              << ", correlation = " << metrics.correlation << "\n"
              << "max X measured " << fmt_extremum(metrics.max_measured) << ", predicted " << fmt_extremum(metrics.max_predicted) << "\n"
              << "spots measured: left " << fmt_extremum(metrics.max_measured_left) << ", right " << fmt_extremum(metrics.max_measured_right) << "\n"
              << "spots predicted: left " << fmt_extremum(metrics.max_predicted_left) << ", right " << fmt_extremum(metrics.max_predicted_right) << "\n"
              << "wrote " << csv << "\n";

    const std::string png = (fs::path(output) / "segregation.png").string();
    const std::string cmd = shell_quote(python) + " " + shell_quote(plot_script) + " " + shell_quote(csv) + " -o " + shell_quote(png);
    if (no_plot) {
      std::cout << "plot with: " << cmd << "\n";
    } else if (!fs::exists(plot_script) || !fs::exists(python)) {
      std::cout << "plot skipped (" << (fs::exists(python) ? plot_script : python) << " not found); run: " << cmd << "\n";
    } else if (std::cout.flush(); std::system(cmd.c_str()) != 0) {
      std::cerr << "segregation_theory: warning: the plot command failed: " << cmd << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "segregation_theory: error: " << e.what() << "\n";
    return 1;
  }
}
