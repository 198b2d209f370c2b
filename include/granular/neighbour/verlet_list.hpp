#pragma once
// Verlet list: pairs within r_i + r_j + skin, built with linked cells, rebuilt only when
// some particle has moved more than skin/2 since the last build (then no pair can have
// closed the skin unseen). Displacements use the minimum image on periodic axes.
//
// Moving frame: a distance |x_i - x_j| (minimum image) changes by at most |D_i - U| + |D_j - U|
// for ANY common shift U along the periodic axes (D = displacement since the build), and such a
// shift changes no distance to a wall normal to another axis. So the test uses
// max_i |D_i - U| <= skin/2 with U the displacement of the flow. The simulator allows the shift
// only on periodic axes that no wall is normal to (allow_frame_shift); a list used on its own
// shifts on every periodic axis. In a chute flowing at 9.5 sqrt(gD) with grains from 1.7 to
// 12 sqrt(gD), U removes the mean advection and the list lives about twice as long. U is
// estimated from a fixed sample of grains (every 61st: the midrange of their displacements,
// extrapolated by one step); it only decides how often the list is rebuilt, never whether a
// pair is missed.
#include <algorithm>
#include <array>
#include <chrono>
#include <limits>
#include <cmath>
#include <vector>

#include "granular/neighbour/cell_grid.hpp"
#include "granular/neighbour/concepts.hpp"
#include "granular/select.hpp"
#include "granular/thread_team.hpp"

namespace granular {

/// Default Verlet skin [D]. Measured on the shared 35-degree chute state (docs/performance.md):
/// against LAMMPS's granular default of 0.1 D, 0.03 D gave 1.06-1.17x the steps per second on
/// one thread and 1.1x on two in paired runs of the early sessions (34 % fewer list pairs, a
/// rebuild every ~125 steps instead of ~360). Since the near list and the faster rebuilds of
/// later sessions, 0.05 D (a rebuild every ~215 steps, 19 % more list pairs) is faster than
/// 0.03 D: paired 1.016x on one thread and 1.024x on two at 9 167 grains, 1.036-1.050x at
/// 1 146 and 1.020-1.047x at 146 672 (Zen 5 VM, twenty-first session); 0.06-0.08 D were within
/// a per cent of it. The trajectory does not depend on the skin (the contact set and the
/// summation order do not; tested), so neither does a run's fingerprint (result_fingerprint).
inline constexpr double default_verlet_skin = 0.05;

class VerletList {
    static constexpr double inf = std::numeric_limits<double>::infinity();

public:
    /// skin [D] in (0, 5]: beyond a few diameters the list grows like the cube of the skin
    explicit VerletList(double skin = default_verlet_skin) : skin_(skin) {
        require_range("skin", skin, 0.0, bound::open, 5.0, bound::closed);
    }

