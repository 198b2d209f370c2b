#pragma once
// Geometric sanity checks of a loaded state against the chute cell: every particle inside the
// cell (0 <= x <= L, walls y = 0 and y = W, floor z = 0, open top), no particle overlapping a
// wall or another particle by more than a tolerance. A state made for another cell (a typo in
// L or W) or corrupted positions are refused before the simulation starts, with the file name
// and the line of the particle.
//
//   auto s = read_state(path);
//   validate_state_geometry(s, ChuteBoundary(L, W, theta));   // throws file_error
//
// The pair search bins the particles into cells of edge 2 r_max (periodic along x) and sorts
// them by cell: O(N log N), no allocation per cell.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "granular/boundary/chute.hpp"
#include "granular/error.hpp"
#include "granular/particles.hpp"
#include "granular/state_io.hpp"

namespace granular {

/// Default largest overlap of a loaded state, relative to the smaller radius (particle pairs)
/// or to the radius (walls): half the simulator's default max_overlap_fraction, and about ten
/// times the overlaps of a dense flowing state at the paper's stiffness.
inline constexpr double default_state_overlap_tolerance = 0.05;

namespace detail {
inline std::string state_location(std::string_view source, std::span<const std::size_t> lines, std::size_t i) {
    if (i < lines.size()) return fmt::format("{}:{}", source, lines[i]);
    return fmt::format("{}: particle index {}", source, i);
}
} // namespace detail

/// Throw file_error "SOURCE:LINE: ..." if a particle lies outside the chute cell of `b` or
/// overlaps a wall or another particle by more than `overlap_tolerance` (fraction of the
/// (smaller) radius, in [0, 1]). `lines[i]` is the line of particle i in `source` (as read_state
/// records it); without it the message gives the particle index.
inline void validate_state_geometry(const ParticleData& p, const ChuteBoundary& b,
                                    double overlap_tolerance = default_state_overlap_tolerance,
                                    std::string_view source = "state", std::span<const std::size_t> lines = {}) {
    require_range("overlap_tolerance", overlap_tolerance, 0.0, bound::closed, 1.0, bound::closed);
    const std::size_t n = p.size();
    const double L = b.length(), W = b.width();
    auto where = [&](std::size_t i) { return detail::state_location(source, lines, i); };
    for (std::size_t i = 0; i < n; ++i)
        for (const double v : {p.x[i], p.y[i], p.z[i], p.radius[i]})
            if (!std::isfinite(v))
                throw file_error(fmt::format("{}: particle id {} has a non-finite position or radius ({:g}, {:g}, "
                                             "{:g}), r = {:g}",
                                             where(i), p.id[i], p.x[i], p.y[i], p.z[i], p.radius[i]));
    // 1. inside the cell; walls: centre inside and overlap <= tolerance x radius
    const std::string names[3] = {"side wall y = 0", fmt::format("side wall y = W = {:g}", W), "floor z = 0"};
    for (std::size_t i = 0; i < n; ++i) {
        const double r = p.radius[i];
        if (!(p.x[i] >= 0.0 && p.x[i] <= L))
            throw file_error(fmt::format("{}: particle id {} is outside the cell: x = {:g} is outside the allowed "
                                         "range [0, L = {:g}] (state made for another length?)",
                                         where(i), p.id[i], p.x[i], L));
        const double gaps[3] = {p.y[i], W - p.y[i], p.z[i]};
        for (int w = 0; w < 3; ++w) {
            const double frac = (r - gaps[w]) / r;  // overlap / radius; > 1: centre beyond the wall
            if (frac > overlap_tolerance)
                throw file_error(fmt::format(
                    "{}: particle id {} at ({:g}, {:g}, {:g}), radius {:g}, is {} the {}: overlap / radius = {:.3g} is "
                    "outside the allowed range [0, overlap_tolerance = {:g}]",
                    where(i), p.id[i], p.x[i], p.y[i], p.z[i], r, frac > 1.0 ? "outside the cell, beyond" : "overlapping",
                    names[w], frac, overlap_tolerance));
        }
    }
    if (n < 2) return;
    // 2. pairs: bin into cells of edge >= 2 r_max (at most 2^20 per axis), sort by cell, look at
    //    the 27 neighbour cells
    constexpr double max_cells = 1048576.0;
    const double edge = 2.0 * p.max_radius();
    const auto nx = static_cast<std::int64_t>(std::clamp(std::floor(L / edge), 1.0, max_cells));
    const double cx = L / static_cast<double>(nx);
    const double ymin = -edge, cy = std::max(edge, (W + 2.0 * edge) / max_cells);
    const double zmin = *std::min_element(p.z.begin(), p.z.end());
    const double zmax = *std::max_element(p.z.begin(), p.z.end());
    const double cz = std::max(edge, (zmax - zmin) / max_cells);
    const auto ny = static_cast<std::int64_t>(std::floor((W - ymin) / cy)) + 2;
    const auto nz = static_cast<std::int64_t>(std::floor((zmax - zmin) / cz)) + 2;
    std::vector<std::int64_t> ix(n), iy(n), iz(n), key(n);
    for (std::size_t i = 0; i < n; ++i) {
        ix[i] = std::min<std::int64_t>(nx - 1, static_cast<std::int64_t>(std::floor(p.x[i] / cx)));
        iy[i] = static_cast<std::int64_t>(std::floor((p.y[i] - ymin) / cy));
        iz[i] = static_cast<std::int64_t>(std::floor((p.z[i] - zmin) / cz));
        key[i] = (iz[i] * ny + iy[i]) * nx + ix[i];
    }
    std::vector<std::size_t> order(n);
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t c) { return key[a] < key[c]; });
    std::vector<std::int64_t> sorted_key(n);
    for (std::size_t k = 0; k < n; ++k) sorted_key[k] = key[order[k]];
    for (std::size_t i = 0; i < n; ++i) {
        std::int64_t xs[3];
        int nxs = 0;
        for (std::int64_t d = -1; d <= 1; ++d) {  // unique periodic neighbours along x
            const std::int64_t c = ((ix[i] + d) % nx + nx) % nx;
            if (std::find(xs, xs + nxs, c) == xs + nxs) xs[nxs++] = c;
        }
        for (std::int64_t dz = -1; dz <= 1; ++dz)
            for (std::int64_t dy = -1; dy <= 1; ++dy)
                for (int a = 0; a < nxs; ++a) {
                    const std::int64_t cy = iy[i] + dy, cz = iz[i] + dz;
                    if (cy < 0 || cy >= ny || cz < 0 || cz >= nz) continue;
                    const std::int64_t k = (cz * ny + cy) * nx + xs[a];
                    const auto [lo, hi] = std::equal_range(sorted_key.begin(), sorted_key.end(), k);
                    for (auto q = lo; q != hi; ++q) {
                        const std::size_t j = order[static_cast<std::size_t>(q - sorted_key.begin())];
                        if (j <= i) continue;
                        double dx = p.x[i] - p.x[j];
                        dx -= L * std::round(dx / L);
                        const double dyy = p.y[i] - p.y[j], dzz = p.z[i] - p.z[j];
                        const double d = std::sqrt(dx * dx + dyy * dyy + dzz * dzz);
                        const double rmin = std::min(p.radius[i], p.radius[j]);
                        const double frac = (p.radius[i] + p.radius[j] - d) / rmin;
                        if (frac > overlap_tolerance)
                            throw file_error(fmt::format(
                                "{}: particle id {} overlaps particle id {} ({}): overlap / smaller radius = {:.3g} "
                                "is outside the allowed range [0, overlap_tolerance = {:g}] (distance {:g}, radii "
                                "{:g} and {:g})",
                                where(j), p.id[j], p.id[i],
                                i < lines.size() ? fmt::format("line {}", lines[i]) : fmt::format("index {}", i),
                                frac, overlap_tolerance, d, p.radius[j], p.radius[i]));
                    }
                }
    }
}

/// Same, for a state read with read_state: messages name its file and lines.
inline void validate_state_geometry(const StateFile& s, const ChuteBoundary& b,
                                    double overlap_tolerance = default_state_overlap_tolerance) {
    validate_state_geometry(s.particles, b, overlap_tolerance, s.source, s.line);
}

} // namespace granular
