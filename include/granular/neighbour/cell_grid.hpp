#pragma once
// Uniform cell grid (linked cells stored as a counting sort, no per-cell allocation) used by
// LinkedCells and VerletList. Cell edge >= the list cutoff 2 r_max + skin, so every pair
// within the cutoff lies in the same or an adjacent cell. Periodic axes span [lower, upper);
// other axes span the particles' bounding box (the chute's open top has no upper bound).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <vector>

#include "granular/domain.hpp"
#include "granular/error.hpp"
#include "granular/neighbour/pair_list.hpp"
#include "granular/particles.hpp"

namespace granular {

class CellGrid {
public:
    /// Build the half pair list of all pairs with |x_i - x_j| < r_i + r_j + skin.
    void build_pairs(const ParticleData& p, const Domain& d, double skin, PairList& list) {
        const std::size_t n = p.size();
        std::vector<PairList::index_type> f, s;
        if (n == 0) { list.assign(std::move(f), std::move(s), 0); return; }
        const double cutoff = 2.0 * p.max_radius() + skin;
        const auto L = d.periods();
        const auto inv = d.inverse_periods();
        for (int a = 0; a < 3; ++a)
            if (d.periodic[a] && d.length(a) < 2.0 * cutoff)
                throw parameter_error(fmt::format(
                    "periodic length along axis {} = {:g} is outside the allowed range [2 (2 r_max + skin) = {:g}, inf)",
                    a, d.length(a), 2.0 * cutoff));
        setup_grid(p, d, cutoff);
        bin(p);
        // unique neighbour cells of each cell (handles grids of 1 or 2 cells on periodic axes)
        const std::size_t expected = list.size() + list.size() / 8 + 64;  // last list + 12 %
        f.reserve(expected);
        s.reserve(expected);
        std::array<std::size_t, 27> nb{};
        for (std::size_t i = 0; i < n; ++i) {
            const std::size_t ci = cell_of_[i];
            const int cx = static_cast<int>(ci % dims_[0]);
            const int cy = static_cast<int>((ci / dims_[0]) % dims_[1]);
            const int cz = static_cast<int>(ci / (dims_[0] * dims_[1]));
            const std::size_t count = neighbour_cells(cx, cy, cz, nb);
            const double xi = p.x[i], yi = p.y[i], zi = p.z[i], ri = p.radius[i] + skin;
            const auto row_begin = static_cast<std::ptrdiff_t>(s.size());
            for (std::size_t c = 0; c < count; ++c) {
                for (std::size_t q = cell_start_[nb[c]]; q < cell_start_[nb[c] + 1]; ++q) {
                    const std::size_t j = sorted_[q];
                    if (j <= i) continue;
                    const double dx = minimum_image(xi - p.x[j], L[0], inv[0]);
                    const double dy = minimum_image(yi - p.y[j], L[1], inv[1]);
                    const double dz = minimum_image(zi - p.z[j], L[2], inv[2]);
                    const double rc = ri + p.radius[j];
                    if (dx * dx + dy * dy + dz * dz < rc * rc) {
                        f.push_back(static_cast<PairList::index_type>(i));
                        s.push_back(static_cast<PairList::index_type>(j));
                    }
                }
            }
            // keep each row sorted by partner (deterministic, independent of the cell visit order)
            std::sort(s.begin() + row_begin, s.end());
        }
        list.assign(std::move(f), std::move(s), n);
        // the bins are rebuilt from scratch each time: release them between builds
        std::vector<std::size_t>().swap(sorted_);
        std::vector<std::size_t>().swap(cursor_);
        std::vector<std::size_t>().swap(cell_start_);
    }

