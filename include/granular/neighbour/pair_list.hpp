#pragma once
// Half neighbour list with sparse contact history (LAMMPS fix_neigh_history style, history
// in arrays parallel to the list): pair k is (first[k], second[k]) with first < second, pairs
// of one `first` contiguous and in increasing order. touched[k] = 1 when pair k holds a
// tangential spring (it touched at the last force evaluation). Only those pairs have a spring:
// in a Verlet list of a flowing chute about one pair in fifteen touches, so a spring per list
// pair would be 24 B for every pair and most of them zero.
//
// The springs are stored in pair order, in segments of whole pair ranges (the simulator's
// pair chunks, one per thread): segment s covers pairs [begin_s, begin_{s+1}) and holds, in
// increasing k, the springs of its pairs with touched[k] = 1. A thread streams the springs of
// its own segment and writes the next step's ones to a buffer of its own; no lookup per contact.
//
// When the list is rebuilt, assign() carries the spring of every touched pair present in both
// the old and the new list (matched by particle index; after a reordering of particles call
// remap() first). New pairs start untouched; pairs that left the list are dropped. Both lists
// are in canonical order after every rebuild, so the match is one merge of the old touched
// pairs into the new list; after remap() (old list out of order) it is a counting sort of the
// old touched pairs by `first` and a short linear scan of one row. O(N + pairs), no map.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "granular/thread_team.hpp"
#include "granular/vec3.hpp"
#include "granular/vector_growth.hpp"

namespace granular {

class PairList {
public:
    using index_type = std::uint32_t;

    /// The springs of the touched pairs of the pairs [begin, next segment's begin), in pair
    /// order: springs[0, count). The vector may be longer (kept capacity, not history).
    struct SpringSegment {
        std::size_t begin = 0;
        std::size_t count = 0;
        std::vector<Vec3> springs;
    };

    std::vector<index_type> first;
    std::vector<index_type> second;
    std::vector<std::uint8_t> touched;  ///< 1: the pair holds a spring (see the segments)

    [[nodiscard]] std::size_t size() const noexcept { return first.size(); }

    void clear() {
        first.clear();
        second.clear();
        touched.clear();
        segments_.assign(1, SpringSegment{});
    }

    /// Pairs with a stored spring.
    [[nodiscard]] std::size_t spring_count() const noexcept {
        std::size_t c = 0;
        for (const auto& s : segments_) c += s.count;
        return c;
    }

    /// The history as one spring per pair (zero for untouched pairs), e.g. for checkpoints.
    [[nodiscard]] std::vector<Vec3> history() const {
        std::vector<Vec3> dense(size(), Vec3{});
        for_each_spring([&](std::size_t k, const Vec3& h) { dense[k] = h; });
        return dense;
    }
    /// Set the history from one spring per pair: pairs with a non-zero spring become touched
    /// (a zero spring and no spring are the same contact state). One segment.
    void set_history(const std::vector<Vec3>& dense) {
        if (dense.size() != size())
            throw std::invalid_argument("PairList::set_history: " + std::to_string(dense.size()) +
                                        " springs for " + std::to_string(size()) + " pairs");
        if (second.size() != first.size())
            throw std::invalid_argument("PairList::set_history: first and second differ in length");
        touched.assign(size(), 0);
        segments_.assign(1, SpringSegment{});
        auto& seg = segments_[0];
        for (std::size_t k = 0; k < size(); ++k)
            if (!(dense[k] == Vec3{})) {
                touched[k] = 1;
                seg.springs.push_back(dense[k]);
            }
        seg.count = seg.springs.size();
    }

