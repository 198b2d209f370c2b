#pragma once
// Uniform cell grid (linked cells stored as a counting sort, no per-cell allocation) used by
// LinkedCells and VerletList. Cell edge >= the list cutoff 2 r_max + skin, so every pair
// within the cutoff lies in the same or an adjacent cell. Periodic axes span [lower, upper);
// other axes span the particles' bounding box (the chute's open top has no upper bound).
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif
#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "granular/domain.hpp"
#include "granular/error.hpp"
#include "granular/neighbour/pair_list.hpp"
#include "granular/particles.hpp"
#include "granular/select.hpp"
#include "granular/thread_team.hpp"
#include "granular/vector_growth.hpp"

namespace granular {

/// Seconds spent in the parts of the pair-list builds, summed over builds (profiles; the
/// clock is read a few times per build, not per particle).
struct ListBuildTimes {
    double grid = 0.0;       ///< the grid's extent and cells
    double bin = 0.0;        ///< the counting sort of the particles by cell
    double pack = 0.0;       ///< the single-precision positions in cell order
    double scan = 0.0;       ///< the candidate scan
    double sort = 0.0;       ///< the pairs into canonical order
    double history = 0.0;    ///< the contact history carried to the new list (PairList::assign)
    double reference = 0.0;  ///< the reference positions of the rebuild test (VerletList)
    std::size_t builds = 0;
    /// The times of the builds since `earlier` (a copy taken then).
    [[nodiscard]] ListBuildTimes since(const ListBuildTimes& earlier) const noexcept {
        return {grid - earlier.grid, bin - earlier.bin,   pack - earlier.pack,         scan - earlier.scan,
                sort - earlier.sort, history - earlier.history, reference - earlier.reference, builds - earlier.builds};
    }
};

class CellGrid {
public:
    /// Build the half pair list of all pairs with |x_i - x_j| < r_i + r_j + skin.
    /// Cells are visited in slabs of constant z, in parallel with set_threads(T) > 1; each
    /// cell's 27 neighbours are found once per cell. The pairs are then counting-sorted by
    /// `first` and each row sorted by `second`, so the list is the same for any thread count.
    void build_pairs(const ParticleData& p, const Domain& d, double skin, PairList& list) {
        using index = PairList::index_type;
        const std::size_t n = p.size();
        if (n == 0) { list.assign({}, {}, 0); return; }
        const double cutoff = 2.0 * p.max_radius() + skin;
        const auto L = d.periods();
        const auto inv = d.inverse_periods();
        for (int a = 0; a < 3; ++a)
            if (d.periodic[a] && d.length(a) < 2.0 * cutoff)
                throw parameter_error(fmt::format(
                    "periodic length along axis {} = {:g} is outside the allowed range [2 (2 r_max + skin) = {:g}, inf)",
                    a, d.length(a), 2.0 * cutoff));
        const double t0 = seconds_now();
        setup_grid(p, d, cutoff);
        const double t1 = seconds_now();
        bin(p);
        const double t2 = seconds_now();
        // positions (wrapped into the period on periodic axes, relative to the grid's origin)
        // and radii in cell order, in single precision: the candidate loop reads them
        // sequentially (16 B per particle instead of 32) and needs one compare-and-add per
        // image; one array per coordinate, so that 16 candidates are one vector load each
        packed_.resize(n);
        exact_ = {&p, L, inv, d.lower, d.periodic, skin};
        double largest = 0.0;  // of |packed coordinate| and of the periods
        [[maybe_unused]] const int T = build_threads(n);  // (read with OpenMP only)
#pragma omp parallel for schedule(static) num_threads(T) if (T > 1) reduction(max : largest)
        for (std::size_t q = 0; q < n; ++q) {
            const std::size_t i = sorted_[q];
            const auto c = exact_.position(i);
            for (int a = 0; a < 3; ++a) largest = std::max(largest, std::abs(c[a] - origin_[a]));
            packed_.set(q, static_cast<float>(c[0] - origin_[0]), static_cast<float>(c[1] - origin_[1]),
                        static_cast<float>(c[2] - origin_[2]), static_cast<float>(p.radius[i]));
        }
        const double t3 = seconds_now();
        for (int a = 0; a < 3; ++a)
            if (d.periodic[a]) largest = std::max(largest, L[a]);
        // Bound on |e_float - e| for e = |dx|^2 - (r_i + r_j + skin)^2 near the cutoff: each
        // float coordinate, period and radius is off by at most 2^-24 of `largest` (or of the
        // cutoff); a difference of two, wrapped, by eps = 4 largest 2^-24 per axis, so |dx| by
        // sqrt(3) eps; with the roundings of the sums and squares (a few 2^-24 of cutoff^2) and
        // a factor 2 of margin. Candidates with |e_float| <= band are decided in double
        // precision from the particle arrays, exactly as with double positions: the list does
        // not depend on the single-precision copy.
        const double eps = 4.0 * largest * 0x1p-24;
        band_ = static_cast<float>(2.0 * (2.0 * cutoff * std::sqrt(3.0) * eps + 3.0 * eps * eps +
                                          16.0 * cutoff * cutoff * 0x1p-24));
        const std::size_t expected = list.size() + list.size() / 8 + 64;  // last list + 12 %
        split_cells(threads_ == 1 ? 1 : static_cast<std::size_t>(threads_) * parts_per_thread, expected);
        // half stencil (13 forward cells) unless a periodic axis has fewer than 3 cells
        bool half = true;
        for (int a = 0; a < 3; ++a) half = half && !(periodic_[a] && dims_[a] < 3);
        const unsigned mask = (d.periodic[0] ? 1u : 0u) | (d.periodic[1] ? 2u : 0u) | (d.periodic[2] ? 4u : 0u);
        dispatch_scan(half, mask, skin, L, std::make_integer_sequence<unsigned, 8>{});
        exact_.p = nullptr;  // the particles are only read during the scan
        const double t4 = seconds_now();
        // counting sort by first, then each row by second: a canonical order
        std::vector<index> first, second;
        sort_pairs(n, first, second);
        const double t5 = seconds_now();
        list.assign(std::move(first), std::move(second), n, threads_);
        const double t6 = seconds_now();
        times_.grid += t1 - t0;
        times_.bin += t2 - t1;
        times_.pack += t3 - t2;
        times_.scan += t4 - t3;
        times_.sort += t5 - t4;
        times_.history += t6 - t5;
        ++times_.builds;
        if (keep_buffers_) {
            // a first build (from an empty list) or one of another, larger particle set may
            // have left a part's buffer larger than it needs: keep at most what the next build
            // reserves for the part (its share of the list + 12 %) or a quarter more than it
            // found, whichever is larger. (Its pairs are sorted into the list: nothing to copy.)
            const std::size_t next = list.size() + list.size() / 8 + 64;
            for (std::size_t q = 0; q < found_.size(); ++q) {
                auto& f = found_[q];
                const std::size_t keep = std::max(part_reserve(q, next), f.size() + f.size() / 4 + part_spare);
                if (f.capacity() > keep) {
                    std::vector<std::pair<index, index>>().swap(f);  // NOLINT(cppcoreguidelines-slicing)
                    f.reserve(keep);
                }
            }
            return;
        }
        // release the bins and packed positions between builds (they are rebuilt from scratch)
        std::vector<index>().swap(sorted_);
        std::vector<index>().swap(cell_start_);
        packed_.release();
        for (auto& f : found_) std::vector<std::pair<index, index>>().swap(f);  // NOLINT(cppcoreguidelines-slicing)
    }

