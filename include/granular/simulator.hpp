#pragma once
// The simulator: policies composed at compile time.
//
//   Simulator<ContactModel, NeighbourSearch, Boundary, Integrator>
//
// One step: integrator.begin_step (positions to t+dt) -> boundary.wrap -> forces
// (neighbour update, pair contacts, wall contacts, gravity) -> integrator.end_step ->
// run-time checks (NaN/Inf, particle beyond a wall). Contact history lives in the PairList
// (pairs) and in one array per wall (particle-wall contacts), both contiguous.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include <fmt/format.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "granular/boundary/concepts.hpp"
#include "granular/contact/contact_law.hpp"
#include "granular/error.hpp"
#include "granular/integrator/integrators.hpp"
#include "granular/materials.hpp"
#include "granular/neighbour/concepts.hpp"
#include "granular/neighbour/spatial_sort.hpp"
#include "granular/particles.hpp"

namespace granular {

struct SimulationOptions {
    double time_step = 2.0e-5;          ///< dt [sqrt(D/g)], paper value
    int check_every = 1;                ///< run-time checks every this many steps (0: never)
    double time_step_safety = 50.0;     ///< dt must be <= t_c / this, t_c of the stiffest contact
    /// OpenMP threads for the pair forces (1: single-pass serial loop). Results are
    /// bit-identical for every thread count: each particle sums its pairs in pair order.
    int threads = 1;
    /// Largest allowed overlap relative to the smaller radius of a pair, delta / min(r_i, r_j);
    /// beyond it the time step is too large for the impact speeds (the run stops). At the
    /// paper's k_n an impact at 10 sqrt(gD) overlaps by ~3 % of the radius.
    double max_overlap_fraction = 0.1;
    /// Kinetic-energy blow-up: the run stops when E_kin(t + dt) > growth * E_kin(t) + N m* g D.
    double kinetic_energy_growth = 2.0;
    /// Reorder particles spatially every this many steps (0: never), as LAMMPS' atom sort;
    /// this keeps the pair loop cache-friendly. Arrays are reordered (also once at
    /// construction), ids are kept: find a particle by its id, not by its input position.
    std::size_t sort_every = 1000;
};

template <ContactModel Contact, NeighbourSearch Neighbours, Boundary Bound, Integrator Integ = VelocityVerlet>
class Simulator {
public:
    using contact_model = Contact;
    using parameters = typename Contact::parameters;

    Simulator(ParticleData particles, Bound boundary, const MaterialTable& materials,
              SimulationOptions options = {}, Neighbours neighbours = Neighbours{}, Integ integrator = Integ{})
        : p_(std::move(particles)), boundary_(std::move(boundary)), tables_(materials),
          options_(options), neighbours_(std::move(neighbours)), integrator_(std::move(integrator)) {
        if (p_.species_count() > materials.species_count())
            throw parameter_error(fmt::format(
                "species = {} is outside the allowed range [0, {}] of the material table",
                p_.species_count() - 1, materials.species_count() - 1));
        require_range("check_every", options_.check_every, 0, bound::closed, 1e9, bound::closed);
        require_range("threads", options_.threads, 1, bound::closed, 1024, bound::closed);
        require_range("time_step_safety", options_.time_step_safety, 1.0, bound::closed,
                      std::numeric_limits<double>::infinity(), bound::open);
        require_range("max_overlap_fraction", options_.max_overlap_fraction, 0.0, bound::open, 1.0, bound::closed);
        require_range("kinetic_energy_growth", options_.kinetic_energy_growth, 1.0, bound::open,
                      std::numeric_limits<double>::infinity(), bound::open);
        validate_time_step(materials);
        wall_history_.assign(boundary_.walls().size(), std::vector<Vec3>(p_.size()));
        boundary_.wrap(p_);
        check_state();
        compute_forces();
        if (overlap_excess_ > 0.0) report_overlap();
        if (wall_overlap_excess_ > 0.0) report_wall_overlap();
        previous_kinetic_energy_ = kinetic_energy();
    }

    /// Advance one time step.
    void step() {
        integrator_.begin_step(p_, options_.time_step);
        boundary_.wrap(p_);
        compute_forces();
        integrator_.end_step(p_, options_.time_step);
        ++step_;
        time_ = static_cast<double>(step_) * options_.time_step + time_origin_;
        if (options_.check_every > 0 && step_ % static_cast<std::size_t>(options_.check_every) == 0) check_state();
    }
    void run(std::size_t steps) {
        for (std::size_t s = 0; s < steps; ++s) step();
    }