    /// Replace the pairs by (new_first, new_second), carrying the springs across (one segment
    /// afterwards). `n_particles` bounds the particle indices. With `threads` > 1 the passes
    /// over the old and new pairs of the usual case (both lists in canonical order) run on
    /// that many threads, each over a range of pairs; the result does not depend on it.
    void assign(std::vector<index_type>&& new_first, std::vector<index_type>&& new_second,
                std::size_t n_particles, int threads = 1) {
        // 1. the old touched pairs in pair order, as keys first << 32 | second, segment by
        //    segment (each from its springs' offset in the whole)
        const std::size_t S = segments_.size();
        std::vector<std::size_t> at(S + 1, 0);
        for (std::size_t s = 0; s < S; ++s) at[s + 1] = at[s] + segments_[s].count;
        const std::size_t active = at[S];
        std::vector<std::uint64_t> old_key(active);
        std::vector<Vec3> old_value(active);
        const int T = threads > 1 && first.size() + new_first.size() >= parallel_pairs_min ? threads : 1;
        std::vector<std::uint8_t> segment_in_order(S, 1);  // keys strictly increasing within it
#pragma omp parallel for schedule(static) num_threads(T) if (T > 1)
        for (std::size_t s = 0; s < S; ++s) {
            const std::size_t e = s + 1 < S ? segments_[s + 1].begin : touched.size();
            std::size_t a = at[s], pos = 0;
            bool in_order = true;
            for (std::size_t k = segments_[s].begin; k < e; ++k) {
                if (!touched[k]) continue;
                old_key[a] = pair_key(first[k], second[k]);
                old_value[a] = segments_[s].springs[pos++];
                in_order = in_order && (a == at[s] || old_key[a - 1] < old_key[a]);
                ++a;
            }
            segment_in_order[s] = in_order ? 1 : 0;
        }
        bool old_in_order = true;  // (not after remap())
        for (std::size_t s = 0; s < S; ++s) old_in_order = old_in_order && segment_in_order[s] != 0;
        for (std::size_t s = 1; s < S && old_in_order; ++s)  // across the seams: segment s's first spring
            if (at[s] > 0 && at[s] < active) old_in_order = old_key[at[s] - 1] < old_key[at[s]];
        first = std::move(new_first);
        second = std::move(new_second);
        const std::size_t np = first.size();
        touched.resize(np);  // (every entry is written below)
        segments_.resize(1);  // keeps the first segment's storage
        auto& seg = segments_[0];
        seg.begin = 0;
        grow_springs(seg, active);
        // 2. both lists in canonical order (rows by first, each by second: every rebuild's):
        //    one merge of the old touched pairs into the new list, range by range of the new
        //    pairs (each starting at its first key's place among the old keys); the springs
        //    counted per range, then written from the ranges' offsets
        bool merged = old_in_order;
        if (merged) {
            std::vector<std::size_t> found(static_cast<std::size_t>(T) + 1, 0);
            std::vector<std::uint8_t> range_in_order(static_cast<std::size_t>(T), 1);
#pragma omp parallel num_threads(T) if (T > 1)
            {
                const auto [t, nt] = thread_in_team();
                const auto [kb, ke] = team_share(np, t, nt);
                std::uint64_t last = kb > 0 ? pair_key(first[kb - 1], second[kb - 1]) : 0;
                const std::size_t a0 = kb < ke ? static_cast<std::size_t>(
                                                     std::lower_bound(old_key.begin(), old_key.end(), pair_key(first[kb], second[kb])) -
                                                     old_key.begin())
                                               : active;
                std::size_t a = a0, count = 0;
                bool in_order = true;
                const bool alone = nt == 1;  // then the springs are written in this pass
                for (std::size_t k = kb; k < ke; ++k) {
                    const std::uint64_t key = pair_key(first[k], second[k]);
                    in_order = in_order && (k == 0 || last < key);
                    last = key;
                    while (a < active && old_key[a] < key) ++a;
                    const bool carried = a < active && old_key[a] == key;
                    touched[k] = carried ? 1 : 0;
                    if (alone && carried) seg.springs[count] = old_value[a];
                    count += carried ? 1 : 0;
                    a += carried ? 1 : 0;
                }
                found[t + 1] = count;
                range_in_order[t] = in_order ? 1 : 0;
#pragma omp barrier
                bool all_in_order = true;
                std::size_t out = 0;
                for (std::size_t u = 0; u < nt; ++u) all_in_order = all_in_order && range_in_order[u] != 0;
                for (std::size_t u = 0; u < t; ++u) out += found[u + 1];
                if (all_in_order && !alone) {
                    a = a0;
                    for (std::size_t k = kb; k < ke; ++k) {
                        if (!touched[k]) continue;
                        const std::uint64_t key = pair_key(first[k], second[k]);
                        while (old_key[a] < key) ++a;  // (it is there: the count above found it)
                        seg.springs[out++] = old_value[a++];
                    }
                }
            }
            for (std::size_t u = 0; u < range_in_order.size(); ++u) merged = merged && range_in_order[u] != 0;
            std::size_t count = 0;
            for (const std::size_t c : found) count += c;
            seg.count = count;
        }
        // 3. otherwise the old touched pairs counting-sorted by first, and each new pair looked
        //    up in its old row (a short linear scan)
        if (!merged) {
            std::fill(touched.begin(), touched.end(), std::uint8_t{0});
            std::size_t count = 0;
            std::vector<index_type> row_start(n_particles + 1, 0), row_partner(active);
            std::vector<Vec3> by_row(active);
            for (std::size_t a = 0; a < active; ++a) ++row_start[key_first(old_key[a]) + 1];
            for (std::size_t i = 0; i < n_particles; ++i) row_start[i + 1] += row_start[i];
            std::vector<index_type> cursor(row_start.begin(), row_start.end() - 1);
            for (std::size_t a = 0; a < active; ++a) {
                const auto slot = cursor[key_first(old_key[a])]++;
                row_partner[slot] = key_second(old_key[a]);
                by_row[slot] = old_value[a];
            }
            for (std::size_t k = 0; k < np; ++k) {
                const index_type i = first[k], j = second[k];
                for (auto r = row_start[i]; r < row_start[i + 1]; ++r)
                    if (row_partner[r] == j) {
                        touched[k] = 1;
                        seg.springs[count++] = by_row[r];
                        break;
                    }
            }
            seg.count = count;
        }
    }

