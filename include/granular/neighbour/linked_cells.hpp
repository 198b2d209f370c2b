#pragma once
// Linked cells rebuilt at every step with no skin: the list holds exactly the pairs within
// r_i + r_j. Simple and exact; VerletList is faster when particles move little per step.
#include "granular/neighbour/cell_grid.hpp"
#include "granular/neighbour/concepts.hpp"

namespace granular {

class LinkedCells {
public:
    bool update(const ParticleData& p, const Domain& d, PairList& list) {
        grid_.build_pairs(p, d, 0.0, list);
        ++rebuilds_;
        return true;
    }
    void invalidate() noexcept {}
    [[nodiscard]] std::size_t rebuild_count() const noexcept { return rebuilds_; }
    [[nodiscard]] double skin() const noexcept { return 0.0; }
    void set_threads(int threads) { grid_.set_threads(threads); }

private:
    CellGrid grid_;
    std::size_t rebuilds_ = 0;
};

static_assert(NeighbourSearch<LinkedCells>);

} // namespace granular