    /// Keep the bins, packed positions and candidate buffers between builds (default), or
    /// release them after each build. Kept, they hold about 43 bytes per particle; released,
    /// every build allocates them anew, and on the development VM the page faults of that
    /// memory were half the time of a rebuild (docs/performance.md). The list does not depend
    /// on it.
    void keep_buffers(bool keep) noexcept { keep_buffers_ = keep; }
    [[nodiscard]] bool keeps_buffers() const noexcept { return keep_buffers_; }

    /// Threads of the candidate loop (the list does not depend on it).
    void set_threads(int threads) {
        require_range("threads", threads, 1, bound::closed, 1024, bound::closed);
        threads_ = threads;
    }

    [[nodiscard]] std::array<std::size_t, 3> dims() const noexcept { return dims_; }
    /// Time spent in the parts of the builds so far (the reference field is the Verlet list's).
    [[nodiscard]] const ListBuildTimes& build_times() const noexcept { return times_; }
    [[nodiscard]] std::size_t memory_bytes() const noexcept {
        std::size_t b = (cell_start_.capacity() + sorted_.capacity()) * sizeof(PairList::index_type) +
                        packed_.capacity_bytes();
        for (const auto& f : found_) b += f.capacity() * sizeof(f[0]);
        return b + found_.capacity() * sizeof(Found) + part_begin_.capacity() * sizeof(std::size_t) +
               part_share_.capacity() * sizeof(double);
    }

private:
    static double seconds_now() noexcept {
        return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    }
    /// The packing's threads (one below rebuild_team_min_particles).
    [[nodiscard]] int build_threads(std::size_t n) const noexcept { return n >= rebuild_team_min_particles ? threads_ : 1; }
    /// Pairs found by one thread; a cache line of its own (no false sharing on its header).
    struct alignas(64) Found : std::vector<std::pair<PairList::index_type, PairList::index_type>> {
        std::size_t used = 0;  ///< pairs written during a scan (the vector is sized ahead)
    };

    template <unsigned... Masks>
    void dispatch_scan(bool half, unsigned mask, double skin, const std::array<double, 3>& L,
                       std::integer_sequence<unsigned, Masks...>) {
        (void)((mask == Masks && (half ? scan_all<true, Masks>(skin, L) : scan_all<false, Masks>(skin, L), true)) || ...);
    }

    /// Parts of the candidate scan per thread (on more than one thread). Each part has its
    /// own buffer of found pairs, and the threads take the parts dynamically. What a part
    /// finds does not depend on which thread scans it, so neither do the buffers' sizes: the
    /// memory held is a function of the particles and the thread count, not of the run's
    /// timing. (With one buffer per thread and slabs handed out dynamically, a build's timing
    /// decided which buffer grew: 280-301 bytes per particle at 859 grains on two threads.)
    static constexpr std::size_t parts_per_thread = 8;