    /// Particles were reordered: old index a is now new_index_of_old[a]. Re-orients pairs
    /// (first < second, flipping the sign of the spring, which is defined for `first`
    /// relative to `second`) so that the next assign() matches them. The list is then no
    /// longer ordered by `first`: a rebuild must follow.
    void remap(std::span<const std::size_t> new_index_of_old) {
        std::size_t s = 0, pos = 0;
        for (std::size_t k = 0; k < first.size(); ++k) {
            while (s + 1 < segments_.size() && k >= segments_[s + 1].begin) { ++s; pos = 0; }
            auto a = static_cast<index_type>(new_index_of_old[first[k]]);
            auto b = static_cast<index_type>(new_index_of_old[second[k]]);
            const bool flip = a > b;
            if (flip) std::swap(a, b);
            if (touched[k]) {
                if (flip) segments_[s].springs[pos] = -segments_[s].springs[pos];
                ++pos;
            }
            first[k] = a;
            second[k] = b;
        }
    }

    // ---- segments (the simulator's per-thread storage) ------------------------------------
    [[nodiscard]] std::size_t segment_count() const noexcept { return segments_.size(); }
    [[nodiscard]] SpringSegment& segment(std::size_t s) noexcept { return segments_[s]; }
    [[nodiscard]] const SpringSegment& segment(std::size_t s) const noexcept { return segments_[s]; }
    /// Do the segments begin at bounds[0 .. S-1] (bounds[S] = size())?
    [[nodiscard]] bool segmented_as(std::span<const std::size_t> bounds) const noexcept {
        if (bounds.size() != segments_.size() + 1 || bounds.back() != size()) return false;
        for (std::size_t s = 0; s < segments_.size(); ++s)
            if (segments_[s].begin != bounds[s]) return false;
        return true;
    }
    /// Split the springs into segments beginning at bounds[0 .. S-1]; bounds[0] = 0,
    /// bounds[S] = size(), non-decreasing.
    void resegment(std::span<const std::size_t> bounds) {
        if (bounds.size() < 2 || bounds.front() != 0 || bounds.back() != size())
            throw std::invalid_argument("PairList::resegment: bounds must run from 0 to size()");
        for (std::size_t s = 0; s + 1 < bounds.size(); ++s)
            if (bounds[s] > bounds[s + 1]) throw std::invalid_argument("PairList::resegment: bounds decrease");
        // From one segment (as every rebuild leaves it) the new first segment keeps its head in
        // place and the later ones copy their springs out of its tail; from several, the
        // springs are gathered first.
        const bool in_place = segments_.size() == 1;
        std::vector<Vec3> gathered;
        if (!in_place) {
            gathered.resize(spring_count());
            std::size_t n = 0;
            for_each_spring([&](std::size_t, const Vec3& h) { gathered[n++] = h; });
        }
        const std::size_t S = bounds.size() - 1;
        segments_.resize(S);
        const std::vector<Vec3>& all = in_place ? segments_[0].springs : gathered;
        std::size_t pos = 0;
        for (std::size_t s = 0; s < S; ++s) {
            auto& seg = segments_[s];
            seg.begin = bounds[s];
            std::size_t c = 0;
            for (std::size_t k = bounds[s]; k < bounds[s + 1]; ++k) c += touched[k];
            if (!(in_place && s == 0)) {
                grow_springs(seg, c);
                std::copy(all.begin() + static_cast<std::ptrdiff_t>(pos), all.begin() + static_cast<std::ptrdiff_t>(pos + c),
                          seg.springs.begin());
            }
            seg.count = c;
            pos += c;
        }
    }