    [[nodiscard]] const ParticleData& particles() const noexcept { return p_; }
    /// Mutable access; call neighbours().invalidate() after moving particles by hand.
    [[nodiscard]] ParticleData& particles() noexcept { return p_; }
    [[nodiscard]] const Bound& boundary() const noexcept { return boundary_; }
    [[nodiscard]] Neighbours& neighbours() noexcept { return neighbours_; }
    [[nodiscard]] const Neighbours& neighbours() const noexcept { return neighbours_; }
    [[nodiscard]] const PairList& pairs() const noexcept { return pairs_; }
    [[nodiscard]] PairList& pairs() noexcept { return pairs_; }
    [[nodiscard]] const std::vector<std::vector<Vec3>>& wall_history() const noexcept { return wall_history_; }
    [[nodiscard]] std::vector<std::vector<Vec3>>& wall_history() noexcept { return wall_history_; }
    [[nodiscard]] const ParameterTables<Contact>& tables() const noexcept { return tables_; }
    [[nodiscard]] double time() const noexcept { return time_; }
    [[nodiscard]] std::size_t step_count() const noexcept { return step_; }
    [[nodiscard]] double time_step() const noexcept { return options_.time_step; }
    /// Particle-particle contacts (overlap > 0) at the last force evaluation.
    [[nodiscard]] std::size_t contact_count() const noexcept { return contacts_; }
    [[nodiscard]] std::size_t wall_contact_count() const noexcept { return wall_contacts_; }
    /// Smallest contact duration over the species pairs and walls present [sqrt(D/g)].
    [[nodiscard]] double shortest_contact_duration() const noexcept { return shortest_tc_; }

    /// Bytes held by the simulation state: particles, pair list and history, wall history,
    /// neighbour-search buffers and scratch arrays (capacities).
    [[nodiscard]] std::size_t memory_bytes() const noexcept {
        std::size_t b = p_.memory_bytes() + pairs_.memory_bytes();
        for (const auto& w : wall_history_) b += w.capacity() * sizeof(Vec3);
        for (const auto& w : wall_candidates_) b += w.capacity() * sizeof(std::uint32_t);
        b += (pair_force_.capacity() + pair_torque_.capacity()) * sizeof(Vec3);
        b += (incidence_start_.capacity() + incidence_.capacity() + incidence_cursor_.capacity()) * sizeof(std::uint32_t);
        b += touching_.capacity() + was_touching_.capacity();
        if constexpr (requires { neighbours_.memory_bytes(); }) b += neighbours_.memory_bytes();
        return b;
    }

    /// Set the clock (for restarts): time = origin + step * dt.
    void set_clock(std::size_t step, double time) noexcept {
        step_ = step;
        time_origin_ = time - static_cast<double>(step) * options_.time_step;
        time_ = time;
    }

    /// Recompute forces at the current state (after the state was edited by hand).
    void refresh() {
        neighbours_.invalidate();
        compute_forces();
        if (overlap_excess_ > 0.0) report_overlap();
        if (wall_overlap_excess_ > 0.0) report_wall_overlap();
        previous_kinetic_energy_ = kinetic_energy();  // the edited state is the new baseline
    }

