#pragma once
// Half neighbour list with contact history stored in a parallel array (LAMMPS
// fix_neigh_history style): pair k is (first[k], second[k]) with first < second, pairs of
// one `first` contiguous and in increasing order; history[k] is that pair's tangential spring.
//
// When the list is rebuilt, assign() carries the history of every pair present in both the
// old and the new list (matched by particle index; after a reordering of particles call
// remap() first). New pairs start at zero; pairs that left the list are dropped. The match is
// a counting sort of the old active pairs by `first` and a short linear scan of one row:
// O(N + pairs) per rebuild, no map.
#include <cstddef>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "granular/vec3.hpp"

namespace granular {

class PairList {
public:
    using index_type = std::uint32_t;

    std::vector<index_type> first;
    std::vector<index_type> second;
    std::vector<Vec3> history;

    [[nodiscard]] std::size_t size() const noexcept { return first.size(); }

    void clear() {
        first.clear();
        second.clear();
        history.clear();
    }

    /// Replace the pairs by (new_first, new_second), carrying history across.
    /// `n_particles` bounds the particle indices.
    void assign(std::vector<index_type>&& new_first, std::vector<index_type>&& new_second,
                std::size_t n_particles) {
        // 1. rows of the old pairs that carry non-zero history, counting-sorted by `first`
        row_start_.assign(n_particles + 1, 0);
        std::size_t active = 0;
        for (std::size_t k = 0; k < first.size(); ++k)
            if (!(history[k] == Vec3{})) { ++row_start_[first[k] + 1]; ++active; }
        for (std::size_t i = 0; i < n_particles; ++i) row_start_[i + 1] += row_start_[i];
        row_partner_.resize(active);
        row_value_.resize(active);
        cursor_.assign(row_start_.begin(), row_start_.end() - 1);
        for (std::size_t k = 0; k < first.size(); ++k) {
            if (history[k] == Vec3{}) continue;
            const auto slot = cursor_[first[k]]++;
            row_partner_[slot] = second[k];
            row_value_[slot] = history[k];
        }
        // 2. new list; look each pair up in its old row
        first = std::move(new_first);
        second = std::move(new_second);
        history.assign(first.size(), Vec3{});
        for (std::size_t k = 0; k < first.size(); ++k) {
            const index_type i = first[k], j = second[k];
            for (auto s = row_start_[i]; s < row_start_[i + 1]; ++s)
                if (row_partner_[s] == j) { history[k] = row_value_[s]; break; }
        }
        // scratch is only needed during a rebuild
        std::vector<index_type>().swap(row_start_);
        std::vector<index_type>().swap(row_partner_);
        std::vector<index_type>().swap(cursor_);
        std::vector<Vec3>().swap(row_value_);
    }

    /// Particles were reordered: old index a is now new_index_of_old[a]. Re-orients pairs
    /// (first < second, flipping the sign of the history, which is defined for `first`
    /// relative to `second`) so that the next assign() matches them.
    void remap(std::span<const std::size_t> new_index_of_old) {
        for (std::size_t k = 0; k < first.size(); ++k) {
            auto a = static_cast<index_type>(new_index_of_old[first[k]]);
            auto b = static_cast<index_type>(new_index_of_old[second[k]]);
            if (a > b) { std::swap(a, b); history[k] = -history[k]; }
            first[k] = a;
            second[k] = b;
        }
    }

    /// Bytes held (capacity), for memory reports.
    [[nodiscard]] std::size_t memory_bytes() const noexcept {
        return first.capacity() * sizeof(index_type) + second.capacity() * sizeof(index_type) +
               history.capacity() * sizeof(Vec3) + row_start_.capacity() * sizeof(index_type) +
               row_partner_.capacity() * sizeof(index_type) + row_value_.capacity() * sizeof(Vec3) +
               cursor_.capacity() * sizeof(index_type);
    }

private:
    std::vector<index_type> row_start_, row_partner_, cursor_;
    std::vector<Vec3> row_value_;
};

} // namespace granular
