#pragma once
// Particle data, structure of arrays. All particles are solid spheres.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <span>
#include <vector>

#include "granular/error.hpp"
#include "granular/vec3.hpp"

namespace granular {

/// Moment of inertia of a solid sphere, I = (2/5) m r^2.
constexpr double sphere_inertia(double mass, double radius) noexcept { return 0.4 * mass * radius * radius; }
/// Mass of a sphere of radius r and density rho: (4/3) pi r^3 rho.
constexpr double sphere_mass(double radius, double density) noexcept {
    return 4.0 / 3.0 * std::numbers::pi * radius * radius * radius * density;
}

/// Raw pointers to the per-particle columns, for the per-grain functions of the policies that
/// the simulator inlines into one loop over a block of particles (under `omp simd`, which
/// asserts that iterations are independent). Valid until the columns are reallocated.
struct ParticleColumns {
    double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *fx, *fy, *fz, *tx, *ty, *tz;
    const double *radius, *mass, *inv_mass, *inv_inertia;
};

struct ParticleData {
    // kinematics
    std::vector<double> x, y, z;      ///< position [D]
    std::vector<double> vx, vy, vz;   ///< velocity [sqrt(g D)]
    std::vector<double> wx, wy, wz;   ///< angular velocity [sqrt(g / D)]
    // accumulated interactions of the current step
    std::vector<double> fx, fy, fz;   ///< force [m* g]
    std::vector<double> tx, ty, tz;   ///< torque [m* g D]
    // properties
    std::vector<double> radius;       ///< [D]
    std::vector<double> mass;         ///< [m*]
    std::vector<double> inv_mass;     ///< 1 / mass
    std::vector<double> inv_inertia;  ///< 1 / ((2/5) m r^2)
    std::vector<int> species;         ///< index into the material tables (0 = small, 1 = large in the chute)
    std::vector<std::int64_t> id;     ///< global id, stable under reordering

    [[nodiscard]] std::size_t size() const noexcept { return x.size(); }
    [[nodiscard]] bool empty() const noexcept { return x.empty(); }

    /// Append one sphere. Validates radius, mass, species and that position and velocities are finite.
    void add(std::int64_t gid, double r, double m, Vec3 pos, Vec3 vel = {}, Vec3 omega = {}, int sp = 0) {
        require_positive("radius", r);
        require_positive("mass", m);
        if (sp < 0) require_non_negative("species", sp);
        require_finite("x", pos.x); require_finite("y", pos.y); require_finite("z", pos.z);
        require_finite("vx", vel.x); require_finite("vy", vel.y); require_finite("vz", vel.z);
        require_finite("wx", omega.x); require_finite("wy", omega.y); require_finite("wz", omega.z);
        id.push_back(gid);
        radius.push_back(r);
        mass.push_back(m);
        inv_mass.push_back(1.0 / m);
        inv_inertia.push_back(1.0 / sphere_inertia(m, r));
        species.push_back(sp);
        x.push_back(pos.x); y.push_back(pos.y); z.push_back(pos.z);
        vx.push_back(vel.x); vy.push_back(vel.y); vz.push_back(vel.z);
        wx.push_back(omega.x); wy.push_back(omega.y); wz.push_back(omega.z);
        fx.push_back(0); fy.push_back(0); fz.push_back(0);
        tx.push_back(0); ty.push_back(0); tz.push_back(0);
    }

    [[nodiscard]] ParticleColumns columns() noexcept {
        return {x.data(),  y.data(),  z.data(),  vx.data(),     vy.data(),   vz.data(),       wx.data(),
                wy.data(), wz.data(), fx.data(), fy.data(),     fz.data(),   tx.data(),       ty.data(),
                tz.data(), radius.data(), mass.data(), inv_mass.data(), inv_inertia.data()};
    }

    [[nodiscard]] Vec3 position(std::size_t i) const noexcept { return {x[i], y[i], z[i]}; }
    [[nodiscard]] Vec3 velocity(std::size_t i) const noexcept { return {vx[i], vy[i], vz[i]}; }
    [[nodiscard]] Vec3 angular_velocity(std::size_t i) const noexcept { return {wx[i], wy[i], wz[i]}; }
    [[nodiscard]] Vec3 force(std::size_t i) const noexcept { return {fx[i], fy[i], fz[i]}; }
    [[nodiscard]] Vec3 torque(std::size_t i) const noexcept { return {tx[i], ty[i], tz[i]}; }

    [[nodiscard]] double max_radius() const noexcept {
        return radius.empty() ? 0.0 : *std::max_element(radius.begin(), radius.end());
    }
    [[nodiscard]] int species_count() const noexcept {
        return species.empty() ? 0 : *std::max_element(species.begin(), species.end()) + 1;
    }
    [[nodiscard]] double total_mass() const noexcept {
        double s = 0;
        for (double m : mass) s += m;
        return s;
    }

    /// Bytes held by the arrays (capacity).
    [[nodiscard]] std::size_t memory_bytes() const noexcept {
        std::size_t b = 0;
        for (const auto* v : {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz, &radius, &mass,
                              &inv_mass, &inv_inertia})
            b += v->capacity() * sizeof(double);
        return b + species.capacity() * sizeof(int) + id.capacity() * sizeof(std::int64_t);
    }

    void clear_forces() noexcept {
        std::fill(fx.begin(), fx.end(), 0.0); std::fill(fy.begin(), fy.end(), 0.0);
        std::fill(fz.begin(), fz.end(), 0.0); std::fill(tx.begin(), tx.end(), 0.0);
        std::fill(ty.begin(), ty.end(), 0.0); std::fill(tz.begin(), tz.end(), 0.0);
    }

    /// Reorder all per-particle arrays: new index k holds old particle order[k].
    void permute(std::span<const std::size_t> order) {
        auto apply = [&](auto& v) {
            auto tmp = v;
            for (std::size_t k = 0; k < order.size(); ++k) tmp[k] = v[order[k]];
            v.swap(tmp);
        };
        apply(x); apply(y); apply(z); apply(vx); apply(vy); apply(vz); apply(wx); apply(wy); apply(wz);
        apply(fx); apply(fy); apply(fz); apply(tx); apply(ty); apply(tz);
        apply(radius); apply(mass); apply(inv_mass); apply(inv_inertia); apply(species); apply(id);
    }
};

} // namespace granular