    /// Restore a saved state exactly, for restarts: particles including the forces and torques
    /// of the last evaluation, the pair list with its history, the wall history and the clock.
    /// No force evaluation happens, so the continuation is bit-identical to an uninterrupted
    /// run (the neighbour list is rebuilt at the next step; rebuilds do not change results).
    void restore(ParticleData particles, PairList pairs, std::vector<std::vector<Vec3>> wall_history,
                 std::size_t step, double time) {
        if (wall_history.size() != boundary_.walls().size())
            throw parameter_error(fmt::format("restore: wall history for {} walls, the boundary has {}",
                                              wall_history.size(), boundary_.walls().size()));
        for (const auto& w : wall_history)
            if (w.size() != particles.size())
                throw parameter_error(fmt::format("restore: wall history for {} particles, the state has {}",
                                                  w.size(), particles.size()));
        for (std::size_t k = 0; k < pairs.size(); ++k)
            if (pairs.first[k] >= pairs.second[k] || pairs.second[k] >= particles.size())
                throw parameter_error(fmt::format("restore: pair {} = ({}, {}) is not a valid half-list pair of {} "
                                                  "particles", k, pairs.first[k], pairs.second[k], particles.size()));
        if (pairs.history.size() != pairs.size())
            throw parameter_error("restore: pair history and pair list differ in length");
        p_ = std::move(particles);
        pairs_ = std::move(pairs);
        wall_history_ = std::move(wall_history);
        set_clock(step, time);
        neighbours_.invalidate();
        incidence_start_.clear();
        wall_candidates_.clear();
        was_touching_.clear();
        previous_kinetic_energy_ = kinetic_energy();
        check_state();
    }

private:
    void validate_time_step(const MaterialTable& m) {
        const int S = m.species_count();
        std::vector<double> min_mass(static_cast<std::size_t>(S), std::numeric_limits<double>::infinity());
        for (std::size_t i = 0; i < p_.size(); ++i)
            min_mass[static_cast<std::size_t>(p_.species[i])] =
                std::min(min_mass[static_cast<std::size_t>(p_.species[i])], p_.mass[i]);
        shortest_tc_ = std::numeric_limits<double>::infinity();
        std::string which = "none";
        for (int a = 0; a < S; ++a) {
            const double ma = min_mass[static_cast<std::size_t>(a)];
            if (!std::isfinite(ma)) continue;
            for (int b = a; b < S; ++b) {
                const double mb = min_mass[static_cast<std::size_t>(b)];
                if (!std::isfinite(mb)) continue;
                const auto& mp = m.pair(a, b);
                const double tc = contact_duration(mp.normal_stiffness, mp.normal_restitution, ma * mb / (ma + mb));
                if (tc < shortest_tc_) { shortest_tc_ = tc; which = fmt::format("species {}-{}", a, b); }
            }
            if (!boundary_.walls().empty()) {
                const auto& mw = m.wall(a);
                const double tc = contact_duration(mw.normal_stiffness, mw.normal_restitution, ma);
                if (tc < shortest_tc_) { shortest_tc_ = tc; which = fmt::format("species {}-wall", a); }
            }
        }
        const double limit = shortest_tc_ / options_.time_step_safety;
        if (!(options_.time_step > 0.0 && options_.time_step <= limit))
            throw parameter_error(fmt::format(
                "time_step = {:g} is outside the allowed range (0, t_c/{:g} = {:g}] (t_c = {:g} for the stiffest "
                "contact, {}, lightest particles)",
                options_.time_step, options_.time_step_safety, limit, shortest_tc_, which));
    }

    static void set_body_force(double* __restrict f, const double* __restrict m, double g, std::size_t n) noexcept {
        for (std::size_t i = 0; i < n; ++i) f[i] = m[i] * g;
    }

    /// Spatial sort: permute the particles and everything indexed by particle, re-index the
    /// pair list (its history follows by particle), and force a neighbour rebuild.
    void sort_particles() {
        const auto order = spatial_order(p_, boundary_.domain(), 2.0 * p_.max_radius());
        std::vector<std::size_t> new_of_old(order.size());
        for (std::size_t k = 0; k < order.size(); ++k) new_of_old[order[k]] = k;
        p_.permute(order);
        for (auto& h : wall_history_) {
            std::vector<Vec3> tmp(h.size());
            for (std::size_t k = 0; k < order.size(); ++k) tmp[k] = h[order[k]];
            h.swap(tmp);
        }
        pairs_.remap(new_of_old);
        neighbours_.invalidate();
    }

    void compute_forces() {
        if (options_.sort_every > 0 && step_ % options_.sort_every == 0 && step_ != last_sort_step_) {
            sort_particles();
            last_sort_step_ = step_;
        }
        const std::size_t n = p_.size();
        const Vec3 g = boundary_.gravity();
        set_body_force(p_.fx.data(), p_.mass.data(), g.x, n);
        set_body_force(p_.fy.data(), p_.mass.data(), g.y, n);
        set_body_force(p_.fz.data(), p_.mass.data(), g.z, n);
        std::fill(p_.tx.begin(), p_.tx.end(), 0.0);
        std::fill(p_.ty.begin(), p_.ty.end(), 0.0);
        std::fill(p_.tz.begin(), p_.tz.end(), 0.0);
        const Domain domain = boundary_.domain();
        const bool rebuilt = neighbours_.update(p_, domain, pairs_);
        dispatch_pair_forces(domain, rebuilt, std::make_integer_sequence<unsigned, 8>{});
        wall_forces(rebuilt);
    }

