// Regime classifier (dense / rolls / supported / arrested) on synthetic cross-section fields.
#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <vector>

#include <granular/coarse_graining.hpp>
#include <granular/regime.hpp>

using namespace granular;

namespace {

constexpr double W = 40, Zmax = 20;

/// Fields on the paper's 40 x 20 section (0.5 grid, cutoff 2) from c(y, z), Vx(y, z) and a
/// stream function psi(y, z) of the transverse mass flux (rho V_y = dpsi/dz, rho V_z = -dpsi/dy).
cg::CoarseGrainedFields synthetic(const std::function<double(double, double)>& c,
                                  const std::function<double(double, double)>& vx,
                                  const std::function<double(double, double)>& psi) {
    cg::CoarseGrainer<cg::YZ, cg::Lucy> cgr(cg::Domain::chute(20, W, Zmax), {.cutoff = 2, .grid_spacing = 0.5});
    cg::CoarseGrainedFields f;
    f.grid = cgr.grid();
    f.metadata = cgr.metadata();
    f.mean = cg::make_fields(f.grid.size());
    f.se = cg::make_fields(f.grid.size(), std::numeric_limits<double>::quiet_NaN());
    const std::size_t nz = f.grid.count[1];
    const double h = 1e-4, rho_star = 6 / std::numbers::pi;
    for (std::size_t i = 0; i < f.grid.size(); ++i) {
        const double y = f.grid.coordinate(0, i / nz), z = f.grid.coordinate(1, i % nz);
        const auto e = static_cast<Eigen::Index>(i);
        const double ci = c(y, z), rho = ci * rho_star;
        f.mean.c(e) = ci;
        f.mean.rho(e) = rho;
        f.mean.Vx(e) = rho > 0 ? vx(y, z) : 0;
        if (rho > 1e-9) {
            f.mean.Vy(e) = (psi(y, z + h) - psi(y, z - h)) / (2 * h) / rho;
            f.mean.Vz(e) = -(psi(y + h, z) - psi(y - h, z)) / (2 * h) / rho;
        }
    }
    return f;
}

double step_down(double z, double at, double width = 0.5) { return 0.5 * (1 - std::tanh((z - at) / width)); }
/// Floor bias of the kernel (mass lost below z = 0) on the first 2 D.
double floor_bias(double z) { return z < 2 ? 0.5 + 0.25 * z : 1.0; }
double none(double, double) { return 0.0; }
/// A pair of counter-rotating rolls of amplitude A in a layer of height h.
std::function<double(double, double)> rolls(double A, double h) {
    return [=](double y, double z) {
        return z < h ? A * std::sin(2 * std::numbers::pi * y / W) * std::sin(std::numbers::pi * z / h) : 0.0;
    };
}

} // namespace

TEST_CASE("dense unidirectional flow", "[regime]") {
    auto c = [](double, double z) { return 0.6 * floor_bias(z) * step_down(z, 6); };
    auto vx = [](double, double z) { return 1 + 0.8 * z; };
    const auto m = classify_regime(synthetic(c, vx, none));
    CHECK(m.regime == Regime::dense);
    CHECK_FALSE(m.rolls);
    CHECK(m.basal_dilution < 0.05);
    CHECK(m.z_base == Approx(2));
    CHECK(m.roll_strength < 1e-6);
    CHECK(std::string(to_string(m.regime)) == "dense");
}

TEST_CASE("flow with a pair of longitudinal rolls", "[regime]") {
    // a slightly denser region inside the flow (D_b ~ 0.08) and transverse velocities ~ 5 % of V_x
    auto c = [](double y, double z) {
        return (0.55 + 0.05 * std::exp(-((y - 20) * (y - 20) / 50 + (z - 4) * (z - 4) / 4))) * floor_bias(z) *
               step_down(z, 7);
    };
    auto vx = [](double, double z) { return 4 + z; };
    const auto f = synthetic(c, vx, rolls(1.0, 7));
    const auto m = classify_regime(f);
    CHECK(m.regime == Regime::rolls);
    CHECK(m.rolls);
    CHECK(m.roll_strength > 0.02);
    CHECK(m.basal_dilution < 0.3);
    CHECK(m.psi_max > 0);  // counter-rotating: both signs
    CHECK(m.psi_min < 0);
    // the same section with weak rolls (R < 0.02) is dense
    CHECK(classify_regime(synthetic(c, vx, rolls(0.05, 7))).regime == Regime::dense);
}

TEST_CASE("supported flow: dense core over a dilute basal layer", "[regime]") {
    auto c = [](double, double z) { return 0.12 * floor_bias(z) + 0.5 * step_down(-z, -4.5) * step_down(z, 10); };
    auto vx = [](double, double z) { return 15 + z; };
    const auto m = classify_regime(synthetic(c, vx, rolls(2.0, 14)));
    CHECK(m.regime == Regime::supported);
    CHECK(m.rolls);  // rolls coexist with the supported state
    CHECK(m.basal_dilution > 0.7);
    CHECK(m.z_core > 5);
    CHECK(m.z_core < 10);
    CHECK(m.c_core > 0.55);
    // without rolls it is still supported
    CHECK(classify_regime(synthetic(c, vx, none)).regime == Regime::supported);
    // a higher threshold of the criterion changes the verdict
    RegimeCriteria strict;
    strict.support_dilution = 0.9;
    CHECK(classify_regime(synthetic(c, vx, none), strict).regime == Regime::dense);
}

TEST_CASE("arrested bed, critical angle, validation", "[regime]") {
    auto c = [](double, double z) { return 0.6 * step_down(z, 6); };
    CHECK(classify_regime(synthetic(c, [](double, double) { return 0.0; }, none)).regime == Regime::arrested);

    const std::vector<double> angles{19, 25, 30, 35}, dil{0.0, 0.1, 0.5, 0.8};
    CHECK(critical_angle(angles, dil, 0.3) == Approx(27.5));
    CHECK(std::isnan(critical_angle(angles, std::vector<double>{0, 0, 0.1, 0.2}, 0.3)));
    CHECK(critical_angle(angles, std::vector<double>{0.4, 0.5, 0.6, 0.7}, 0.3) < 0);
    CHECK_THROWS_AS(critical_angle(angles, std::vector<double>{0.1}, 0.3), parameter_error);

    RegimeCriteria bad;
    bad.band = 0;
    CHECK_THROWS_WITH(classify_regime(synthetic(c, [](double, double) { return 1.0; }, none), bad),
                      Catch::Contains("regime band = 0"));
    cg::CoarseGrainer<cg::Z, cg::Lucy> z_only(cg::Domain::chute(20, W, Zmax), {.cutoff = 2, .grid_spacing = 0.5});
    cg::CoarseGrainedFields fz;
    fz.grid = z_only.grid();
    fz.metadata = z_only.metadata();
    fz.mean = cg::make_fields(fz.grid.size());
    CHECK_THROWS_WITH(classify_regime(fz), Catch::Contains("YZ grid"));
}