    [[nodiscard]] std::array<std::size_t, 3> dims() const noexcept { return dims_; }
    [[nodiscard]] std::size_t memory_bytes() const noexcept {
        return (cell_of_.capacity() + cell_start_.capacity() + sorted_.capacity() + cursor_.capacity()) *
               sizeof(std::size_t);
    }
    /// Cell index of each particle after the last build (for spatial sorting).
    [[nodiscard]] const std::vector<std::size_t>& cell_of() const noexcept { return cell_of_; }

private:
    void setup_grid(const ParticleData& p, const Domain& d, double cutoff) {
        const std::size_t n = p.size();
        const std::vector<double>* coord[3] = {&p.x, &p.y, &p.z};
        std::size_t total = 1;
        for (int a = 0; a < 3; ++a) {
            periodic_[a] = d.periodic[a];
            if (d.periodic[a]) {
                origin_[a] = d.lower[a];
                extent_[a] = d.length(a);
            } else {
                const auto [lo, hi] = std::minmax_element(coord[a]->begin(), coord[a]->end());
                origin_[a] = *lo;
                extent_[a] = std::max(*hi - *lo, cutoff);
            }
            dims_[a] = std::max<std::size_t>(1, static_cast<std::size_t>(std::floor(extent_[a] / cutoff)));
            total *= dims_[a];
        }
        // a particle far away on an open axis must not blow up the grid: coarsen if needed
        const std::size_t limit = 8 * n + 4096;
        while (total > limit) {
            int a = 0;
            for (int b = 1; b < 3; ++b)
                if (!periodic_[b] && (periodic_[a] || dims_[b] > dims_[a])) a = b;
            if (periodic_[a]) break;
            total /= dims_[a];
            dims_[a] = std::max<std::size_t>(1, dims_[a] / 2);
            total *= dims_[a];
        }
        for (int a = 0; a < 3; ++a) inv_cell_[a] = static_cast<double>(dims_[a]) / extent_[a];
        ncells_ = total;
    }

    void bin(const ParticleData& p) {
        const std::size_t n = p.size();
        cell_of_.resize(n);
        cell_start_.assign(ncells_ + 1, 0);
        for (std::size_t i = 0; i < n; ++i) {
            std::size_t idx[3];
            const double c[3] = {p.x[i], p.y[i], p.z[i]};
            for (int a = 0; a < 3; ++a) {
                double u = (c[a] - origin_[a]) * inv_cell_[a];
                if (periodic_[a]) u -= static_cast<double>(dims_[a]) * std::floor(u / static_cast<double>(dims_[a]));
                const auto k = static_cast<long long>(u);
                idx[a] = static_cast<std::size_t>(std::clamp<long long>(k, 0, static_cast<long long>(dims_[a]) - 1));
            }
            cell_of_[i] = idx[0] + dims_[0] * (idx[1] + dims_[1] * idx[2]);
            ++cell_start_[cell_of_[i] + 1];
        }
        for (std::size_t c = 0; c < ncells_; ++c) cell_start_[c + 1] += cell_start_[c];
        sorted_.resize(n);
        cursor_.assign(cell_start_.begin(), cell_start_.end() - 1);
        for (std::size_t i = 0; i < n; ++i) sorted_[cursor_[cell_of_[i]]++] = i;
    }

    std::size_t neighbour_cells(int cx, int cy, int cz, std::array<std::size_t, 27>& out) const {
        std::size_t count = 0;
        const int c[3] = {cx, cy, cz};
        int lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            const int dim = static_cast<int>(dims_[a]);
            if (periodic_[a]) { lo[a] = dim >= 3 ? -1 : 0; hi[a] = dim >= 3 ? 1 : dim - 1; }
            else { lo[a] = c[a] > 0 ? -1 : 0; hi[a] = c[a] < dim - 1 ? 1 : 0; }
        }
        for (int dz = lo[2]; dz <= hi[2]; ++dz)
            for (int dy = lo[1]; dy <= hi[1]; ++dy)
                for (int dx = lo[0]; dx <= hi[0]; ++dx) {
                    std::size_t idx[3];
                    const int off[3] = {dx, dy, dz};
                    for (int a = 0; a < 3; ++a) {
                        const int dim = static_cast<int>(dims_[a]);
                        // small periodic grids (1 or 2 cells): visit each cell once, as absolute index
                        int k = (periodic_[a] && dim < 3) ? off[a] : c[a] + off[a];
                        if (periodic_[a]) k = ((k % dim) + dim) % dim;
                        idx[a] = static_cast<std::size_t>(k);
                    }
                    out[count++] = idx[0] + dims_[0] * (idx[1] + dims_[1] * idx[2]);
                }
        return count;
    }

    std::array<std::size_t, 3> dims_{1, 1, 1};
    std::array<double, 3> origin_{}, extent_{}, inv_cell_{};
    std::array<bool, 3> periodic_{};
    std::size_t ncells_ = 1;
    std::vector<std::size_t> cell_of_, cell_start_, sorted_, cursor_;
};

} // namespace granular