    /// Everything the per-pair kernel reads, gathered once per force evaluation.
    struct PairView {
        const PairList::index_type *first, *second;
        Vec3* history;
        const double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *radius, *mass;
        const int* species;
        const parameters* params;
        int species_count;
        std::array<double, 3> period, half_period;
        double dt;
        double max_overlap_fraction;
    };
    static std::array<double, 3> half_periods(const Domain& d) noexcept {
        auto h = d.periods();
        for (auto& x : h) x *= 0.5;
        return h;
    }
    /// Bit a of the mask set: axis a is periodic (selects the compiled pair loop).
    static unsigned periodic_mask(const Domain& d) noexcept {
        return (d.periodic[0] ? 1u : 0u) | (d.periodic[1] ? 2u : 0u) | (d.periodic[2] ? 4u : 0u);
    }
    PairView pair_view(const Domain& domain) noexcept {
        return {pairs_.first.data(), pairs_.second.data(), pairs_.history.data(), p_.x.data(), p_.y.data(),
                p_.z.data(), p_.vx.data(), p_.vy.data(), p_.vz.data(), p_.wx.data(), p_.wy.data(), p_.wz.data(),
                p_.radius.data(), p_.mass.data(), p_.species.data(), tables_.pair.data(), tables_.species_count,
                domain.periods(), half_periods(domain), options_.time_step,
                options_.max_overlap_fraction};
    }

    /// Pass 1 of the pair loop, branch-free: touching[k] = 1 when pair k overlaps (an explicit
    /// '#pragma omp simd' with gathers was measured 5 % slower on the AMD EPYC dev machine). Most pairs of a Verlet list are not in contact (96 % in the bench state), so
    /// this cheap test over all pairs plus the full kernel over the touching ones is faster
    /// than the kernel's early exit in one loop.
    template <unsigned Periodic>
    void mark_touching(const PairView& v, std::size_t begin, std::size_t end) noexcept {
        std::uint8_t* __restrict touching = touching_.data();
        const double *x = v.x, *y = v.y, *z = v.z, *rad = v.radius;
        const auto *first = v.first, *second = v.second;
        for (std::size_t k = begin; k < end; ++k) {
            const std::size_t i = first[k], j = second[k];
            const double dx = wrapped_difference<(Periodic & 1u) != 0>(x[i] - x[j], v.period[0], v.half_period[0]);
            const double dy = wrapped_difference<(Periodic & 2u) != 0>(y[i] - y[j], v.period[1], v.half_period[1]);
            const double dz = wrapped_difference<(Periodic & 4u) != 0>(z[i] - z[j], v.period[2], v.half_period[2]);
            const double rsum = rad[i] + rad[j];
            touching[k] = static_cast<std::uint8_t>(dx * dx + dy * dy + dz * dz < rsum * rsum);
        }
    }

    /// Pass 2, for a touching pair k: geometry, contact-point velocity, contact law. Gives the
    /// force on `first` and n x F_t (the torque on either body is -r n x F_t), and keeps the
    /// largest overlap beyond the allowed fraction.
    template <unsigned Periodic>
    [[gnu::always_inline]] static inline void pair_contact(const PairView& v, std::size_t k, Vec3& force,
                                                           Vec3& n_cross_ft, double& overlap_excess) noexcept {
        const std::size_t i = v.first[k], j = v.second[k];
        const double dx = wrapped_difference<(Periodic & 1u) != 0>(v.x[i] - v.x[j], v.period[0], v.half_period[0]);
        const double dy = wrapped_difference<(Periodic & 2u) != 0>(v.y[i] - v.y[j], v.period[1], v.half_period[1]);
        const double dz = wrapped_difference<(Periodic & 4u) != 0>(v.z[i] - v.z[j], v.period[2], v.half_period[2]);
        const double r2 = dx * dx + dy * dy + dz * dz;
        const double ri = v.radius[i], rj = v.radius[j], rsum = ri + rj;
        const double d = std::sqrt(r2);
        const double inv_d = 1.0 / d;
        const Vec3 n{dx * inv_d, dy * inv_d, dz * inv_d};
        const Vec3 wsum{ri * v.wx[i] + rj * v.wx[j], ri * v.wy[i] + rj * v.wy[j], ri * v.wz[i] + rj * v.wz[j]};
        const Vec3 vrel = Vec3{v.vx[i] - v.vx[j], v.vy[i] - v.vy[j], v.vz[i] - v.vz[j]} - cross(wsum, n);
        const double mi = v.mass[i], mj = v.mass[j];
        const ContactKinematics kin{n, rsum - d, vrel, std::sqrt(mi * mj / (mi + mj))};
        overlap_excess = std::max(overlap_excess, kin.overlap - v.max_overlap_fraction * std::min(ri, rj));
        const ContactForce f =
            Contact::evaluate(v.params[v.species[i] * v.species_count + v.species[j]], kin, v.history[k], v.dt);
        force = f.force;
        n_cross_ft = cross(n, f.tangential);
    }