    /// Split the cells (in index order: slab by slab along z) into at most `parts` ranges,
    /// part k scanning cells [part_begin_[k], part_begin_[k + 1]): one slab each when there
    /// are no more slabs than parts (the dynamic schedule's grain), else ranges of about equal
    /// modelled work. Size the parts' buffers for `expected` pairs in all, shared in
    /// proportion to the modelled work. The work of slab z is modelled from its particle
    /// count n_z and the next slab's: n_z (4.5 n_z + 9 n_(z+1)) / C candidates for C cells per
    /// slab (the half stencil's own cell, 4 cells of its slab and 9 of the next, at uniform
    /// density within a slab), plus 2 per particle; a slab is split between parts by particle
    /// count. Only the balance and the buffers' first sizes depend on the model, never the
    /// pairs found.
    void split_cells(std::size_t parts, std::size_t expected) {
        const std::size_t per_slab = dims_[0] * dims_[1], nslabs = dims_[2];
        auto slab_count = [&](std::size_t z) -> double {
            return static_cast<double>(cell_start_[(z + 1) * per_slab] - cell_start_[z * per_slab]);
        };
        auto slab_work = [&](std::size_t z) {
            const std::size_t next = z + 1 < nslabs ? z + 1 : (periodic_[2] ? 0 : nslabs);
            const double nz = slab_count(z), nnext = next < nslabs ? slab_count(next) : 0.0;
            return nz * (4.5 * nz + 9.0 * nnext) / static_cast<double>(per_slab) + 2.0 * nz;
        };
        // before[z]: the model's work of slabs [0, z)
        std::vector<double> before(nslabs + 1, 0.0);
        for (std::size_t z = 0; z < nslabs; ++z) before[z + 1] = before[z] + slab_work(z);
        const double total = before[nslabs];
        auto boundary = [&](std::size_t k) { return total * static_cast<double>(k) / static_cast<double>(parts); };
        if (parts > 1 && parts >= nslabs) parts = nslabs;
        part_begin_.assign(parts + 1, ncells_);
        part_begin_[0] = 0;
        std::size_t k = 1;
        if (parts == nslabs)
            for (; k < parts; ++k) part_begin_[k] = k * per_slab;
        for (std::size_t z = 0; z < nslabs && k < parts; ++z) {
            const double w = slab_work(z);
            // parts whose boundary lies in this slab: at the cell where the slab's particle
            // count reaches the boundary's share of its work
            for (; k < parts && before[z] + w >= boundary(k); ++k) {
                const double f = w > 0.0 ? (boundary(k) - before[z]) / w : 0.0;
                const auto first = static_cast<double>(cell_start_[z * per_slab]);
                const auto target = static_cast<PairList::index_type>(std::llround(first + f * slab_count(z)));
                const auto* b = cell_start_.data() + z * per_slab;
                const auto* c = std::lower_bound(b, b + per_slab, target);
                part_begin_[k] = std::max(part_begin_[k - 1], static_cast<std::size_t>(c - cell_start_.data()));
            }
        }
        for (; k < parts; ++k) part_begin_[k] = ncells_;
        // buffers: the expected pairs shared by work (a part's pairs are found in its cells)
        auto work_before = [&](std::size_t cell) {  // the model's work of cells [0, cell)
            const std::size_t z = cell / per_slab;
            if (z >= nslabs) return total;
            const double n = slab_count(z);
            const double f = n > 0.0 ? static_cast<double>(cell_start_[cell] - cell_start_[z * per_slab]) / n : 0.0;
            return before[z] + f * slab_work(z);
        };
        found_.resize(parts);
        part_share_.resize(parts);
        for (std::size_t q = 0; q < parts; ++q) {
            const double lo = work_before(part_begin_[q]), hi = work_before(part_begin_[q + 1]);
            part_share_[q] = total > 0.0 ? (hi - lo) / total : 1.0 / static_cast<double>(parts);
            found_[q].clear();
            found_[q].reserve(part_reserve(q, expected));
        }
    }

    /// Pairs a part's buffer holds beyond its share of the expected list (the room the AVX-512
    /// test's whole-vector stores need, store_slack, and as many again): 64 until the
    /// twenty-first session, which on two threads held 7 bytes per particle at 859 grains.
    static constexpr std::size_t part_spare = 32;
    /// The buffer size part q starts a build with, of `expected` pairs in all.
    [[nodiscard]] std::size_t part_reserve(std::size_t q, std::size_t expected) const noexcept {
        return static_cast<std::size_t>(part_share_[q] * static_cast<double>(expected)) + part_spare;
    }

    /// All cells, part by part over the threads; pairs found in part k go to found_[k].
    template <bool Half, unsigned Periodic>
    void scan_all(double skin, const std::array<double, 3>& L) {
        const auto nparts = static_cast<long long>(found_.size());
        const std::array<double, 3> h{0.5 * L[0], 0.5 * L[1], 0.5 * L[2]};
        // each part appends to its buffer, sized once here (zero-filled once per build)
        for (auto& f : found_) {
            f.resize(f.capacity());
            f.used = 0;
        }
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads_) if (threads_ > 1)
        for (long long k = 0; k < nparts; ++k) {
            const auto q = static_cast<std::size_t>(k);
            scan_cells<Half, Periodic>(part_begin_[q], part_begin_[q + 1], skin, L, h, found_[q]);
        }
        for (auto& f : found_) f.resize(f.used);  // shrinks: no reallocation
    }

