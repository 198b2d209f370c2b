#pragma once
// The shared flowing state in a periodic cell of another length (bench_scaling,
// bench_thread_ceiling): cut to a shorter cell, dropping grains that would overlap a grain
// across the new seam, or replicated along x. The width and the hold-up stay, so the flow is
// the same at every length.
#include <cmath>
#include <cstddef>
#include <cstdint>

#include <granular/particles.hpp>

namespace granular::bench {

/// The particles of a cell of length L stretched to L * factor (factor < 1: cut; an integer
/// factor > 1: copies along x, ids renumbered from 1).
inline ParticleData resize_cell(const ParticleData& p, double L, double factor) {
    ParticleData out;
    const double newL = L * factor;
    if (factor == 1.0) return p;
    if (factor < 1.0) {
        for (std::size_t i = 0; i < p.size(); ++i) {
            if (p.x[i] >= newL) continue;
            // drop grains that would overlap a grain across the new periodic seam
            bool clash = false;
            for (std::size_t j = 0; j < p.size() && !clash; ++j) {
                if (p.x[j] >= newL || j == i) continue;
                double dx = p.x[i] - p.x[j];
                if (std::abs(dx) < newL / 2) continue;  // same image as before: no change
                dx -= newL * std::round(dx / newL);
                const double dy = p.y[i] - p.y[j], dz = p.z[i] - p.z[j], rs = p.radius[i] + p.radius[j];
                clash = dx * dx + dy * dy + dz * dz < rs * rs && i > j;
            }
            if (!clash) out.add(p.id[i], p.radius[i], p.mass[i], p.position(i), p.velocity(i), p.angular_velocity(i), p.species[i]);
        }
    } else {
        const auto copies = static_cast<std::size_t>(std::llround(factor));
        std::int64_t id = 1;
        for (std::size_t c = 0; c < copies; ++c)
            for (std::size_t i = 0; i < p.size(); ++i) {
                Vec3 x = p.position(i);
                x.x += static_cast<double>(c) * L;
                out.add(id++, p.radius[i], p.mass[i], x, p.velocity(i), p.angular_velocity(i), p.species[i]);
            }
    }
    return out;
}

} // namespace granular::bench