    /// A pair that touched at the last evaluation and no longer does loses its history.
    /// was_touching_ is re-derived from the history after a rebuild.
    void prepare_touch_flags(bool rebuilt) {
        const std::size_t np = pairs_.size();
        touching_.resize(np);
        if (rebuilt || was_touching_.size() != np) {
            was_touching_.resize(np);
            for (std::size_t k = 0; k < np; ++k) was_touching_[k] = !(pairs_.history[k] == Vec3{});
        }
    }

    // Threaded pair contacts in two passes so that threads never write to the same particle and
    // the result does not depend on the thread count: (1) each pair's force and n x F_t into
    // arrays parallel to the list; (2) each particle sums its pairs in increasing pair order
    // (the order a serial loop over pairs would use), through an incidence list rebuilt with
    // the neighbour list.
    template <unsigned Periodic>
    void pair_forces(const Domain& domain, bool rebuilt) {
        if (rebuilt || incidence_.size() != 2 * pairs_.size() || incidence_start_.size() != p_.size() + 1)
            build_incidence();
        prepare_touch_flags(rebuilt);
        const PairView v = pair_view(domain);
        const std::size_t np = pairs_.size();
        pair_force_.resize(np);
        pair_torque_.resize(np);
        Vec3* pf = pair_force_.data();
        Vec3* pt = pair_torque_.data();
        std::uint8_t* touching = touching_.data();
        std::uint8_t* was = was_touching_.data();
        std::size_t contacts = 0;
        double excess = -std::numeric_limits<double>::infinity();
        [[maybe_unused]] const int nt = options_.threads;
#pragma omp parallel num_threads(nt) reduction(+ : contacts) reduction(max : excess)
        {
#ifdef _OPENMP
            const auto t = static_cast<std::size_t>(omp_get_thread_num());
            const auto T = static_cast<std::size_t>(omp_get_num_threads());
#else
            const std::size_t t = 0, T = 1;
#endif
            const std::size_t begin = np * t / T, end = np * (t + 1) / T;
            mark_touching<Periodic>(v, begin, end);
            for (std::size_t k = begin; k < end; ++k) {
                if (touching[k]) {
                    pair_contact<Periodic>(v, k, pf[k], pt[k], excess);
                    ++contacts;
                } else {
                    if (was[k]) v.history[k] = Vec3{};
                    pf[k] = pt[k] = Vec3{};
                }
                was[k] = touching[k];
            }
        }
        contacts_ = contacts;
        overlap_excess_ = excess;
        const std::size_t n = p_.size();
        const auto* start = incidence_start_.data();
        const auto* inc = incidence_.data();
        const auto* first = v.first;
        const double* rad = v.radius;
        double *fx = p_.fx.data(), *fy = p_.fy.data(), *fz = p_.fz.data();
        double *tx = p_.tx.data(), *ty = p_.ty.data(), *tz = p_.tz.data();
#pragma omp parallel for schedule(static) num_threads(nt)
        for (std::size_t i = 0; i < n; ++i) {
            double fxi = fx[i], fyi = fy[i], fzi = fz[i], txi = tx[i], tyi = ty[i], tzi = tz[i];
            const double ri = rad[i];
            for (auto q = start[i]; q < start[i + 1]; ++q) {
                const std::size_t k = inc[q];
                if (!touching[k]) continue;
                if (first[k] == i) { fxi += pf[k].x; fyi += pf[k].y; fzi += pf[k].z; }
                else { fxi -= pf[k].x; fyi -= pf[k].y; fzi -= pf[k].z; }
                txi -= ri * pt[k].x; tyi -= ri * pt[k].y; tzi -= ri * pt[k].z;
            }
            fx[i] = fxi; fy[i] = fyi; fz[i] = fzi; tx[i] = txi; ty[i] = tyi; tz[i] = tzi;
        }
    }

