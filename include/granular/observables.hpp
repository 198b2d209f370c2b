#pragma once
// Global observables of a chute flow (one time-series row), computed from particle data.
#include <cstddef>
#include <string>

#include <fmt/format.h>
#include <fmt/os.h>

#include "granular/particles.hpp"

namespace granular {

struct FlowObservables {
    double time = 0;
    double kinetic_translational = 0;  ///< sum 1/2 m v^2 [m* g D]
    double kinetic_rotational = 0;     ///< sum 1/2 I w^2
    double mass_flow = 0;              ///< Q = sum m v_x / L [m* sqrt(g/D)]
    double mass_flow_small = 0, mass_flow_large = 0;
    double com_height = 0;             ///< mass-weighted mean z of the mixture [D]
    double com_height_small = 0, com_height_large = 0;
    double mean_vx = 0;                ///< number mean of v_x [sqrt(gD)]
    std::size_t contacts = 0;
};

/// species 0 counts as small and species >= 1 as large; `length` = periodic length L.
inline FlowObservables measure_flow(const ParticleData& p, double length, double time = 0, std::size_t contacts = 0) {
    FlowObservables o;
    o.time = time;
    o.contacts = contacts;
    double m_all = 0, m_s = 0, m_l = 0, mz_s = 0, mz_l = 0, q_s = 0, q_l = 0, vx = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
        const double m = p.mass[i];
        const double v2 = p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i];
        const double w2 = p.wx[i] * p.wx[i] + p.wy[i] * p.wy[i] + p.wz[i] * p.wz[i];
        o.kinetic_translational += 0.5 * m * v2;
        o.kinetic_rotational += 0.5 * w2 / p.inv_inertia[i];
        vx += p.vx[i];
        m_all += m;
        if (p.species[i] == 0) { m_s += m; mz_s += m * p.z[i]; q_s += m * p.vx[i]; }
        else { m_l += m; mz_l += m * p.z[i]; q_l += m * p.vx[i]; }
    }
    o.mass_flow_small = q_s / length;
    o.mass_flow_large = q_l / length;
    o.mass_flow = (q_s + q_l) / length;
    o.com_height = m_all > 0 ? (mz_s + mz_l) / m_all : 0;
    o.com_height_small = m_s > 0 ? mz_s / m_s : 0;
    o.com_height_large = m_l > 0 ? mz_l / m_l : 0;
    o.mean_vx = p.size() ? vx / static_cast<double>(p.size()) : 0;
    return o;
}

inline const char* flow_csv_header() {
    return "time,kinetic_translational,kinetic_rotational,mass_flow,mass_flow_small,mass_flow_large,"
           "com_height,com_height_small,com_height_large,mean_vx,contacts";
}
inline std::string flow_csv_row(const FlowObservables& o) {
    return fmt::format("{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{}", o.time,
                       o.kinetic_translational, o.kinetic_rotational, o.mass_flow, o.mass_flow_small,
                       o.mass_flow_large, o.com_height, o.com_height_small, o.com_height_large, o.mean_vx, o.contacts);
}

} // namespace granular