    /// Pairs of room the scan keeps past a grain's candidates: the AVX-512 test stores two
    /// whole vectors of 8 pairs after the last pair it keeps (RangeTest16).
#if defined(__AVX512F__)
    static constexpr std::size_t store_slack = 16;
#else
    static constexpr std::size_t store_slack = 0;
#endif
    /// Candidate pairs of cells [cb, ce). Full stencil: particle q against the 27
    /// neighbour cells, kept when j > i. Half stencil: against the rest of its own cell and
    /// the 13 forward cells, so each pair of particles is tested once.
    template <bool Half, unsigned Periodic>
    void scan_cells(std::size_t cb, std::size_t ce, double skin, const std::array<double, 3>& L,
                    const std::array<double, 3>& h, Found& out) const {
        using index = PairList::index_type;
        using Pair = std::pair<index, index>;
        // local pointers: the appends below cannot alias them, so they stay in registers
        const index* sorted = sorted_.data();
        const float *px = packed_.x.data(), *py = packed_.y.data(), *pz = packed_.z.data(), *pr = packed_.r.data();
        const float skin_f = static_cast<float>(skin), band = band_;
        const std::array<float, 3> Lf{static_cast<float>(L[0]), static_cast<float>(L[1]), static_cast<float>(L[2])};
        const std::array<float, 3> hf{static_cast<float>(h[0]), static_cast<float>(h[1]), static_cast<float>(h[2])};
        std::size_t used = out.used;
        // room for `candidates` more pairs past `used` (rare: grow by a quarter; the buffer is kept)
        auto make_room = [&out, &used](std::size_t candidates) {
            if (used + candidates > out.size()) resize_exactly(out, std::max(out.size() + out.size() / 4, used + candidates + 64));
        };
        std::array<std::size_t, 27> nb{};
        std::array<std::pair<std::size_t, std::size_t>, 27> runs{};  // (at most 7 with the half stencil)
#if defined(__AVX512F__)
        Staged stage;  // (one per call: a part of the scan; grown to its largest cell and runs)
#endif
        // row by row (constant y and z) over the cells of [cb, ce)
        const std::size_t nx = dims_[0];
        for (std::size_t row = cb / nx; row * nx < ce; ++row) {
            const int cy = static_cast<int>(row % dims_[1]), cz = static_cast<int>(row / dims_[1]);
            const int x_end = static_cast<int>(std::min(nx, ce - row * nx));
            for (int cx = static_cast<int>(row * nx < cb ? cb - row * nx : 0); cx < x_end; ++cx) {
                const std::size_t c = static_cast<std::size_t>(cx) + nx * row;
                if (cell_start_[c] == cell_start_[c + 1]) continue;
                // neighbour cells adjacent in x are adjacent in memory: runs of them
                std::size_t nruns = 0;
                if constexpr (Half) {
                    nruns = forward_runs(cx, cy, cz, runs);
                } else {
                    const std::size_t count = neighbour_cells(cx, cy, cz, nb);
                    for (std::size_t k = 0; k < count; ++k) {
                        const std::size_t b = cell_start_[nb[k]], e = cell_start_[nb[k] + 1];
                        if (b == e) continue;
                        if (nruns > 0 && runs[nruns - 1].second == b) runs[nruns - 1].second = e;
                        else runs[nruns++] = {b, e};
                    }
                }
                const std::size_t cell_begin = cell_start_[c], cell_end = cell_start_[c + 1];
                std::size_t in_runs = 0;
                for (std::size_t k = 0; k < nruns; ++k) in_runs += runs[k].second - runs[k].first;
#if defined(__AVX512F__)
                if constexpr (Half) {
                    // the cell's grains, then its forward runs' grains, staged in one range:
                    // the t-th grain of the cell is tested against staged [t + 1, staged end),
                    // one or two vectors (about 16 candidates at the chute's density) instead
                    // of a call per run of cells, each with a partial vector (a whole build
                    // 1.17 -> 0.99 ms on the shared state, micro_neighbour_build; with
                    // forward_runs 0.71 ms). 16 candidates per vector, the scalar test's
                    // operations in its order (no contraction: -ffp-contract=off): the same pairs
                    const std::size_t m = cell_end - cell_begin, staged = m + in_runs;
                    stage.fit(staged);
                    stage.copy(0, cell_begin, cell_end, sorted, px, py, pz, pr);
                    for (std::size_t k = 0, at = m; k < nruns; at += runs[k].second - runs[k].first, ++k)
                        stage.copy(at, runs[k].first, runs[k].second, sorted, px, py, pz, pr);
                    for (std::size_t t = 0; t < m; ++t) {
                        make_room(staged - t - 1 + store_slack);  // every candidate may be kept; whole-vector stores
                        const std::size_t q = cell_begin + t;
                        const RangeTest16<Periodic> t16{stage.index.data(), stage.x.data(), stage.y.data(), stage.z.data(),
                                                        stage.r.data(), sorted[q], px[q], py[q], pz[q], pr[q] + skin_f,
                                                        Lf, hf, band};
                        used = static_cast<std::size_t>(t16(t + 1, staged, out.data() + used, exact_) - out.data());
                    }
                    continue;
                }
#endif
                for (std::size_t q = cell_begin; q < cell_end; ++q) {
                    // room for every candidate of q: each is written, and kept (o advances) if near;
                    // the vector test also writes whole vectors of 8 pairs past its last kept one
                    make_room(in_runs + (Half ? cell_end - q - 1 : 0) + store_slack);
                    Pair* o = out.data() + used;
                    const index i = sorted[q];
                    const float xi = px[q], yi = py[q], zi = pz[q];
                    const float ri = pr[q] + skin_f;
                    auto test = [&](std::size_t q2) {
                        const index j = sorted[q2];
                        const float dx = wrapped_difference<(Periodic & 1u) != 0>(xi - px[q2], Lf[0], hf[0]);
                        const float dy = wrapped_difference<(Periodic & 2u) != 0>(yi - py[q2], Lf[1], hf[1]);
                        const float dz = wrapped_difference<(Periodic & 4u) != 0>(zi - pz[q2], Lf[2], hf[2]);
                        const float rc = ri + pr[q2];
                        const float e = dx * dx + dy * dy + dz * dz - rc * rc;
                        bool near = e < 0.0f;
                        if (std::abs(e) <= band) [[unlikely]]
                            near = exact_.near<Periodic>(i, j);
                        // branch-free append: about one candidate in eight is kept
                        if constexpr (Half) {
                            *o = {std::min(i, j), std::max(i, j)};
                            o += near ? 1 : 0;
                        } else {
                            *o = {i, j};  // half of the candidates have j < i
                            o += ((j > i) & near) ? 1 : 0;
                        }
                    };
                    if constexpr (Half)
                        for (std::size_t q2 = q + 1; q2 < cell_end; ++q2) test(q2);
                    for (std::size_t k = 0; k < nruns; ++k)
                        for (std::size_t q2 = runs[k].first; q2 < runs[k].second; ++q2) test(q2);
                    used = static_cast<std::size_t>(o - out.data());
                }
            }
        }
        out.used = used;
    }

