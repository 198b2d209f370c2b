#pragma once
// O(N^2) reference neighbour search: every pair with |x_i - x_j| < r_i + r_j + skin, rebuilt
// at every step. For tests and small systems only.
#include <cmath>
#include <vector>

#include "granular/neighbour/concepts.hpp"

namespace granular {

class AllPairs {
public:
    explicit AllPairs(double skin = 0.0) : skin_(skin) { require_non_negative("skin", skin); }

    bool update(const ParticleData& p, const Domain& d, PairList& list) {
        const auto L = d.periods();
        const auto inv = d.inverse_periods();
        std::vector<PairList::index_type> f, s;
        const std::size_t n = p.size();
        for (std::size_t i = 0; i < n; ++i)
            for (std::size_t j = i + 1; j < n; ++j) {
                const double dx = minimum_image(p.x[i] - p.x[j], L[0], inv[0]);
                const double dy = minimum_image(p.y[i] - p.y[j], L[1], inv[1]);
                const double dz = minimum_image(p.z[i] - p.z[j], L[2], inv[2]);
                const double rc = p.radius[i] + p.radius[j] + skin_;
                if (dx * dx + dy * dy + dz * dz < rc * rc) {
                    f.push_back(static_cast<PairList::index_type>(i));
                    s.push_back(static_cast<PairList::index_type>(j));
                }
            }
        list.assign(std::move(f), std::move(s), n);
        ++rebuilds_;
        return true;
    }
    void invalidate() noexcept {}
    [[nodiscard]] std::size_t rebuild_count() const noexcept { return rebuilds_; }
    [[nodiscard]] double skin() const noexcept { return skin_; }

private:
    double skin_;
    std::size_t rebuilds_ = 0;
};

static_assert(NeighbourSearch<AllPairs>);

} // namespace granular