    /// Serial pair contacts: mark, then one pass over the pairs scattering into both particles.
    /// Sums each particle's contributions in increasing pair order, exactly as the threaded
    /// version does, so both give bit-identical results.
    template <unsigned Periodic>
    void pair_forces_serial(const Domain& domain, bool rebuilt) {
        prepare_touch_flags(rebuilt);
        const PairView v = pair_view(domain);
        const std::size_t np = pairs_.size();
        mark_touching<Periodic>(v, 0, np);
        const std::uint8_t* touching = touching_.data();
        std::uint8_t* was = was_touching_.data();
        double *fx = p_.fx.data(), *fy = p_.fy.data(), *fz = p_.fz.data();
        double *tx = p_.tx.data(), *ty = p_.ty.data(), *tz = p_.tz.data();
        std::size_t contacts = 0;
        double excess = -std::numeric_limits<double>::infinity();
        for (std::size_t k = 0; k < np; ++k) {
            const bool touch = touching[k];
            if (!touch) {
                if (was[k]) { v.history[k] = Vec3{}; was[k] = 0; }
                continue;
            }
            was[k] = 1;
            Vec3 f, nxf;
            pair_contact<Periodic>(v, k, f, nxf, excess);
            ++contacts;
            const std::size_t i = v.first[k], j = v.second[k];
            const double ri = v.radius[i], rj = v.radius[j];
            fx[i] += f.x; fy[i] += f.y; fz[i] += f.z;
            fx[j] -= f.x; fy[j] -= f.y; fz[j] -= f.z;
            tx[i] -= ri * nxf.x; ty[i] -= ri * nxf.y; tz[i] -= ri * nxf.z;
            tx[j] -= rj * nxf.x; ty[j] -= rj * nxf.y; tz[j] -= rj * nxf.z;
        }
        contacts_ = contacts;
        overlap_excess_ = excess;
    }

    /// Run the pair loop compiled for this domain's periodic axes.
    template <unsigned... Masks>
    void dispatch_pair_forces(const Domain& domain, bool rebuilt, std::integer_sequence<unsigned, Masks...>) {
        const unsigned mask = periodic_mask(domain);
        const bool threaded = options_.threads > 1;
        (void)((mask == Masks && (threaded ? pair_forces<Masks>(domain, rebuilt) : pair_forces_serial<Masks>(domain, rebuilt),
                                  true)) || ...);
    }

    /// For each particle, the pairs it belongs to, in increasing pair index (counting sort).
    void build_incidence() {
        const std::size_t n = p_.size(), np = pairs_.size();
        incidence_start_.assign(n + 1, 0);
        for (std::size_t k = 0; k < np; ++k) {
            ++incidence_start_[pairs_.first[k] + 1];
            ++incidence_start_[pairs_.second[k] + 1];
        }
        for (std::size_t i = 0; i < n; ++i) incidence_start_[i + 1] += incidence_start_[i];
        incidence_.resize(2 * np);
        incidence_cursor_.assign(incidence_start_.begin(), incidence_start_.end() - 1);
        for (std::size_t k = 0; k < np; ++k) {
            incidence_[incidence_cursor_[pairs_.first[k]]++] = static_cast<std::uint32_t>(k);
            incidence_[incidence_cursor_[pairs_.second[k]]++] = static_cast<std::uint32_t>(k);
        }
    }

    /// Particles that can touch each wall until the next neighbour rebuild: those within
    /// r + skin of it at the rebuild (between rebuilds no particle moves more than skin/2).
    /// The others cannot be in contact, so their wall history is zeroed here once.
    void build_wall_candidates() {
        const auto walls = boundary_.walls();
        const double skin = neighbours_.skin();
        const std::size_t n = p_.size();
        wall_candidates_.resize(walls.size());
        for (std::size_t w = 0; w < walls.size(); ++w) {
            const Wall& wall = walls[w];
            const std::vector<double>& coord = wall.axis == 0 ? p_.x : wall.axis == 1 ? p_.y : p_.z;
            auto& list = wall_candidates_[w];
            list.clear();
            for (std::size_t i = 0; i < n; ++i) {
                if (wall.direction * (coord[i] - wall.position) < p_.radius[i] + skin)
                    list.push_back(static_cast<std::uint32_t>(i));
                else
                    wall_history_[w][i] = Vec3{};
            }
        }
    }

