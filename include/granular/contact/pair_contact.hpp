#pragma once
// One particle-particle contact from structure-of-arrays particle data: the geometry (the
// separation wrapped on periodic axes, the unit normal n from j to i, the overlap), the
// velocity of i's contact point relative to j's, v_i - v_j - (r_i w_i + r_j w_j) x n, the
// effective mass, and the contact law of the pair's materials. The simulator's pair loop calls
// it for every touching pair (the scalar path; contact/linear_spring_dashpot_x8.hpp does the
// same for eight pairs at once, with the same bits).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "granular/contact/contact_law.hpp"
#include "granular/contact/kinematics.hpp"
#include "granular/domain.hpp"
#include "granular/vec3.hpp"

namespace granular {

/// Everything the per-pair kernel reads: the pair list, the particle arrays, the parameter
/// table [s_i * species_count + s_j] of the contact law, the periods (0 on open axes), the
/// spring's time step and the allowed overlap fraction. Gathered once per force evaluation.
template <class Parameters>
struct PairView {
    const std::uint32_t *first, *second;
    const double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *radius, *mass;
    const int* species;
    const Parameters* params;
    int species_count;
    std::array<double, 3> period, half_period;
    double dt;                    ///< the springs advance by v_t dt (0 at a setup evaluation)
    double max_overlap_fraction;  ///< delta / min(r_i, r_j) allowed
};

/// The contact of particles i and j (touching; bit a of Periodic: axis a is periodic). Gives
/// the force on i and n x F_t (the torque on either body is -r n x F_t), advances the
/// contact's spring, and keeps the largest overlap beyond the allowed fraction,
/// overlap_excess = max(overlap_excess, delta - f min(r_i, r_j)).
template <unsigned Periodic, ContactModel Contact>
[[gnu::always_inline]] inline void pair_contact(const PairView<typename Contact::parameters>& v, std::size_t i,
                                                std::size_t j, Vec3& spring, Vec3& force, Vec3& n_cross_ft,
                                                double& overlap_excess) noexcept {
    const double dx = wrapped_difference<(Periodic & 1u) != 0>(v.x[i] - v.x[j], v.period[0], v.half_period[0]);
    const double dy = wrapped_difference<(Periodic & 2u) != 0>(v.y[i] - v.y[j], v.period[1], v.half_period[1]);
    const double dz = wrapped_difference<(Periodic & 4u) != 0>(v.z[i] - v.z[j], v.period[2], v.half_period[2]);
    const double r2 = dx * dx + dy * dy + dz * dz;
    const double ri = v.radius[i], rj = v.radius[j], rsum = ri + rj;
    const double d = std::sqrt(r2);
    const double inv_d = 1.0 / d;
    const Vec3 n{dx * inv_d, dy * inv_d, dz * inv_d};
    const Vec3 wsum{ri * v.wx[i] + rj * v.wx[j], ri * v.wy[i] + rj * v.wy[j], ri * v.wz[i] + rj * v.wz[j]};
    const Vec3 vrel = Vec3{v.vx[i] - v.vx[j], v.vy[i] - v.vy[j], v.vz[i] - v.vz[j]} - cross(wsum, n);
    const double mi = v.mass[i], mj = v.mass[j];
    const ContactKinematics kin{n, rsum - d, vrel, std::sqrt(mi * mj / (mi + mj))};
    overlap_excess = std::max(overlap_excess, kin.overlap - v.max_overlap_fraction * std::min(ri, rj));
    const ContactForce f = Contact::evaluate(v.params[v.species[i] * v.species_count + v.species[j]], kin, spring, v.dt);
    force = f.force;
    n_cross_ft = cross(n, f.tangential);
}

} // namespace granular
