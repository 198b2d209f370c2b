#pragma once
// Test fixture shared by several test files: a monodisperse bed that settles quickly on a
// 10 deg incline (touching lattice, no initial velocity, grain restitution 0.5), so that many
// contacts with active tangential springs exist after ~1 time unit.
#include <granular/chute.hpp>

namespace granular::testing {

inline ChuteParameters settling_bed(double length, double width, double hold_up) {
    ChuteParameters c = ChuteParameters::monodisperse();
    c.length = length;
    c.width = width;
    c.hold_up = hold_up;
    c.angle = 10;
    c.initial_velocity = 0;
    c.drop_height = 0;
    c.lattice_gap = 0;
    c.lattice_jitter = 0;
    return c;
}

inline MaterialTable settling_materials() {
    auto gg = paper_grain_grain();
    gg.normal_restitution = 0.5;
    return MaterialTable(2, gg, paper_grain_wall());
}

/// dt allowed for e_n = 0.5 (t_c / 50 = 9.0e-5 for D = 1 grains)
constexpr double settling_dt = 8e-5;

} // namespace granular::testing
