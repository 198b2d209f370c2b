#pragma once
// Spatial sorting of particles (as LAMMPS' atom_modify sort): particles that are close in
// space become close in memory, so the pair loop's gathers of x[j], v[j], ... hit the cache.
// The order is that of a uniform grid of cells, the axis with the most cells varying slowest
// (for the chute: z fastest, then y, then x along the flow), particles of one cell keeping
// their relative order (a stable counting sort): deterministic. With the longest axis
// slowest, a particle's neighbours lie within a few cross-sections of it in memory whatever
// the length of the cell, so the pair loop's working set does not grow with N; and chunks of
// consecutive particles (threads) are slabs across the flow with equal mixes of dense base
// and dilute top.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "granular/domain.hpp"
#include "granular/particles.hpp"

namespace granular {

/// order[k] = index of the particle that goes to position k. `cell` > 0 is the bin edge [D].
inline std::vector<std::size_t> spatial_order(const ParticleData& p, const Domain& d, double cell) {
    const std::size_t n = p.size();
    std::vector<std::size_t> order(n);
    if (n == 0) return order;
    const std::vector<double>* coord[3] = {&p.x, &p.y, &p.z};
    double lo[3];
    std::size_t dims[3];
    for (int a = 0; a < 3; ++a) {
        double l, h;
        if (d.periodic[a]) { l = d.lower[a]; h = d.upper[a]; }
        else {
            const auto [mn, mx] = std::minmax_element(coord[a]->begin(), coord[a]->end());
            l = *mn; h = *mx;
        }
        lo[a] = l;
        dims[a] = std::clamp<std::size_t>(static_cast<std::size_t>((h - l) / cell) + 1, 1, 4096);
    }
    // axes from fastest to slowest: increasing number of cells (ties: z before y before x)
    int axis[3] = {2, 1, 0};
    std::stable_sort(axis, axis + 3, [&](int a, int b) { return dims[a] < dims[b]; });
    std::vector<std::size_t> key(n), start(dims[0] * dims[1] * dims[2] + 1, 0);
    for (std::size_t i = 0; i < n; ++i) {
        std::size_t idx[3];
        for (int a = 0; a < 3; ++a) {
            const double u = ((*coord[a])[i] - lo[a]) / cell;
            idx[a] = std::min(dims[a] - 1, static_cast<std::size_t>(std::max(0.0, u)));
        }
        key[i] = idx[axis[0]] + dims[axis[0]] * (idx[axis[1]] + dims[axis[1]] * idx[axis[2]]);
        ++start[key[i] + 1];
    }
    for (std::size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
    for (std::size_t i = 0; i < n; ++i) order[start[key[i]]++] = i;
    return order;
}

} // namespace granular