    /// The candidate pairs of found_ as a list in canonical order: rows by `first`, each row by
    /// `second`. A counting sort over the rows, split into one range of rows per thread: each
    /// thread reads every buffer and keeps the pairs of its rows (no per-thread histograms).
    void sort_pairs(std::size_t n, std::vector<PairList::index_type>& first, std::vector<PairList::index_type>& second) {
        using index = PairList::index_type;
        std::size_t np = 0;
        for (const auto& f : found_) np += f.size();
        first.resize(np);
        second.resize(np);
        // row[i + 1]: pairs of row i, then (prefix) the end of row i; the scatter counts it down
        // to the start of row i, so row i is [row[i + 1], row[i + 2]) with row[n + 1] = np
        std::vector<index> row(n + 2, 0);
        row[n + 1] = static_cast<index>(np);
        [[maybe_unused]] const int T = np > 8192 ? threads_ : 1;  // read with OpenMP only
        std::vector<std::size_t> row_total(static_cast<std::size_t>(T), 0);  // pairs of each thread's rows
#pragma omp parallel num_threads(T) if (T > 1)
        {
            const auto [t, nt] = thread_in_team();
            const auto rows = team_share(n, t, nt);  // (not a structured binding: the lambda captures it)
            const std::size_t rb = rows.first, re = rows.second;
            auto mine = [rb, re](index i) { return static_cast<std::size_t>(i) - rb < re - rb; };  // unsigned: one compare
            for (const auto& f : found_)
                for (const auto& [i, j] : f)
                    if (mine(i)) ++row[i + 1];
            // the prefix sum over the rows: each thread over its own, then the totals before it
            std::size_t mine_total = 0;
            for (std::size_t i = rb; i < re; ++i) row[i + 1] = static_cast<index>(mine_total += row[i + 1]);
            row_total[t] = mine_total;
#pragma omp barrier
            std::size_t before = 0;
            for (std::size_t u = 0; u < t; ++u) before += row_total[u];
            for (std::size_t i = rb; i < re; ++i) row[i + 1] += static_cast<index>(before);
#pragma omp barrier
            for (const auto& f : found_)
                for (const auto& [i, j] : f)
                    if (mine(i)) second[--row[i + 1]] = j;
#pragma omp barrier
            for (std::size_t i = rb; i < re; ++i) {
                const std::size_t b = row[i + 1], e = row[i + 2];
                std::fill(first.begin() + static_cast<std::ptrdiff_t>(b), first.begin() + static_cast<std::ptrdiff_t>(e),
                          static_cast<index>(i));
                // insertion sort: a row holds a few pairs (2 on average in the chute)
                for (std::size_t k = b + 1; k < e; ++k) {
                    const index v = second[k];
                    std::size_t m = k;
                    for (; m > b && second[m - 1] > v; --m) second[m] = second[m - 1];
                    second[m] = v;
                }
            }
        }
    }

