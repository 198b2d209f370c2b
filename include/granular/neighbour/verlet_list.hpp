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
    explicit VerletList(double skin = 0.1) : skin_(skin) { require_positive("skin", skin); }

    bool update(const ParticleData& p, const Domain& d, PairList& list) {
        if (!stale_ && p.size() == x0_.size() && !moved_beyond_half_skin(p, d)) return false;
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
        return (x0_.capacity() + y0_.capacity() + z0_.capacity()) * sizeof(double);
    }

private:
    bool moved_beyond_half_skin(const ParticleData& p, const Domain& d) const {
        const auto L = d.periods();
        const auto inv = d.inverse_periods();
        const double limit2 = 0.25 * skin_ * skin_;
        double max2 = 0.0;
        const std::size_t n = p.size();
        for (std::size_t i = 0; i < n; ++i) {
            const double dx = minimum_image(p.x[i] - x0_[i], L[0], inv[0]);
            const double dy = minimum_image(p.y[i] - y0_[i], L[1], inv[1]);
            const double dz = minimum_image(p.z[i] - z0_[i], L[2], inv[2]);
            max2 = std::max(max2, dx * dx + dy * dy + dz * dz);
        }
        return max2 > limit2;
    }

    double skin_;
    bool stale_ = true;
    std::size_t rebuilds_ = 0;
    CellGrid grid_;
    std::vector<double> x0_, y0_, z0_;
};

static_assert(NeighbourSearch<VerletList>);

} // namespace granular