    void wall_forces(bool rebuilt) {
        const auto walls = boundary_.walls();
        if (rebuilt || wall_candidates_.size() != walls.size()) build_wall_candidates();
        const double dt = options_.time_step;
        std::size_t contacts = 0;
        double excess = -std::numeric_limits<double>::infinity();
        const double frac = options_.max_overlap_fraction;
        for (std::size_t w = 0; w < walls.size(); ++w) {
            const Wall& wall = walls[w];
            const std::vector<double>& coord = wall.axis == 0 ? p_.x : wall.axis == 1 ? p_.y : p_.z;
            Vec3 nrm{};
            (wall.axis == 0 ? nrm.x : wall.axis == 1 ? nrm.y : nrm.z) = wall.direction;
            Vec3* hist = wall_history_[w].data();
            for (const std::uint32_t i : wall_candidates_[w]) {
                const double dist = wall.direction * (coord[i] - wall.position);
                const double r = p_.radius[i];
                if (dist >= r) {
                    hist[i] = Vec3{};
                    continue;
                }
                ++contacts;
                const Vec3 vrel = p_.velocity(i) - r * cross(p_.angular_velocity(i), nrm);
                const ContactKinematics kin{nrm, r - dist, vrel, std::sqrt(p_.mass[i])};
                excess = std::max(excess, kin.overlap - frac * r);
                const ContactForce f = Contact::evaluate(tables_.wall[static_cast<std::size_t>(p_.species[i])], kin,
                                                         hist[i], dt);
                p_.fx[i] += f.force.x; p_.fy[i] += f.force.y; p_.fz[i] += f.force.z;
                const Vec3 nxf = cross(nrm, f.tangential);
                p_.tx[i] -= r * nxf.x; p_.ty[i] -= r * nxf.y; p_.tz[i] -= r * nxf.z;
            }
        }
        wall_contacts_ = contacts;
        wall_overlap_excess_ = excess;
    }