    /// The half stencil's 13 forward neighbours of cell (cx, cy, cz) ((dz, dy, dx) after
    /// (0, 0, 0) in lexicographic order) as runs of cells adjacent in x, which are adjacent in
    /// the bins: dx = +1 in its own row, dx = -1 .. 1 in row dy = +1 of its slab and in the three
    /// rows dy = -1 .. 1 of the next slab; a run that wraps a periodic x is split in two. Only
    /// for grids with >= 3 cells on periodic axes (each cell once). Empty runs are kept (the
    /// chute has about one grain per cell; the cell-by-cell merge this replaces tested each of
    /// the 13 cells for grains).
    [[gnu::always_inline]] std::size_t forward_runs(int cx, int cy, int cz,
                                                    std::array<std::pair<std::size_t, std::size_t>, 27>& runs) const noexcept {
        const int nx = static_cast<int>(dims_[0]), ny = static_cast<int>(dims_[1]), nz = static_cast<int>(dims_[2]);
        const PairList::index_type* start = cell_start_.data();
        std::size_t count = 0;
        auto push = [&](std::size_t first_cell, std::size_t end_cell) {
            runs[count++] = {start[first_cell], start[end_cell]};
        };
        // cells cx + from .. cx + 1 of row (y, z)
        auto x_run = [&](int y, int z, int from) __attribute__((always_inline)) {
            const auto base = static_cast<std::size_t>(nx) *
                              (static_cast<std::size_t>(y) + static_cast<std::size_t>(ny) * static_cast<std::size_t>(z));
            int lo = cx + from, hi = cx + 1;
            if (periodic_[0]) {
                if (lo < 0) { push(base + static_cast<std::size_t>(nx - 1), base + static_cast<std::size_t>(nx)); lo = 0; }
                if (hi >= nx) { push(base, base + 1); hi = nx - 1; }
            } else {
                lo = std::max(lo, 0);
                hi = std::min(hi, nx - 1);
            }
            if (lo <= hi) push(base + static_cast<std::size_t>(lo), base + static_cast<std::size_t>(hi) + 1);
        };
        // a neighbouring row's index along a y or z of n cells: wrapped, or -1 outside
        auto along = [](int k, int n, bool periodic) { return periodic ? (k + n) % n : (k < n ? k : -1); };
        x_run(cy, cz, 1);
        if (const int y = along(cy + 1, ny, periodic_[1]); y >= 0) x_run(y, cz, -1);
        if (const int z = along(cz + 1, nz, periodic_[2]); z >= 0)
            for (int dy = -1; dy <= 1; ++dy)
                if (const int y = along(cy + dy, ny, periodic_[1]); y >= 0) x_run(y, z, -1);
        return count;
    }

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
                // (a reduction the compiler vectorises; std::minmax_element compares one by one)
                const double* c = coord[a]->data();
                double lo = c[0], hi = c[0];
#pragma omp simd reduction(min : lo) reduction(max : hi)
                for (std::size_t i = 0; i < n; ++i) {
                    lo = min_of(lo, c[i]);
                    hi = max_of(hi, c[i]);
                }
                origin_[a] = lo;
                extent_[a] = std::max(hi - lo, cutoff);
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
            // only periodic axes left to coarsen (their cells must stay >= the cutoff): stop;
            // a long periodic axis with few particles keeps its cells
            if (periodic_[a] || dims_[a] == 1) break;
            total /= dims_[a];
            dims_[a] = std::max<std::size_t>(1, dims_[a] / 2);
            total *= dims_[a];
        }
        for (int a = 0; a < 3; ++a) inv_cell_[a] = static_cast<double>(dims_[a]) / extent_[a];
        ncells_ = total;
    }

    /// The cell of particle i (the particle's position, wrapped on periodic axes).
    [[nodiscard]] std::size_t cell_of(const ParticleData& p, std::size_t i) const noexcept {
        std::size_t idx[3];
        const double c[3] = {p.x[i], p.y[i], p.z[i]};
        for (int a = 0; a < 3; ++a) {
            double u = (c[a] - origin_[a]) * inv_cell_[a];
            if (periodic_[a]) u -= static_cast<double>(dims_[a]) * std::floor(u / static_cast<double>(dims_[a]));
            const auto k = static_cast<long long>(u);
            idx[a] = static_cast<std::size_t>(std::clamp<long long>(k, 0, static_cast<long long>(dims_[a]) - 1));
        }
        return idx[0] + dims_[0] * (idx[1] + dims_[1] * idx[2]);
    }

    /// Counting sort of the particles by cell: sorted_ in cell order, cell c holding
    /// sorted_[cell_start_[c], cell_start_[c + 1]). Each particle's cell is computed once, into
    /// a buffer that lives only during the sort (4 bytes per particle). One thread: two threaded
    /// versions were slower on two threads at 9 167 grains with the vCPUs on two L3 caches
    /// (each thread counting and placing a range of the particles with its own counts per
    /// cell: 73 us per build against 63; each placing the particles of a range of cells, reading
    /// every particle's cell: 85 us; twenty-first session, docs/performance.md): both threads
    /// write or read every line of sorted_ or of the cells, half of them last written by the
    /// other core.
    void bin(const ParticleData& p) {
        using index = PairList::index_type;
        const std::size_t n = p.size();
        std::vector<index> cell(n);
        for (std::size_t i = 0; i < n; ++i) cell[i] = static_cast<index>(cell_of(p, i));
        cell_start_.assign(ncells_ + 1, 0);
        for (std::size_t i = 0; i < n; ++i) ++cell_start_[cell[i] + 1];
        for (std::size_t c = 0; c < ncells_; ++c) cell_start_[c + 1] += cell_start_[c];
        sorted_.resize(n);
        // cell_start_[c] is the cursor of cell c while placing: it ends at the start of cell
        // c + 1, so the starts are shifted back by one afterwards
        for (std::size_t i = 0; i < n; ++i) sorted_[cell_start_[cell[i]]++] = static_cast<index>(i);
        for (std::size_t c = ncells_; c > 0; --c) cell_start_[c] = cell_start_[c - 1];
        cell_start_[0] = 0;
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
                        if (periodic_[a] && dim >= 3) k += k < 0 ? dim : (k >= dim ? -dim : 0);
                        idx[a] = static_cast<std::size_t>(k);
                    }
                    out[count++] = idx[0] + dims_[0] * (idx[1] + dims_[1] * idx[2]);
                }
        return count;
    }

    /// The candidate test in double precision from the particle arrays: |x_i - x_j| <
    /// r_i + r_j + skin with the positions wrapped into the period (as the list is defined).
    struct ExactTest {
        const ParticleData* p = nullptr;
        std::array<double, 3> period{}, inverse_period{}, lower{};
        std::array<bool, 3> periodic{};
        double skin = 0.0;
        [[nodiscard]] std::array<double, 3> position(std::size_t i) const noexcept {
            std::array<double, 3> c{p->x[i], p->y[i], p->z[i]};
            for (int a = 0; a < 3; ++a)
                if (periodic[a]) c[a] -= period[a] * std::floor((c[a] - lower[a]) * inverse_period[a]);
            return c;
        }
        template <unsigned Periodic>
        [[nodiscard]] bool near(std::size_t i, std::size_t j) const noexcept {
            const auto ci = position(i), cj = position(j);
            const double dx = wrapped_difference<(Periodic & 1u) != 0>(ci[0] - cj[0], period[0], 0.5 * period[0]);
            const double dy = wrapped_difference<(Periodic & 2u) != 0>(ci[1] - cj[1], period[1], 0.5 * period[1]);
            const double dz = wrapped_difference<(Periodic & 4u) != 0>(ci[2] - cj[2], period[2], 0.5 * period[2]);
            const double rc = (p->radius[i] + skin) + p->radius[j];
            return dx * dx + dy * dy + dz * dz < rc * rc;
        }
    };

