#pragma once
// The paper's chute set-up (section 2): L x W cell, mass hold-up H = sum m_i / (rho* L W),
// binary mixture of spheres of the same density with mean diameters d_S, d_L, volume (= mass)
// fraction of small Phi_S, diameters uniform within +-8 % of each mean, particles on a regular
// lattice just above the floor, species placed at random, V_x = 5 sqrt(gD), no spin.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "granular/error.hpp"
#include "granular/particles.hpp"
#include "granular/random.hpp"

namespace granular {

struct ChuteParameters {
    double angle = 35.0;              ///< inclination theta [degrees], [0, 90)
    double length = 20.0;             ///< periodic length L [D]
    double width = 40.0;              ///< channel width W [D]
    double hold_up = 6.0;             ///< mass hold-up H [D]
    double diameter_small = 0.75;     ///< mean diameter of the small species 2 r_S [D]
    double diameter_large = 1.5;      ///< mean diameter of the large species 2 r_L [D]
    double small_fraction = 0.5;      ///< Phi_S = c_S / c (volume = mass fraction), [0, 1]
    double polydispersity = 0.08;     ///< half-width of the uniform diameter spread, relative, [0, 0.5)
    double density = 6.0 / std::numbers::pi;  ///< rho* [m* / D^3]
    double initial_velocity = 5.0;    ///< V_x [sqrt(gD)]
    double drop_height = 0.2;         ///< gap between floor and the lowest lattice sphere [D]
    double lattice_gap = 0.05;        ///< lattice spacing = (1 + gap) x largest diameter
    double lattice_jitter = 0.02;     ///< random shift of each site, [0, gap/2) x spacing [D]
    double max_height = 200.0;        ///< the lattice must fit below this height [D]
    std::uint64_t seed = 1;

    /// Monodisperse flow of diameter d (both "species" the same, all particles species 0).
    static ChuteParameters monodisperse(double d = 1.0) {
        ChuteParameters c;
        c.diameter_small = d;
        c.diameter_large = d;
        c.small_fraction = 1.0;
        return c;
    }

    void validate() const {
        require_range("angle", angle, 0.0, bound::closed, 90.0, bound::open);
        require_positive("length", length);
        require_positive("width", width);
        require_positive("hold_up", hold_up);
        require_positive("diameter_small", diameter_small);
        require_positive("diameter_large", diameter_large);
        require_range("small_fraction", small_fraction, 0.0, bound::closed, 1.0, bound::closed);
        require_range("polydispersity", polydispersity, 0.0, bound::closed, 0.5, bound::open);
        require_positive("density", density);
        require_range("initial_velocity", initial_velocity, -1e3, bound::closed, 1e3, bound::closed);
        require_non_negative("drop_height", drop_height);
        require_range("lattice_gap", lattice_gap, 0.0, bound::closed, 10.0, bound::closed);
        if (lattice_jitter != 0.0)  // shifts must not make lattice neighbours overlap
            require_range("lattice_jitter", lattice_jitter, 0.0, bound::closed,
                          0.5 * lattice_gap * largest_diameter(), bound::open);
        require_positive("max_height", max_height);
    }
    [[nodiscard]] double largest_diameter() const noexcept {
        const double dl = small_fraction < 1.0 ? diameter_large : 0.0;
        const double ds = small_fraction > 0.0 ? diameter_small : 0.0;
        return std::max(ds, dl) * (1.0 + polydispersity);
    }
    /// Total mass H rho* L W [m*].
    [[nodiscard]] double target_mass() const noexcept { return hold_up * density * length * width; }
};

/// Build the initial particles. Species 0 = small, 1 = large (also when only one class is
/// present: Phi_S = 1 gives species 0 only, Phi_S = 0 species 1 only); ids 1..N.
/// Throws parameter_error if a parameter is out of range or the lattice does not fit.
inline ParticleData make_chute_particles(const ChuteParameters& c) {
    c.validate();
    random_engine rng(c.seed);
    // 1. diameters, species by species, until each species' mass target is met
    //    (stop when the next sphere would overshoot by more than half its mass)
    struct Grain { double diameter; int species; };
    std::vector<Grain> grains;
    const double m_total = c.target_mass();
    const double target[2] = {c.small_fraction * m_total, (1.0 - c.small_fraction) * m_total};
    const double mean_d[2] = {c.diameter_small, c.diameter_large};
    for (int s = 0; s < 2; ++s) {
        double m = 0.0;
        while (target[s] > 0.0) {
            const double d = mean_d[s] * (1.0 + uniform(rng, -c.polydispersity, c.polydispersity));
            const double mi = sphere_mass(0.5 * d, c.density);
            if (m + 0.5 * mi > target[s]) break;
            grains.push_back({d, s});
            m += mi;
        }
    }
    shuffle(grains, rng);
    // 2. lattice sites, bottom layer first
    const double a = (1.0 + c.lattice_gap) * c.largest_diameter();
    const auto nx = static_cast<std::size_t>(std::floor(c.length / a));
    const auto ny = static_cast<std::size_t>(std::floor(c.width / a));
    if (nx < 1 || ny < 1)
        throw parameter_error(fmt::format(
            "lattice does not fit: lattice spacing = {:g} is outside the allowed range (0, min(length, width) = {:g}]",
            a, std::min(c.length, c.width)));
    const double sx = c.length / static_cast<double>(nx);
    const double sy = c.width / static_cast<double>(ny);
    const std::size_t per_layer = nx * ny;
    const std::size_t layers = (grains.size() + per_layer - 1) / per_layer;
    const double top = c.drop_height + static_cast<double>(layers) * a;
    if (top > c.max_height)
        throw parameter_error(fmt::format(
            "lattice does not fit: lattice height = {:g} ({} layers of {} x {}) is outside the allowed range (0, "
            "max_height = {:g}]",
            top, layers, nx, ny, c.max_height));
    ParticleData p;
    for (std::size_t k = 0; k < grains.size(); ++k) {
        const std::size_t layer = k / per_layer, in = k % per_layer;
        const std::size_t ix = in % nx, iy = in / nx;
        const double jx = uniform(rng, -c.lattice_jitter, c.lattice_jitter);
        const double jy = uniform(rng, -c.lattice_jitter, c.lattice_jitter);
        const double jz = uniform(rng, -c.lattice_jitter, c.lattice_jitter);
        const Vec3 pos{(static_cast<double>(ix) + 0.5) * sx + jx, (static_cast<double>(iy) + 0.5) * sy + jy,
                       c.drop_height + (static_cast<double>(layer) + 0.5) * a + jz};
        const double r = 0.5 * grains[k].diameter;
        // species = size class: 0 small, 1 large (an all-large set-up, Phi_S = 0, is species 1)
        const int sp = grains[k].species;
        p.add(static_cast<std::int64_t>(k + 1), r, sphere_mass(r, c.density), pos, {c.initial_velocity, 0, 0}, {},
              sp);
    }
    return p;
}

} // namespace granular
