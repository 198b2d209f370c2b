#pragma once
// Verlet list: pairs within r_i + r_j + skin, built with linked cells, rebuilt only when
// some particle has moved more than skin/2 since the last build (then no pair can have
// closed the skin unseen). Displacements use the minimum image on periodic axes.
#include <algorithm>
#include <vector>

#include "granular/neighbour/cell_grid.hpp"
#include "granular/neighbour/concepts.hpp"

namespace granular {

class VerletList {
public:
    /// skin [D]; LAMMPS' granular default is 0.1 D
    /// skin in (0, 5] D: beyond a few diameters the list grows like the cube of the skin
    explicit VerletList(double skin = 0.1) : skin_(skin) {
        require_range("skin", skin, 0.0, bound::open, 5.0, bound::closed);
    }

    bool update(const ParticleData& p, const Domain& d, PairList& list) {
        return update(p, d, list, moved_beyond_half_skin(p, d, 0, p.size()));
    }
    /// As update(), with the displacement test already done by the caller (fused into its own
    /// pass over the particles): `moved` = moved_beyond_half_skin over all particles.
    bool update(const ParticleData& p, const Domain& d, PairList& list, bool moved) {
        if (!stale_ && p.size() == x0_.size() && !moved) return false;
        grid_.build_pairs(p, d, skin_, list);
        x0_ = p.x;
        y0_ = p.y;
        z0_ = p.z;
        stale_ = false;
        ++rebuilds_;
        return true;
    }
    void invalidate() noexcept { stale_ = true; }
    [[nodiscard]] std::size_t rebuild_count() const noexcept { return rebuilds_; }
    [[nodiscard]] double skin() const noexcept { return skin_; }
    [[nodiscard]] const CellGrid& grid() const noexcept { return grid_; }
    [[nodiscard]] std::size_t memory_bytes() const noexcept {
        return (x0_.capacity() + y0_.capacity() + z0_.capacity()) * sizeof(double) + grid_.memory_bytes();
    }

    void set_threads(int threads) { grid_.set_threads(threads); }

    /// Has some particle of [b, e) moved more than skin/2 since the last build? (Also true
    /// when the list is stale or was built for another number of particles.)
    [[nodiscard]] bool moved_beyond_half_skin(const ParticleData& p, const Domain& d, std::size_t b,
                                              std::size_t e) const noexcept {
        if (stale_ || p.size() != x0_.size()) return true;
        // positions on periodic axes are wrapped into one period, so |x - x0| < L
        const auto L = d.periods();
        const double hx = 0.5 * L[0], hy = 0.5 * L[1], hz = 0.5 * L[2];
        const double limit2 = 0.25 * skin_ * skin_;
        double max2 = 0.0;
        const double *x = p.x.data(), *y = p.y.data(), *z = p.z.data();
        const double *x0 = x0_.data(), *y0 = y0_.data(), *z0 = z0_.data();
        const bool px = d.periodic[0], py = d.periodic[1], pz = d.periodic[2];
#pragma omp simd reduction(max : max2)
        for (std::size_t i = b; i < e; ++i) {
            double dx = x[i] - x0[i], dy = y[i] - y0[i], dz = z[i] - z0[i];
            if (px) dx = wrapped_difference<true>(dx, L[0], hx);
            if (py) dy = wrapped_difference<true>(dy, L[1], hy);
            if (pz) dz = wrapped_difference<true>(dz, L[2], hz);
            max2 = std::max(max2, dx * dx + dy * dy + dz * dz);
        }
        return max2 > limit2;
    }

private:

    double skin_;
    bool stale_ = true;
    std::size_t rebuilds_ = 0;
    CellGrid grid_;
    std::vector<double> x0_, y0_, z0_;
};

static_assert(RangedNeighbourSearch<VerletList>);

} // namespace granular