#if defined(__AVX512F__)
    /// The first min(left, 16) lanes of a 16-lane vector.
    static __mmask16 first_lanes(std::size_t left) noexcept {
        return static_cast<__mmask16>(left >= 16 ? 0xFFFFu : (1u << left) - 1u);
    }
    /// A cell's grains and its forward runs' grains copied into one range (scan_cells):
    /// indices, packed positions and radii, the same floats as the packed arrays.
    struct Staged {
        std::vector<PairList::index_type> index;
        std::vector<float> x, y, z, r;
        void fit(std::size_t n) {  // (masked loads and stores: no room past n needed)
            if (index.size() >= n) return;
            n += 64;
            index.resize(n); x.resize(n); y.resize(n); z.resize(n); r.resize(n);
        }
        /// Copy [b, e) of the packed arrays to `at` on: masked 16-lane moves (runs are a few
        /// grains; std::copy_n's calls cost more than the test)
        void copy(std::size_t at, std::size_t b, std::size_t e, const PairList::index_type* sorted, const float* px,
                  const float* py, const float* pz, const float* pr) noexcept {
            for (; b < e; b += 16, at += 16) {
                const __mmask16 m = first_lanes(e - b);
                _mm512_mask_storeu_epi32(index.data() + at, m, _mm512_maskz_loadu_epi32(m, sorted + b));
                _mm512_mask_storeu_ps(x.data() + at, m, _mm512_maskz_loadu_ps(m, px + b));
                _mm512_mask_storeu_ps(y.data() + at, m, _mm512_maskz_loadu_ps(m, py + b));
                _mm512_mask_storeu_ps(z.data() + at, m, _mm512_maskz_loadu_ps(m, pz + b));
                _mm512_mask_storeu_ps(r.data() + at, m, _mm512_maskz_loadu_ps(m, pr + b));
            }
        }
    };
    /// The half stencil's candidate test of grain q (index i, packed position xi, yi, zi,
    /// radius + skin ri) against the candidates [b, e) of the packed arrays, 16 per AVX-512
    /// vector: the same float operations as the scalar test, in the same order, and the same
    /// exact test for the candidates within the band; near pairs (min, max) are compressed
    /// to `o`. Returns the end of what was written.
    template <unsigned Periodic>
    struct RangeTest16 {
        using index = PairList::index_type;
        using Pair = std::pair<index, index>;
        const index* sorted;
        const float *px, *py, *pz, *pr;
        index i;
        float xi, yi, zi, ri;
        std::array<float, 3> period, half;
        float band;
        template <bool P>
        static __m512 wrap(__m512 d, __m512 L, __m512 h) noexcept {
            if constexpr (P) {  // d -= d > h ? L : 0; d += d < -h ? L : 0 (wrapped_difference)
                d = _mm512_mask_sub_ps(d, _mm512_cmp_ps_mask(d, h, _CMP_GT_OQ), d, L);
                d = _mm512_mask_add_ps(d, _mm512_cmp_ps_mask(d, _mm512_sub_ps(_mm512_setzero_ps(), h), _CMP_LT_OQ), d, L);
            }
            return d;
        }
        Pair* operator()(std::size_t b, std::size_t e, Pair* o, const ExactTest& exact) const noexcept {
            const __m512 vx = _mm512_set1_ps(xi), vy = _mm512_set1_ps(yi), vz = _mm512_set1_ps(zi), vr = _mm512_set1_ps(ri);
            const __m512 Lx = _mm512_set1_ps(period[0]), Ly = _mm512_set1_ps(period[1]), Lz = _mm512_set1_ps(period[2]);
            const __m512 hx = _mm512_set1_ps(half[0]), hy = _mm512_set1_ps(half[1]), hz = _mm512_set1_ps(half[2]);
            const __m512 vband = _mm512_set1_ps(band);
            const __m512i vi = _mm512_set1_epi32(static_cast<int>(i));
            for (std::size_t s = b; s < e; s += 16) {
                const __mmask16 m = first_lanes(e - s);
                const __m512 dx = wrap<(Periodic & 1u) != 0>(_mm512_sub_ps(vx, _mm512_maskz_loadu_ps(m, px + s)), Lx, hx);
                const __m512 dy = wrap<(Periodic & 2u) != 0>(_mm512_sub_ps(vy, _mm512_maskz_loadu_ps(m, py + s)), Ly, hy);
                const __m512 dz = wrap<(Periodic & 4u) != 0>(_mm512_sub_ps(vz, _mm512_maskz_loadu_ps(m, pz + s)), Lz, hz);
                const __m512 rc = _mm512_add_ps(vr, _mm512_maskz_loadu_ps(m, pr + s));
                const __m512 d2 = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)), _mm512_mul_ps(dz, dz));
                const __m512 ev = _mm512_sub_ps(d2, _mm512_mul_ps(rc, rc));
                auto near = static_cast<unsigned>(_mm512_mask_cmp_ps_mask(m, ev, _mm512_setzero_ps(), _CMP_LT_OQ));
                const __m512 absev = _mm512_abs_ps(ev);
                auto edge = static_cast<unsigned>(_mm512_mask_cmp_ps_mask(m, absev, vband, _CMP_LE_OQ));
                const __m512i vj = _mm512_maskz_loadu_epi32(m, sorted + s);
                while (edge != 0) [[unlikely]] {  // within the band: the exact test decides
                    const unsigned lane = static_cast<unsigned>(__builtin_ctz(edge));
                    edge &= edge - 1u;
                    const bool exact_near = exact.near<Periodic>(i, sorted[s + lane]);
                    near = exact_near ? (near | (1u << lane)) : (near & ~(1u << lane));
                }
                // (the maskz_ forms throughout: GCC 12's unmasked forms start from an
                // "undefined" vector and warn -Wmaybe-uninitialized wherever they are inlined)
                constexpr auto all = static_cast<__mmask16>(0xFFFFu);
                const __m512i lo = _mm512_maskz_min_epu32(all, vi, vj), hi = _mm512_maskz_max_epu32(all, vi, vj);
                // pairs {first = lo, second = hi} as 64-bit lanes (lo in the low half): the
                // interleave within each 128-bit lane takes candidates 0, 1, 4, 5, 8, 9, 12, 13
                // (p0) and 2, 3, 6, 7, 10, 11, 14, 15 (p1); the list is sorted afterwards, so
                // the order in which pairs are found does not matter
                const __m512i p0 = _mm512_maskz_unpacklo_epi32(all, lo, hi);
                const __m512i p1 = _mm512_maskz_unpackhi_epi32(all, lo, hi);
                const auto n0 = static_cast<__mmask8>((near & 0x3u) | ((near >> 2) & 0xCu) | ((near >> 4) & 0x30u) |
                                                      ((near >> 6) & 0xC0u));
                const auto n1 = static_cast<__mmask8>(((near >> 2) & 0x3u) | ((near >> 4) & 0xCu) | ((near >> 6) & 0x30u) |
                                                      ((near >> 8) & 0xC0u));
                // compressed in registers and stored whole (the scan keeps room for 16 more
                // pairs, store_slack): a compress with a memory operand is microcoded on AMD
                // Zen 4, where a whole build took 1.6-2.4x as long with it (micro_neighbour_build,
                // sixteenth session, docs/performance.md)
                _mm512_storeu_si512(o, _mm512_maskz_compress_epi64(n0, p0));
                o += __builtin_popcount(n0);
                _mm512_storeu_si512(o, _mm512_maskz_compress_epi64(n1, p1));
                o += __builtin_popcount(n1);
            }
            return o;
        }
    };