    bool update(const ParticleData& p, const Domain& d, PairList& list) {
        return update(p, d, list, moved_beyond_half_skin(p, d, 0, p.size()));
    }
    /// As update(), with the displacement test already done by the caller (fused into its own
    /// pass over the particles): `moved` = moved_beyond_half_skin over all particles.
    bool update(const ParticleData& p, const Domain& d, PairList& list, bool moved) {
        if (!stale_ && p.size() == x0_.size() && !moved) {
            keep(p, d);
            return false;
        }
        grid_.build_pairs(p, d, skin_, list);
        const auto t0 = std::chrono::steady_clock::now();
        store_reference(p);
        reference_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        reset_frame();
        stale_ = false;
        ++rebuilds_;
        return true;
    }
    /// update() when no particle moved beyond skin/2 and the list is current (the caller
    /// knows, from moved_beyond_half_skin over all particles): the list stays, the frame
    /// estimate follows the flow. Never rebuilds, never throws.
    /// (Without a reference for p, nothing to follow: the next update rebuilds.)
    void keep(const ParticleData& p, const Domain& d) noexcept {
        if (!has_reference(p)) return;
        FrameSample sample;
        sample_range(p, d, 0, p.size(), sample);
        keep(sample, d);
    }
    /// The frame estimate's sample (every sample_stride-th particle: index i = 0 mod the
    /// stride) of particles [b, e): per axis the smallest and largest deviation from the shift
    /// in use. Samples of disjoint ranges merge, in any order, into the sample of their union
    /// (a threaded or cache-blocked pass samples each range while it is in cache).
    struct FrameSample {
        std::array<double, 3> lo{inf, inf, inf}, hi{-inf, -inf, -inf};
        void merge(const FrameSample& o) noexcept {
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], o.lo[a]);
                hi[a] = std::max(hi[a], o.hi[a]);
            }
        }
    };
    /// Every this many particles enter the shift estimate; prime, so that the sample does not
    /// alias with the period of the spatial sort.
    static constexpr std::size_t sample_stride = 61;
    /// Needs the reference (has_reference(p)) and b <= e <= p.size().
    void sample_frame(const ParticleData& p, const Domain& d, std::size_t b, std::size_t e,
                      FrameSample& sample) const {
        if (!has_reference(p))
            throw parameter_error(fmt::format(
                "sample_frame: the list has no reference for these {} particles (build or update it first)", p.size()));
        if (b > e || e > p.size())
            throw parameter_error(fmt::format("sample_frame: range [b, e) = [{}, {}) is outside the allowed range "
                                              "b <= e <= {} (the particles)",
                                              b, e, p.size()));
        sample_range(p, d, b, e, sample);
    }
    /// sample_frame without its checks, for passes that cannot throw: the caller guarantees
    /// has_reference(p) and b <= e <= p.size().
    void sample_range(const ParticleData& p, const Domain& d, std::size_t b, std::size_t e,
                      FrameSample& sample) const noexcept {
        const auto L = d.periods();
        const std::vector<double>* coord[3] = {&p.x, &p.y, &p.z};
        const std::vector<float>* ref[3] = {&x0_, &y0_, &z0_};
        const std::size_t start = (b + sample_stride - 1) / sample_stride * sample_stride;
        for (int a = 0; a < 3; ++a) {
            if (!d.periodic[a] || !shift_allowed_[a]) continue;
            double lo = sample.lo[a], hi = sample.hi[a];
            const double* x = coord[a]->data();
            const float* x0 = ref[a]->data();
            for (std::size_t i = start; i < e; i += sample_stride) {
                const double dev =
                    wrapped_difference<true>(x[i] - static_cast<double>(x0[i]) - shift_[a], L[a], 0.5 * L[a]);
                lo = std::min(lo, dev);
                hi = std::max(hi, dev);
            }
            sample.lo[a] = lo;
            sample.hi[a] = hi;
        }
    }
    /// keep() from the merged sample of every particle (sample_frame over ranges that cover
    /// them all, taken at the positions keep() would read; the shift unchanged since). Shift
    /// for the next test: per periodic axis, the displacement of the flow now (the shift this
    /// step's test used, corrected by the midrange of the sampled deviations from it),
    /// extrapolated by one step. The flow's displacement is kept unwrapped (the deviations are
    /// small, so a drift past L/2 is followed); the test gets it wrapped.
    void keep(const FrameSample& sample, const Domain& d) noexcept {
        const auto L = d.periods();
        for (int a = 0; a < 3; ++a) {
            if (!d.periodic[a] || !shift_allowed_[a] || !(sample.lo[a] <= sample.hi[a])) continue;  // (no sample)
            const double now = predicted_[a] + 0.5 * (sample.lo[a] + sample.hi[a]);
            predicted_[a] = 2.0 * now - last_[a];
            last_[a] = now;
            shift_[a] = predicted_[a] - L[a] * std::nearbyint(predicted_[a] / L[a]);  // |U| <= L/2
        }
    }
    /// The frame shift U [D] the next rebuild test subtracts (zero on non-periodic axes).
    [[nodiscard]] const std::array<double, 3>& frame_shift() const noexcept { return shift_; }
    /// Axes along which the test may use a frame shift (it also needs the axis periodic). A
    /// wall normal to an axis forbids it: the wall's contact candidates need the grains'
    /// displacements relative to the wall.
    void allow_frame_shift(const std::array<bool, 3>& axes) noexcept {
        shift_allowed_ = axes;
        reset_frame();
        stale_ = true;
    }
    [[nodiscard]] const std::array<bool, 3>& frame_shift_allowed() const noexcept { return shift_allowed_; }
    void invalidate() noexcept { stale_ = true; }
    [[nodiscard]] std::size_t rebuild_count() const noexcept { return rebuilds_; }
    [[nodiscard]] double skin() const noexcept { return skin_; }
    [[nodiscard]] const CellGrid& grid() const noexcept { return grid_; }
    [[nodiscard]] std::size_t memory_bytes() const noexcept {
        return (x0_.capacity() + y0_.capacity() + z0_.capacity()) * sizeof(float) + grid_.memory_bytes();
    }

    void set_threads(int threads) {
        grid_.set_threads(threads);
        threads_ = threads;
    }
    /// Time spent in the parts of the rebuilds so far (profiles).
    [[nodiscard]] ListBuildTimes build_times() const noexcept {
        ListBuildTimes t = grid_.build_times();
        t.reference = reference_seconds_;
        return t;
    }
    /// Keep the cell list's build buffers between rebuilds (default; faster) or release them
    /// (about 43 bytes per particle less between rebuilds); see CellGrid::keep_buffers.
    void keep_rebuild_buffers(bool keep) noexcept { grid_.keep_buffers(keep); }

    /// Has some particle of [b, e) moved more than skin/2 since the last build? (Also true
    /// when the list is stale or was built for another number of particles.)
    [[nodiscard]] bool moved_beyond_half_skin(const ParticleData& p, const Domain& d, std::size_t b,
                                              std::size_t e) const noexcept {
        return beyond_half_skin(max_displacement2(p, d, b, e));
    }

    /// What the rebuild test reads, for a loop that measures each grain's displacement while
    /// the grain is in registers (the simulator's fused begin pass): (i, x, y, z) -> the squared
    /// displacement of grain i, now at (x, y, z), since the build, frame shift removed.
    struct Displacements {
        const float *x0, *y0, *z0;
        double ux, uy, uz;              ///< frame shift (0 on non-periodic axes)
        double Lx, Ly, Lz, hx, hy, hz;  ///< periods and half periods (infinite on non-periodic axes)
        [[nodiscard, gnu::always_inline]] double operator()(std::size_t i, double x, double y, double z) const noexcept {
            // minimum image on periodic axes; with an infinite period the difference stays
            // as it is (no branch on the axis, so that the loops vectorise)
            const double dx = wrapped_difference<true>(x - static_cast<double>(x0[i]) - ux, Lx, hx),
                         dy = wrapped_difference<true>(y - static_cast<double>(y0[i]) - uy, Ly, hy),
                         dz = wrapped_difference<true>(z - static_cast<double>(z0[i]) - uz, Lz, hz);
            return dx * dx + dy * dy + dz * dz;
        }
    };
    /// Is there a reference to measure from? (Not when the list is stale or was built for
    /// another number of particles: then every displacement counts as infinite.)
    [[nodiscard]] bool has_reference(const ParticleData& p) const noexcept { return !stale_ && p.size() == x0_.size(); }
    /// The displacement measure of the rebuild test (valid while has_reference(p)).
    [[nodiscard, gnu::always_inline]] Displacements displacements(const Domain& d) const noexcept {
        // positions on periodic axes are wrapped into one period, so |x - x0| < L
        const auto L = d.periods();
        constexpr double inf = std::numeric_limits<double>::infinity();
        std::array<double, 3> period{inf, inf, inf};
        for (int a = 0; a < 3; ++a)
            if (d.periodic[a]) period[a] = L[a];
        return {x0_.data(), y0_.data(), z0_.data(), shift_[0], shift_[1], shift_[2], period[0], period[1], period[2],
                0.5 * period[0], 0.5 * period[1], 0.5 * period[2]};
    }
    /// Largest squared displacement (frame shift removed) over [b, e) since the build, as the
    /// rebuild test computes it; infinite when the list is stale or built for other particles.
    [[nodiscard]] double max_displacement2(const ParticleData& p, const Domain& d, std::size_t b,
                                           std::size_t e) const noexcept {
        if (!has_reference(p)) return std::numeric_limits<double>::infinity();
        const Displacements moved = displacements(d);
        double max2 = 0.0;
        const double *x = p.x.data(), *y = p.y.data(), *z = p.z.data();
#pragma omp simd reduction(max : max2)
        for (std::size_t i = b; i < e; ++i) max2 = max_of(max2, moved(i, x[i], y[i], z[i]));
        return max2;
    }
    /// Does a largest squared displacement `max2` (max_displacement2 over all particles) call
    /// for a rebuild?
    [[nodiscard]] bool beyond_half_skin(double max2) const noexcept { return !(max2 <= limit2_); }
    /// A rebuild test one step ahead: could the next test fail if every particle, displaced by
    /// at most sqrt(max2) at the last test (with the frame shift `shift_then`), moves by at most
    /// `drift` more? The frame shift may have moved since; a margin covers the rounding of the
    /// drift. Never false when the next test would rebuild.
    [[nodiscard]] bool may_move_beyond_half_skin(double max2, double drift, const std::array<double, 3>& shift_then,
                                                 const Domain& d) const noexcept {
        if (stale_ || !(max2 <= limit2_) || !(drift < std::numeric_limits<double>::infinity())) return true;
        const auto L = d.periods();
        double du2 = 0.0;
        for (int a = 0; a < 3; ++a) {
            if (!d.periodic[a]) continue;
            const double du = wrapped_difference<true>(shift_[a] - shift_then[a], L[a], 0.5 * L[a]);
            du2 += du * du;
        }
        const double r = (std::sqrt(max2) + drift) * (1.0 + 1e-12) + std::sqrt(du2) + 1e-9;
        return r * r > limit2_;
    }