    /// NaN/Inf, escape, overlap and kinetic-energy checks in one pass over the particles
    /// (plus one min-reduction per wall); throws simulation_error naming particle, step and time.
    void check_state() {
        const std::size_t n = p_.size();
        double sum = 0.0, ke = 0.0;
#pragma omp simd reduction(+ : sum, ke)
        for (std::size_t i = 0; i < n; ++i) {
            sum += p_.x[i] + p_.y[i] + p_.z[i] + p_.wx[i] + p_.wy[i] + p_.wz[i];
            ke += p_.mass[i] * (p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i] + p_.vz[i] * p_.vz[i]);
        }
        ke *= 0.5;
        if (!std::isfinite(sum) || !std::isfinite(ke)) {
            for (std::size_t i = 0; i < n; ++i) {
                const double s = p_.x[i] + p_.y[i] + p_.z[i] + p_.vx[i] + p_.vy[i] + p_.vz[i] + p_.wx[i] +
                                 p_.wy[i] + p_.wz[i];
                if (!std::isfinite(s))
                    throw simulation_error(fmt::format(
                        "non-finite state: particle id {} (index {}) at step {}, time {:g}: x = ({:g}, {:g}, {:g}), "
                        "v = ({:g}, {:g}, {:g})",
                        p_.id[i], i, step_, time_, p_.x[i], p_.y[i], p_.z[i], p_.vx[i], p_.vy[i], p_.vz[i]));
            }
        }
        for (const Wall& wall : boundary_.walls()) {
            const std::vector<double>& coord = wall.axis == 0 ? p_.x : wall.axis == 1 ? p_.y : p_.z;
            double closest = std::numeric_limits<double>::infinity();
            const double* c = coord.data();
#pragma omp simd reduction(min : closest)
            for (std::size_t i = 0; i < n; ++i) closest = std::min(closest, wall.direction * (c[i] - wall.position));
            if (closest >= 0.0) continue;
            for (std::size_t i = 0; i < n; ++i)
                if (wall.direction * (coord[i] - wall.position) < 0.0)
                    throw simulation_error(fmt::format(
                        "particle id {} (index {}) escaped through the {} at step {}, time {:g}: position ({:g}, "
                        "{:g}, {:g})",
                        p_.id[i], i, wall.name, step_, time_, p_.x[i], p_.y[i], p_.z[i]));
        }
        if (overlap_excess_ > 0.0) report_overlap();
        if (wall_overlap_excess_ > 0.0) report_wall_overlap();
        if (ke > options_.kinetic_energy_growth * previous_kinetic_energy_ + static_cast<double>(n)) {
            std::size_t worst = 0;
            double v2max = -1;
            for (std::size_t i = 0; i < n; ++i) {
                const double v2 = p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i] + p_.vz[i] * p_.vz[i];
                if (v2 > v2max) { v2max = v2; worst = i; }
            }
            throw simulation_error(fmt::format(
                "kinetic-energy blow-up at step {}, time {:g}: E_kin = {:g} after {:g} one check earlier (allowed: "
                "{:g} x previous + N); fastest particle id {} (index {}) at speed {:g}; is the time step too large?",
                step_, time_, ke, previous_kinetic_energy_, options_.kinetic_energy_growth, p_.id[worst], worst,
                std::sqrt(v2max)));
        }
        previous_kinetic_energy_ = ke;
    }

    [[nodiscard]] double kinetic_energy() const noexcept {
        double e = 0;
        for (std::size_t i = 0; i < p_.size(); ++i)
            e += 0.5 * p_.mass[i] * (p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i] + p_.vz[i] * p_.vz[i]);
        return e;
    }

    /// Slow path, only on error: the particle that overlaps a wall too much.
    [[noreturn]] void report_wall_overlap() const {
        for (const Wall& wall : boundary_.walls()) {
            const std::vector<double>& coord = wall.axis == 0 ? p_.x : wall.axis == 1 ? p_.y : p_.z;
            for (std::size_t i = 0; i < p_.size(); ++i) {
                const double frac = (p_.radius[i] - wall.direction * (coord[i] - wall.position)) / p_.radius[i];
                if (frac > options_.max_overlap_fraction)
                    throw simulation_error(fmt::format(
                        "overlap too large at step {}, time {:g}: particle id {} overlaps the {} by {:.3g} of its "
                        "radius (allowed max_overlap_fraction = {:g}); the time step {:g} is too large for the impact "
                        "speeds",
                        step_, time_, p_.id[i], wall.name, frac, options_.max_overlap_fraction, options_.time_step));
            }
        }
        throw simulation_error("overlap too large with a wall (particle not found again)");
    }

    /// Slow path, only on error: find the pair whose overlap exceeds the limit and say so.
    [[noreturn]] void report_overlap() const {
        const auto d = boundary_.domain();
        const auto L = d.periods();
        const auto inv = d.inverse_periods();
        std::size_t worst = 0;
        double worst_frac = -1;
        for (std::size_t k = 0; k < pairs_.size(); ++k) {
            const auto i = pairs_.first[k], j = pairs_.second[k];
            const double dx = minimum_image(p_.x[i] - p_.x[j], L[0], inv[0]);
            const double dy = minimum_image(p_.y[i] - p_.y[j], L[1], inv[1]);
            const double dz = minimum_image(p_.z[i] - p_.z[j], L[2], inv[2]);
            const double ov = p_.radius[i] + p_.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
            const double frac = ov / std::min(p_.radius[i], p_.radius[j]);
            if (frac > worst_frac) { worst_frac = frac; worst = k; }
        }
        const auto i = pairs_.first[worst], j = pairs_.second[worst];
        throw simulation_error(fmt::format(
            "overlap too large at step {}, time {:g}: particles id {} and id {} overlap by {:.3g} of the smaller "
            "radius (allowed max_overlap_fraction = {:g}); the time step {:g} is too large for the impact speeds",
            step_, time_, p_.id[i], p_.id[j], worst_frac, options_.max_overlap_fraction, options_.time_step));
    }

    ParticleData p_;
    Bound boundary_;
    ParameterTables<Contact> tables_;
    SimulationOptions options_;
    Neighbours neighbours_;
    Integ integrator_;
    PairList pairs_;
    std::vector<std::vector<Vec3>> wall_history_;
    std::vector<Vec3> pair_force_, pair_torque_;
    std::vector<std::vector<std::uint32_t>> wall_candidates_;
    std::vector<std::uint8_t> touching_, was_touching_;
    std::size_t last_sort_step_ = static_cast<std::size_t>(-1);
    std::vector<std::uint32_t> incidence_start_, incidence_, incidence_cursor_;
    std::size_t step_ = 0;
    double time_ = 0.0, time_origin_ = 0.0;
    std::size_t contacts_ = 0, wall_contacts_ = 0;
    double overlap_excess_ = -std::numeric_limits<double>::infinity();
    double wall_overlap_excess_ = -std::numeric_limits<double>::infinity();
    double previous_kinetic_energy_ = std::numeric_limits<double>::infinity();
    double shortest_tc_ = 0.0;
};

} // namespace granular