#endif

    std::array<std::size_t, 3> dims_{1, 1, 1};
    std::array<double, 3> origin_{}, extent_{}, inv_cell_{};
    std::array<bool, 3> periodic_{};
    std::size_t ncells_ = 1;
    /// Positions relative to origin_ and radii [D] in cell order, single precision, one array
    /// per coordinate.
    struct Packed {
        std::vector<float> x, y, z, r;
        void resize(std::size_t n) { x.resize(n); y.resize(n); z.resize(n); r.resize(n); }
        void set(std::size_t q, float px, float py, float pz, float pr) noexcept {
            x[q] = px; y[q] = py; z[q] = pz; r[q] = pr;
        }
        void release() {
            for (auto* v : {&x, &y, &z, &r}) std::vector<float>().swap(*v);
        }
        [[nodiscard]] std::size_t capacity_bytes() const noexcept {
            return (x.capacity() + y.capacity() + z.capacity() + r.capacity()) * sizeof(float);
        }
    };
    ExactTest exact_;
    float band_ = 0.0f;  ///< candidates with |e_float| <= band_ are tested in double precision
    int threads_ = 1;
    bool keep_buffers_ = true;
    ListBuildTimes times_;
    std::vector<PairList::index_type> cell_start_, sorted_;
    Packed packed_;
    std::vector<Found> found_;  ///< the pairs found in each part of the scan
    std::vector<std::size_t> part_begin_;  ///< part k scans cells [part_begin_[k], part_begin_[k + 1])
    std::vector<double> part_share_;       ///< part k's share of the modelled work
};

} // namespace granular