private:
    void reset_frame() noexcept { shift_ = predicted_ = last_ = {0.0, 0.0, 0.0}; }
    /// Reference positions in single precision (12 B per particle instead of 24). Rounding
    /// moves a reference by at most |x| 2^-24 per axis, so the test rebuilds when the computed
    /// displacement exceeds skin/2 - eps, eps = 2^-24 |(max|x|, max|y|, max|z|)|: it never
    /// misses a real displacement beyond skin/2. (For coordinates beyond ~10^5 D, eps nears
    /// skin/4 and the list is rebuilt every step: correct, slow.)
    void store_reference(const ParticleData& p) {
        const std::size_t n = p.size();
        x0_.resize(n);
        y0_.resize(n);
        z0_.resize(n);
        double mx = 0.0, my = 0.0, mz = 0.0;
        [[maybe_unused]] const int T = n >= rebuild_team_min_particles ? threads_ : 1;  // (read with OpenMP only)
#pragma omp parallel for schedule(static) num_threads(T) if (T > 1) reduction(max : mx, my, mz)
        for (std::size_t i = 0; i < n; ++i) {
            x0_[i] = static_cast<float>(p.x[i]);
            y0_[i] = static_cast<float>(p.y[i]);
            z0_[i] = static_cast<float>(p.z[i]);
            mx = std::max(mx, std::abs(p.x[i]));
            my = std::max(my, std::abs(p.y[i]));
            mz = std::max(mz, std::abs(p.z[i]));
        }
        const double eps = std::ldexp(std::sqrt(mx * mx + my * my + mz * mz), -24) * (1.0 + 1e-6);
        const double allowed = 0.5 * skin_ - eps;
        limit2_ = allowed > 0.25 * skin_ ? allowed * allowed : -1.0;  // -1: always rebuild
    }

    double skin_;
    double limit2_ = 0.0;
    std::array<bool, 3> shift_allowed_{true, true, true};
    std::array<double, 3> shift_{};      ///< U of the next test, wrapped into [-L/2, L/2] [D]
    std::array<double, 3> predicted_{};  ///< the same, unwrapped
    std::array<double, 3> last_{};       ///< the flow's displacement at the last update, unwrapped
    bool stale_ = true;
    std::size_t rebuilds_ = 0;
    int threads_ = 1;
    double reference_seconds_ = 0.0;  ///< in store_reference (build_times)
    CellGrid grid_;
    std::vector<float> x0_, y0_, z0_;
};

static_assert(RangedNeighbourSearch<VerletList>);
static_assert(AheadNeighbourSearch<VerletList>);
static_assert(PointwiseNeighbourSearch<VerletList>);
static_assert(SampledKeepNeighbourSearch<VerletList>);

} // namespace granular