    /// The invariants: equal lengths, first < second, segments in order from 0, and each
    /// segment holding as many springs as it has touched pairs. Empty string when they hold.
    [[nodiscard]] std::string invariant_violation() const {
        if (second.size() != first.size() || touched.size() != first.size())
            return "first, second and touched differ in length";
        if (segments_.empty() || segments_[0].begin != 0) return "the segments do not start at pair 0";
        for (std::size_t s = 0; s < segments_.size(); ++s) {
            const std::size_t b = segments_[s].begin;
            const std::size_t e = s + 1 < segments_.size() ? segments_[s + 1].begin : size();
            if (b > e || e > size()) return "segment " + std::to_string(s) + " is out of order";
            std::size_t c = 0;
            for (std::size_t k = b; k < e; ++k) c += touched[k] != 0 ? 1 : 0;
            if (c != segments_[s].count || segments_[s].springs.size() < c)
                return "segment " + std::to_string(s) + " holds " + std::to_string(segments_[s].count) +
                       " springs for " + std::to_string(c) + " touched pairs";
        }
        for (std::size_t k = 0; k < size(); ++k)
            if (touched[k] > 1) return "touched[" + std::to_string(k) + "] is neither 0 nor 1";
        return {};
    }

    /// f(k, spring) for every touched pair, in increasing k.
    template <class F>
    void for_each_spring(F&& f) const {
        for (std::size_t s = 0; s < segments_.size(); ++s) {
            const std::size_t e = s + 1 < segments_.size() ? segments_[s + 1].begin : touched.size();
            std::size_t pos = 0;
            for (std::size_t k = segments_[s].begin; k < e; ++k)
                if (touched[k]) f(k, segments_[s].springs[pos++]);
        }
    }

    /// Bytes held (capacity), for memory reports.
    [[nodiscard]] std::size_t memory_bytes() const noexcept {
        std::size_t b = first.capacity() * sizeof(index_type) + second.capacity() * sizeof(index_type) +
                        touched.capacity();
        for (const auto& s : segments_) b += s.springs.capacity() * sizeof(Vec3);
        return b;
    }

private:
    /// Below this many pairs (old and new) assign() runs on one thread: a parallel region's
    /// start costs more than its passes.
    static constexpr std::size_t parallel_pairs_min = 16384;
    std::vector<SpringSegment> segments_ = std::vector<SpringSegment>(1);
    /// Room for n springs in a segment: by a quarter at least, reserved exactly (the segments
    /// follow the threads' chunks; vector_growth.hpp).
    static void grow_springs(SpringSegment& seg, std::size_t n) {
        if (seg.springs.size() < n) resize_exactly(seg.springs, std::max(n, seg.springs.size() + seg.springs.size() / 4));
    }
    [[nodiscard]] static constexpr std::uint64_t pair_key(index_type i, index_type j) noexcept {
        return std::uint64_t{i} << 32 | j;
    }
    [[nodiscard]] static constexpr index_type key_first(std::uint64_t key) noexcept { return static_cast<index_type>(key >> 32); }
    [[nodiscard]] static constexpr index_type key_second(std::uint64_t key) noexcept {
        return static_cast<index_type>(key & 0xffffffffu);
    }
};

} // namespace granular
