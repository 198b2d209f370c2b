#pragma once
// What a contact law is given for one contact, and what it returns.
#include "granular/vec3.hpp"

namespace granular {

/// Geometry and kinematics of one contact, as seen from body i (j may be a wall).
struct ContactKinematics {
    Vec3 normal;                 ///< unit normal from j towards i
    double overlap;              ///< delta = r_i + r_j - |x_i - x_j| > 0   [D]
    Vec3 contact_velocity;       ///< velocity of i's contact point relative to j's,
                                 ///< v_i - v_j - (a_i w_i + a_j w_j) x n   [sqrt(gD)]
    double sqrt_effective_mass;  ///< sqrt(m_i m_j / (m_i + m_j)); sqrt(m_i) for a wall
};

/// Force on body i (the force on j is its opposite) and its tangential part, from which the
/// caller forms the torques  tau_i = -a_i n x F_t,  tau_j = -a_j n x F_t.
struct ContactForce {
    Vec3 force;
    Vec3 tangential;
};

} // namespace granular
