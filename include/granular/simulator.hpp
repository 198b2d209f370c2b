#pragma once
// The simulator: policies composed at compile time.
//
//   Simulator<ContactModel, NeighbourSearch, Boundary, Integrator>
//
// One step: integrator.begin_step (positions to t+dt) -> boundary.wrap -> forces
// (neighbour update, pair contacts, wall contacts, gravity) -> integrator.end_step ->
// run-time checks (NaN/Inf, particle beyond a wall, overlaps, kinetic-energy blow-up).
// Contact history lives in the PairList (pairs: springs only for the touching pairs, streamed
// in pair order, one segment per thread) and, per wall, in an array parallel to the list of
// particles near that wall; both contiguous. With threads > 1 every per-particle
// pass and the pair loop run in chunks over OpenMP threads, and the sums are done in one
// fixed order, so the trajectory is bit-identical for every thread count.
#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include <fmt/format.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "granular/boundary/concepts.hpp"
#include "granular/contact/contact_law.hpp"
#include "granular/contact/linear_spring_dashpot_x4.hpp"
#include "granular/contact/linear_spring_dashpot_x8.hpp"
#include "granular/contact/pair_contact.hpp"
#include "granular/contact/touch_test.hpp"
#include "granular/error.hpp"
#include "granular/integrator/integrators.hpp"
#include "granular/load_balance.hpp"
#include "granular/materials.hpp"
#include "granular/neighbour/concepts.hpp"
#include "granular/neighbour/spatial_sort.hpp"
#include "granular/particles.hpp"
#include "granular/select.hpp"
#include "granular/team_barrier.hpp"
#include "granular/thread_team.hpp"
#include "granular/vector_growth.hpp"

namespace granular {

struct SimulationOptions {
    double time_step = 2.0e-5;          ///< dt [sqrt(D/g)], paper value
    /// Run-time checks every this many steps (0: never). The checks look at the state of the
    /// check step (NaN, escape, that step's largest overlap, kinetic energy against the last
    /// check). On one thread a step without checks runs the next step's begin pass block by
    /// block inside its force pass (docs/performance.md); the trajectory does not depend on it.
    /// A check that fails in a step that another step of the same run() was to follow (with
    /// velocity Verlet) leaves that step's positions, step count and message, but velocities
    /// and spins that already carry the next step's half kick with the failing step's forces
    /// (v + dt/2 F/m, w + dt/2 T/I: its end pass gave it), and, unless the forces were in the
    /// ring (ring_forces_min_particles), the force arrays set to the next evaluation's seed
    /// F = m g, T = 0. A single step() leaves the step's own state. restore() and refresh()
    /// take the particle arrays as they are.
    int check_every = 1;
    double time_step_safety = 50.0;     ///< dt must be <= t_c / this, t_c of the stiffest contact
    /// OpenMP threads for the step (1: serial). Results are bit-identical for every thread
    /// count: each particle's forces are summed in one fixed order (see force_pass).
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
    /// Time the phases of each step (Simulator::profile()); costs ~10 clock reads per step.
    bool profile = false;
    /// On one thread, systems of at least this many grains run each step's begin pass inside
    /// its force sweep, block by block ahead of the rows that read it, whenever the step before
    /// has bounded every grain's next displacement within the Verlet list's skin: one sweep
    /// over memory per step instead of two. Measured on the Intel VM (docs/performance.md):
    /// 1.09-1.11x at 1.5e5 grains, 1.09-1.22x at 5.9e5, 1.21-1.23x at 1.2e6, 1.00-1.07x at
    /// 3.7e4, 0.95-1.02x at 9 167 (where the state nearly fits the 2 MB L2 cache). The
    /// trajectory does not depend on it.
    std::size_t begin_ahead_min_particles = 16384;
    /// On threads, the same from this many grains: the steps after the first of a parallel
    /// region run their begin pass inside their pair sweep, each chunk ahead of its own rows,
    /// when the step before has bounded every grain's next displacement (two sweeps and two
    /// barriers per check step instead of three and three). On two threads of the Intel VM:
    /// 1.01-1.12x at 9 167 grains, 1.16-1.20x at 3.7e4, 1.13-1.15x at 1.5e5, 1.05-1.27x at
    /// 5.9e5 (docs/performance.md). The trajectory does not depend on it.
    std::size_t threads_begin_ahead_min_particles = 0;
    /// On one thread, systems of at least this many grains keep the forces of a step whose
    /// begin pass ran ahead, and that another step of the same run follows, only for the grains
    /// between the sweep's front and their end kick (a ring in the L2 cache), and give each
    /// grain the next step's kick right after its end kick: 48 bytes per grain less to memory
    /// and back each step. The trajectory does not depend on it. A run-time check that fails
    /// in such a step leaves the velocities with that next kick given (the positions, the step
    /// and the message are those of single steps). Measured on the Intel VM
    /// (docs/performance.md).
    std::size_t ring_forces_min_particles = 16384;
    /// Near list [D] (0: off): the touch test runs over the Verlet list's pairs closer than
    /// this from surface to surface at the near list's build only, until the grains may have
    /// closed that gap. On one thread, each begin pass measures the range of the grains'
    /// displacements per axis; the gap of any pair changes in a step by at most the length of
    /// that range (the distance is invariant under a common shift, and 1-Lipschitz in each
    /// grain's displacement), so a pair left out cannot touch before these lengths add up to
    /// the gap; then, and at every rebuild of the Verlet list, the near list is built again.
    /// A step that begins ahead in its sweep (begin_ahead_min_particles), and every step after
    /// the first of a run on threads (each chunk with its own segment of the near list), takes
    /// instead the end pass's bound on its drift: twice the largest drift, plus its rounding.
    /// The same flags as the full test, so the same trajectory. Like the Verlet list, it
    /// needs neighbours().invalidate() after particles are moved by hand. Measured on the Zen 3
    /// VM at 9 167 grains: rebuilt every ~12 steps, 1.04-1.05x the one-thread step (medians
    /// of paired runs); on two threads rebuilt every ~7 steps, 1.065x the two-thread step
    /// (docs/performance.md).
    double near_pair_gap = 0.003;
};

/// Wall-clock seconds per phase of the step, summed over `steps` steps. With threads, the
/// phases are those of thread 0, whose timeline is the step's: pair_wait is its wait for
/// the other threads at the barrier after the pairs (load imbalance).
struct StepProfile {
    double begin_pass = 0.0;       ///< integrator begin_step, wrap, rebuild test
    double sort = 0.0;             ///< spatial sorts
    double neighbour_check = 0.0;  ///< neighbour update without rebuild
    double neighbour_build = 0.0;  ///< neighbour rebuilds, wall candidate lists, chunking
    /// the parts of neighbour_build at the rebuilds: the list (the neighbour search's update),
    /// the wall candidate lists, the chunks (with the springs' segments), the ahead begin's order
    double rebuild_list = 0.0, rebuild_walls = 0.0, rebuild_chunks = 0.0, rebuild_begin_order = 0.0;
    double pairs = 0.0;            ///< body forces, touch test and contact kernel over the pair list
    double pair_wait = 0.0;        ///< threads: barrier after the pairs
    double pair_records = 0.0;     ///< threads: adding the recorded pair forces
    double walls = 0.0;            ///< wall contacts
    double end_pass = 0.0;         ///< integrator end_step and check sums
    double end_wait = 0.0;         ///< threads: barrier after the end pass (before a fused begin pass)
    double checks = 0.0;           ///< run-time checks (reductions, tests)
    double begin_wait = 0.0;       ///< threads: barrier after the begin pass, between steps of one parallel region
    /// threads: each thread's busy time in the threaded force pass (pairs, records, walls, end
    /// and fused begin passes; without the waits), to see the load balance
    std::vector<double> thread_busy;
    /// threads: each thread's time waiting for the others in the threaded force pass (at the
    /// barriers, for another chunk's begin pass or pair phase); with thread_busy, the rest of
    /// the step is serial work (rebuilds, sorts) and the team's start
    std::vector<double> thread_wait;
    std::size_t steps = 0, rebuilds = 0;
    std::size_t begun_ahead = 0;  ///< steps whose begin pass ran ahead inside their force sweep
    std::size_t ring_steps = 0;   ///< one thread: steps whose forces lived only in the ring
    std::size_t near_builds = 0;  ///< builds of the near list (SimulationOptions::near_pair_gap)
    std::size_t near_steps = 0;   ///< steps whose touch test ran over the near list only
    /// threads: steps whose post-pair phase followed the pair phase without a barrier (each
    /// thread one chunk; the thread before finished each chunk's waiting grains)
    std::size_t post_without_barrier = 0;
    [[nodiscard]] double total() const noexcept {
        return begin_pass + sort + neighbour_check + neighbour_build + pairs + pair_wait + pair_records + walls +
               end_pass + end_wait + checks + begin_wait;
    }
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
        require_range("near_pair_gap", options_.near_pair_gap, 0.0, bound::closed,
                      std::numeric_limits<double>::infinity(), bound::open);
        validate_time_step(materials);
        wall_candidates_.assign(boundary_.walls().size(), {});
        wall_spring_.assign(boundary_.walls().size(), {});
        if constexpr (requires { neighbours_.set_threads(options_.threads); }) neighbours_.set_threads(options_.threads);
        if constexpr (requires { neighbours_.allow_frame_shift(std::array<bool, 3>{}); }) {
            std::array<bool, 3> axes{true, true, true};  // no frame shift across a wall
            for (const Wall& w : boundary_.walls()) axes[static_cast<std::size_t>(w.axis)] = false;
            neighbours_.allow_frame_shift(axes);
        }
        boundary_.wrap(p_);
        check_state();
        setup_evaluation();
        if (overlap_excess_ > 0.0) report_overlap();
        if (wall_overlap_excess_ > 0.0) report_wall_overlap();
        previous_kinetic_energy_ = kinetic_energy();
    }

    /// Advance one time step: integrator.begin_step and wrap (chunked over threads), forces
    /// (neighbour update, pairs, walls), integrator.end_step and the run-time checks, the last
    /// three fused per chunk of particles.
    void step() { advance(1); }
    /// `steps` steps. Between two steps of one run the begin pass of the next step runs in the
    /// force pass of the previous one, on each chunk right after its end kick (while its data
    /// are in cache), when the run-time checks of that step pass; the arithmetic per particle
    /// is the same, so run(n) and n calls of step() give bit-identical trajectories. On
    /// threads, the steps between two neighbour rebuilds (or sorts) run in one parallel region.
    void run(std::size_t steps) {
        for (std::size_t done = 0; done < steps;) done += advance(steps - done);
    }

private:
    /// Whether step `step` (counted from 0) ends with the run-time checks.
    [[nodiscard]] bool check_step(std::size_t step) const noexcept {
        return options_.check_every > 0 && (step + 1) % static_cast<std::size_t>(options_.check_every) == 0;
    }

    /// Advance by one step, or more (at most `remaining`) when the threaded force pass goes on
    /// with the next steps in its parallel region; returns the number of steps done.
    std::size_t advance(std::size_t remaining) {
        const double dt = options_.time_step;
        const double t0 = profile_now();
        if (!begun_ && !begin_ahead_) begin_step_pass(dt);
        begun_ = false;
        if (options_.profile) profile_.begin_pass += profile_now() - t0;
        constexpr bool fused = RangedIntegrator<Integ>;
        const std::size_t continued =
            compute_forces(fused, fused && check_step(step_), ranged_begin && remaining > 1, remaining - 1);
        // the steps continued inside the force pass are complete; this is the last one's end
        const bool check = check_step(step_);
        if constexpr (!fused) integrator_.end_step(p_, dt);
        ++step_;
        time_ = static_cast<double>(step_) * dt + time_origin_;
        if (check) {
            const double t1 = profile_now();
            // a fused begin pass ran only after checks_pass() held for this step, and it has
            // since put the next step's positions into the position sums: accept this step
            if (begun_ || begin_ahead_) accept_checked_step();
            else check_state(fused);
            if (options_.profile) profile_.checks += profile_now() - t1;
        }
        if (options_.profile) ++profile_.steps;
        return continued + 1;
    }

    /// A ranged neighbour search with a no-rebuild update that cannot throw (VerletList::keep):
    /// only then may threads go on from step to step inside one parallel region.
    template <class N>
    static constexpr bool keeps_list = RangedNeighbourSearch<N> && requires(N& n, const ParticleData& p, const Domain& d) {
        { n.keep(p, d) } noexcept;
    };
    /// Inside the threaded force pass, by thread 0, between two steps of one parallel region
    /// (the next step needs no rebuild, sort or new wall lists), after the begin pass: the end
    /// of step `step_`, as advance() does it after its force pass (its checks passed; the
    /// check's kinetic energy is kept by the caller, before the other threads may reset their
    /// sums), and the no-rebuild update of the neighbour search for the next one (a Verlet
    /// list's frame estimate). The other threads go on with the next step's pairs meanwhile:
    /// none of this is read before the next barrier.
    void continue_in_region(const Domain& domain) noexcept {
        const double t0 = profile_now();
        ++step_;
        time_ = static_cast<double>(step_) * options_.time_step + time_origin_;
        position_slot_ ^= 1u;  // the begin pass summed the new positions
        if (options_.profile) ++profile_.steps;
        // the frame shift the begin pass just measured with (for the ahead decision)
        if constexpr (begins_ahead) begin_shift_ = neighbours_.frame_shift();
        if constexpr (keeps_list<Neighbours>) neighbours_.keep(p_, domain);
        if (options_.profile) profile_.neighbour_check += profile_now() - t0;
    }
    /// May the step after `step` run in the parallel region of this one? Only the step counts
    /// and the rebuild flags of the begin pass decide: every thread gets the same answer.
    [[nodiscard]] bool next_step_in_region(std::size_t step) const noexcept {
        if constexpr (!keeps_list<Neighbours>) {
            return false;
        } else {
            const std::size_t next = step + 1;
            if (options_.sort_every > 0 && next % options_.sort_every == 0 && next != last_sort_step_) return false;
            if (!wall_lists_current_) return false;
            return std::none_of(moved_.begin(), moved_.end(), [](auto m) { return m != 0; });
        }
    }

public:

    [[nodiscard]] const ParticleData& particles() const noexcept { return p_; }
    /// Mutable access; call neighbours().invalidate() after moving particles by hand.
    [[nodiscard]] ParticleData& particles() noexcept { return p_; }
    [[nodiscard]] const Bound& boundary() const noexcept { return boundary_; }
    [[nodiscard]] Neighbours& neighbours() noexcept { return neighbours_; }
    [[nodiscard]] const Neighbours& neighbours() const noexcept { return neighbours_; }
    [[nodiscard]] const PairList& pairs() const noexcept { return pairs_; }
    [[nodiscard]] PairList& pairs() noexcept { return pairs_; }
    /// Particle-wall tangential springs, one array of N per wall (a dense copy: the simulator
    /// keeps them only for the particles near each wall, in wall_candidates order).
    [[nodiscard]] std::vector<std::vector<Vec3>> wall_history() const {
        std::vector<std::vector<Vec3>> dense(wall_spring_.size(), std::vector<Vec3>(p_.size()));
        for (std::size_t w = 0; w < wall_spring_.size(); ++w)
            for (std::size_t q = 0; q < wall_spring_[w].size(); ++q) dense[w][wall_candidates_[w][q]] = wall_spring_[w][q];
        return dense;
    }
    [[nodiscard]] const ParameterTables<Contact>& tables() const noexcept { return tables_; }
    [[nodiscard]] double time() const noexcept { return time_; }
    [[nodiscard]] std::size_t step_count() const noexcept { return step_; }
    [[nodiscard]] double time_step() const noexcept { return options_.time_step; }
    /// Particle-particle contacts (overlap > 0) at the last force evaluation.
    [[nodiscard]] std::size_t contact_count() const noexcept { return contacts_; }
    [[nodiscard]] std::size_t wall_contact_count() const noexcept { return wall_contacts_; }
    /// Time per phase of the steps since the last reset_profile() (with options.profile).
    [[nodiscard]] const StepProfile& profile() const noexcept { return profile_; }
    /// The threaded step's progress tokens (one per step of a parallel region); exposed so that
    /// tests can start them near their limit.
    [[nodiscard]] ProgressTokens& progress_tokens() noexcept { return tokens_; }
    void reset_profile() noexcept { profile_ = StepProfile{}; }
    /// Smallest contact duration over the species pairs and walls present [sqrt(D/g)].
    [[nodiscard]] double shortest_contact_duration() const noexcept { return shortest_tc_; }

    /// Bytes held by the simulation state: particles, pair list and history, wall history,
    /// neighbour-search buffers and scratch arrays (capacities).
    [[nodiscard]] std::size_t memory_bytes() const noexcept {
        std::size_t b = p_.memory_bytes() + pairs_.memory_bytes();
        for (const auto& w : wall_spring_) b += w.capacity() * sizeof(Vec3);
        for (const auto& w : wall_candidates_) b += w.capacity() * sizeof(std::uint32_t);
        for (const auto& c : scratch_)
            b += (c.local.capacity() + c.remote.capacity() + c.head_local.capacity()) * sizeof(SecondShare) +
                 (c.rows.capacity() + c.head_rows.capacity()) * sizeof(RowShare) +
                 (c.checks.positions[0].closest.capacity() + c.checks.positions[1].closest.capacity()) * sizeof(double) +
                 sizeof(ChunkScratch);
        b += (chunk_.capacity() + pair_chunk_.capacity()) * sizeof(std::size_t) + chunk_share_.capacity() * sizeof(double);
        b += touching_.capacity() + waits_for_records_.capacity() + near_.capacity() * sizeof(std::uint32_t);
        for (const auto& c : scratch_) b += c.next_springs.capacity() * sizeof(Vec3);
        if constexpr (requires { neighbours_.memory_bytes(); }) b += neighbours_.memory_bytes();
        for (const auto& c : scratch_)
            for (const auto& f : c.ring.f) b += f.capacity() * sizeof(double);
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
        kicked_ahead_ = seeded_ahead_ = false;  // the edited velocities are the step's
        setup_evaluation();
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
        if (const std::string bad = pairs.invariant_violation(); !bad.empty())
            throw parameter_error("restore: pair list: " + bad);
        for (std::size_t k = 0; k < pairs.size(); ++k)
            if (pairs.first[k] >= pairs.second[k] || pairs.second[k] >= particles.size())
                throw parameter_error(fmt::format("restore: pair {} = ({}, {}) is not a valid half-list pair of {} "
                                                  "particles", k, pairs.first[k], pairs.second[k], particles.size()));
        p_ = std::move(particles);
        pairs_ = std::move(pairs);
        // keep the non-zero springs; the candidate lists are rebuilt (carrying them) at the next step
        for (std::size_t w = 0; w < wall_history.size(); ++w) {
            wall_candidates_[w].clear();
            wall_spring_[w].clear();
            for (std::size_t i = 0; i < wall_history[w].size(); ++i)
                if (!(wall_history[w][i] == Vec3{})) {
                    wall_candidates_[w].push_back(static_cast<std::uint32_t>(i));
                    wall_spring_[w].push_back(wall_history[w][i]);
                }
        }
        wall_lists_current_ = false;
        set_clock(step, time);
        neighbours_.invalidate();
        chunk_.clear();
        begun_ = forces_seeded_ = begin_ahead_ = false;
        kicked_ahead_ = seeded_ahead_ = false;  // the restored velocities are the step's
        // the overlaps were the old state's (a failed run's, say); the restored state's are
        // checked at its first force evaluation
        overlap_excess_ = wall_overlap_excess_ = -std::numeric_limits<double>::infinity();
        previous_kinetic_energy_ = kinetic_energy();
        check_state();
    }

private:
    static double wall_clock() noexcept {
        return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    }
    [[nodiscard]] double profile_now() const noexcept {
        if (!options_.profile) return 0.0;
        return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    }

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
    /// F = m g and T = 0 for particles [b, e).
    void body_forces(std::size_t b, std::size_t e) noexcept {
        const Vec3 g = boundary_.gravity();
        const std::size_t n = e - b;
        set_body_force(p_.fx.data() + b, p_.mass.data() + b, g.x, n);
        set_body_force(p_.fy.data() + b, p_.mass.data() + b, g.y, n);
        set_body_force(p_.fz.data() + b, p_.mass.data() + b, g.z, n);
        std::fill(p_.tx.begin() + static_cast<std::ptrdiff_t>(b), p_.tx.begin() + static_cast<std::ptrdiff_t>(e), 0.0);
        std::fill(p_.ty.begin() + static_cast<std::ptrdiff_t>(b), p_.ty.begin() + static_cast<std::ptrdiff_t>(e), 0.0);
        std::fill(p_.tz.begin() + static_cast<std::ptrdiff_t>(b), p_.tz.begin() + static_cast<std::ptrdiff_t>(e), 0.0);
    }

    /// Particles per cache block of the fused per-particle passes (~120 kB of arrays: L2).
    static constexpr std::size_t block_size = 1024;

    /// Forces that live only between the sweep's front and the end kick (one thread, the
    /// begin pass ahead in the sweep, a step followed by another of the same run). A grain's
    /// forces are complete at its end kick, and the next step's kick (the begin pass's, which
    /// reads them too) is then given right after it: the velocities between such steps carry
    /// it (kicked_ahead_), and the forces need not outlive the sweep. They live in a ring of
    /// force_ring_width grains, slot i mod the width, and the tail (the grains begun first,
    /// which rows far before them read) in slots of their own after it: 48 bytes per grain
    /// that no longer go to memory and back each step. The operations per grain are those of
    /// the arrays of N, in the same order, so the trajectory is the same bit for bit. The
    /// last step of a run keeps its forces in the particle arrays, as every step did before.
    /// The ring's width: a power of two no smaller than the grains begun but not yet kicked,
    /// at most a block plus the ahead begin's reach (begin_span_, build_begin_order), so that
    /// no slot is taken by two live grains; small enough that the ring stays in the L2 cache.
    /// One chunk's: its head [begin, head_end) (the grains the thread before finishes, on
    /// threads) and its tail [ring_end, end) (the grains begun first, or finished after the
    /// sweep) in slots of their own, the grains between in the ring.
    struct ForceRing {
        std::array<std::vector<double>, 6> f;  ///< fx, fy, fz, tx, ty, tz by slot
        std::size_t begin = 0, head_end = 0, ring_end = 0, width = 1;
        [[nodiscard]] std::size_t slot(std::size_t i) const noexcept {
            const std::size_t head = head_end - begin;
            if (i < head_end) return i - begin;
            if (i < ring_end) return head + (i & (width - 1));
            return head + width + (i - ring_end);
        }
        /// The end of the run of grains from b (< e) whose slots are consecutive.
        [[nodiscard]] std::size_t run_end(std::size_t b, std::size_t e) const noexcept {
            if (b < head_end) return std::min(e, head_end);
            if (b < ring_end) return std::min({e, ring_end, (b | (width - 1)) + 1});
            return e;
        }
        void size_for(std::size_t live, std::size_t from, std::size_t head_to, std::size_t ring_to, std::size_t to) {
            width = std::bit_ceil(live);
            begin = from;
            head_end = head_to;
            ring_end = ring_to;
            for (auto& c : f) c.resize((head_to - from) + width + (to - ring_to));
        }
    };
    /// The force and torque columns a pass adds to: the particle arrays, or a ring's slots
    /// (grain i at force_index<Ring>(ring, i); the ring is not read without Ring).
    struct ForceColumns {
        double *fx, *fy, *fz, *tx, *ty, *tz;
    };
    template <bool Ring>
    ForceColumns force_columns(ForceRing* ring) noexcept {
        if constexpr (Ring) return {ring->f[0].data(), ring->f[1].data(), ring->f[2].data(), ring->f[3].data(), ring->f[4].data(), ring->f[5].data()};
        else return {p_.fx.data(), p_.fy.data(), p_.fz.data(), p_.tx.data(), p_.ty.data(), p_.tz.data()};
    }
    template <bool Ring>
    static std::size_t force_index(const ForceRing* ring, std::size_t i) noexcept {
        if constexpr (Ring) return ring->slot(i);
        else return i;
    }
    /// Where a pass's forces live and whether its begin pass kicks: a ring step's forces in
    /// the chunks' rings; after a ring step the velocities carry the begin pass's kick.
    /// kick_next: the end pass gives the next step's begin kick (set in every ring step's mode)
    /// and, outside a ring step, sets the next force evaluation's seed F = m g, T = 0 in the
    /// particle arrays; seeded: the begin pass finds that seed there (it sets a ring's).
    struct ForceMode {
        bool ring = false, kicked = false, kick_next = false, seeded = false;
        /// the begin pass runs ahead in its force sweep (begin_blocks_ahead): the near list
        /// bounded its travel before it (decide_near), so it does not measure it
        bool ahead = false;
    };
    /// The one-thread force pass's mode (its flags are members; threads keep theirs per step).
    [[nodiscard]] ForceMode serial_mode() const noexcept {
        return {ring_step_, kicked_ahead_, ring_step_ || kick_next_, seeded_ahead_};
    }
    /// The chunk that holds grain i.
    [[nodiscard]] std::size_t chunk_of(std::size_t i) const noexcept {
        std::size_t c = 0;
        while (c + 2 < chunk_.size() && i >= chunk_[c + 1]) ++c;
        return c;
    }
    /// Particle columns from grain b on (column[0] is grain b's); with a ring, the force and
    /// torque columns are its from b's slot on (grains [b, ring->run_end(b, .)) only).
    [[gnu::always_inline]] ParticleColumns columns_from(std::size_t b, ForceRing* ring) noexcept {
        ParticleColumns c = p_.columns();
        for (double** a : {&c.x, &c.y, &c.z, &c.vx, &c.vy, &c.vz, &c.wx, &c.wy, &c.wz, &c.fx, &c.fy, &c.fz, &c.tx, &c.ty, &c.tz})
            *a += b;
        for (const double** a : {&c.radius, &c.mass, &c.inv_mass, &c.inv_inertia}) *a += b;
        if (ring != nullptr) {
            const std::size_t q = ring->slot(b);
            double** to[6] = {&c.fx, &c.fy, &c.fz, &c.tx, &c.ty, &c.tz};
            for (std::size_t k = 0; k < 6; ++k) *to[k] = ring->f[k].data() + q;
        }
        return c;
    }

    /// Run f(c) for chunks c = 0 .. chunks-1 on the option's threads (thread t takes c = t,
    /// t + T, ...); one chunk runs inline. Results must not depend on which thread runs a chunk.
    template <class F>
    void for_chunks(std::size_t chunks, F&& f) {
        if (chunks <= 1 || options_.threads == 1) {
            for (std::size_t c = 0; c < chunks; ++c) f(c);
            return;
        }
#pragma omp parallel num_threads(options_.threads)
        {
            const auto [tid, nt] = thread_in_team();
            for (std::size_t c = tid; c < chunks; c += nt) f(c);
        }
    }

    /// integrator.begin_step, wrap and (for a RangedNeighbourSearch) the rebuild test, fused
    /// per cache block, over the chunks of the force pass (each thread keeps its particles).
    void begin_step_pass(double dt) {
        if constexpr (ranged_begin) {
            const std::size_t n = p_.size();
            const auto T = static_cast<std::size_t>(options_.threads);
            if (chunk_.size() != T + 1 || chunk_.back() != n) {
                chunk_.resize(T + 1);
                for (std::size_t c = 0; c <= T; ++c) chunk_[c] = n * c / T;
                waits_marked_ = false;
                chunk_times_valid_ = false;  // no model cost for these chunks: nothing to rebalance from
            }
            moved_.assign(T, 0);
            if (scratch_.size() < T) scratch_.resize(T);
            const Domain domain = boundary_.domain();
            for_chunks(T, [&](std::size_t c) { begin_chunk(c, dt, domain, step_, {false, kicked_ahead_, false, seeded_ahead_}); });
            kicked_ahead_ = seeded_ahead_ = false;  // (the begin pass only drifted where the velocities carried its kick)
            position_slot_ ^= 1u;
            moved_known_ = RangedNeighbourSearch<Neighbours>;
            forces_seeded_ = true;
        } else {
            integrator_.begin_step(p_, dt);
            boundary_.wrap(p_);
        }
    }

    /// The begin pass of chunk c, cache-blocked; records whether a particle moved beyond skin/2.
    /// Its position sums go to the slot after position_slot_ (flipped once every chunk began).
    /// `step`: the step this begin pass starts.
    void begin_chunk(std::size_t c, double dt, const Domain& domain, std::size_t step, ForceMode mode) noexcept {
        if constexpr (ranged_begin) {
            const std::size_t b = chunk_[c], e = chunk_[c + 1];
            bool moved = false;
            PositionSums& sums = scratch_[c].checks.positions[position_slot_ ^ 1u];
            reset_position_sums(sums);
            // (begins_ahead) the largest displacement is kept for the ahead decision: on one
            // chunk in begin_max2_, on several per chunk and step parity (the frame shift it
            // was measured with is saved before the next keep: compute_forces)
            double* max2 = nullptr;
            if constexpr (begins_ahead) {
                if (chunk_.size() == 2) {
                    begin_max2_ = 0.0;
                    max2 = &begin_max2_;
                } else {
                    max2 = &scratch_[c].begin_max2[step & 1u];
                    *max2 = 0.0;
                }
            }
            for (std::size_t s = b; s < e; s += block_size)
                moved = begin_block(s, std::min(e, s + block_size), dt, domain, sums, moved, max2, mode);
            if constexpr (begins_ahead) moved = neighbours_.beyond_half_skin(*max2);
            moved_[c] = moved ? 1 : 0;
        }
    }

    /// Spatial sort: permute the particles and everything indexed by particle, re-index the
    /// pair list (its history follows by particle) and the wall springs, and force a rebuild.
    void sort_particles() {
        const auto order = spatial_order(p_, boundary_.domain(), 2.0 * p_.max_radius());
        std::vector<std::size_t> new_of_old(order.size());
        for (std::size_t k = 0; k < order.size(); ++k) new_of_old[order[k]] = k;
        p_.permute(order);
        for (std::size_t w = 0; w < wall_spring_.size(); ++w) {
            std::vector<std::pair<std::uint32_t, Vec3>> kept;
            for (std::size_t q = 0; q < wall_spring_[w].size(); ++q)
                if (!(wall_spring_[w][q] == Vec3{}))
                    kept.emplace_back(static_cast<std::uint32_t>(new_of_old[wall_candidates_[w][q]]), wall_spring_[w][q]);
            std::sort(kept.begin(), kept.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
            wall_candidates_[w].clear();
            wall_spring_[w].clear();
            for (const auto& [i, h] : kept) { wall_candidates_[w].push_back(i); wall_spring_[w].push_back(h); }
        }
        wall_lists_current_ = false;
        pairs_.remap(new_of_old);
        neighbours_.invalidate();
    }

    /// Forces at the current state without advancing the contact histories (the tangential
    /// springs see dt = 0: they are only turned into the tangent plane). The springs grow by
    /// v_t dt once per step, in the step's own evaluation, as in LAMMPS's setup; an evaluation
    /// at construction or after refresh() must not add a step's slip that never happened.
    void setup_evaluation() {
        history_dt_ = 0.0;
        compute_forces();
        history_dt_ = options_.time_step;
    }

    /// Forces and torques at the current positions. With end_step, the integrator's end_step
    /// (and, with check, the check sums) run fused with the force pass, chunk by chunk.
    /// `more`: steps after this one that may run in the same threaded pass (see force_pass);
    /// returns how many did.
    std::size_t compute_forces(bool end_step = false, bool check = false, bool begin_next = false, std::size_t more = 0) {
        const double t0 = profile_now();
        // begin_ahead_: the step's begin pass runs inside its force sweep (one thread); the last
        // force pass found that no rebuild, sort or new wall list is due, and the frame estimate
        // of the neighbour search follows after the sweep (VerletList::keep)
        if (!begin_ahead_ && options_.sort_every > 0 && step_ % options_.sort_every == 0 && step_ != last_sort_step_) {
            sort_particles();
            last_sort_step_ = step_;
        }
        const Domain domain = boundary_.domain();
        const double t1 = profile_now();
        bool rebuilt = false;
        // the frame shift the last begin pass measured with (for the ahead decision; the
        // update below moves it on)
        if constexpr (begins_ahead) {
            if (!begin_ahead_) begin_shift_ = neighbours_.frame_shift();
        }
        if (begin_ahead_) {
            rebuilt = false;
        } else if constexpr (RangedNeighbourSearch<Neighbours>) {
            // the displacement test already ran in the begin pass when moved_known_
            rebuilt = moved_known_ ? neighbours_.update(p_, domain, pairs_,
                                                        std::any_of(moved_.begin(), moved_.end(), [](auto m) { return m != 0; }))
                                   : neighbours_.update(p_, domain, pairs_);
        } else {
            rebuilt = neighbours_.update(p_, domain, pairs_);
        }
        moved_known_ = false;
        const double t_list = profile_now();
        if (rebuilt || !wall_lists_current_) build_wall_candidates();
        const double t_walls = profile_now();
        if constexpr (begins_ahead) {
            if (rebuilt) {  // the new list's reference is the current positions (frame shift reset)
                begin_max2_ = 0.0;
                begin_shift_ = neighbours_.frame_shift();
                for (ChunkScratch& sc : scratch_) sc.begin_max2[step_ & 1u] = 0.0;
            }
        }
        touching_.resize(pairs_.size());
        if (rebuilt || chunk_.size() != static_cast<std::size_t>(options_.threads) + 1 || chunk_.back() != p_.size() ||
            pair_chunk_.back() != pairs_.size())
            build_chunks();
        if (!pairs_.segmented_as(pair_chunk_)) pairs_.resegment(pair_chunk_);  // a segment of springs per chunk
        const double t_chunks = profile_now();
        if constexpr (begins_ahead) {
            if ((begin_ahead_enabled() || threads_begin_ahead()) &&
                (rebuilt || begin_order_chunks_ != chunk_ || begin_order_pairs_ != pairs_.size()))
                build_begin_order();
        }
        if (options_.profile) {
            const double t2 = profile_now();
            profile_.sort += t1 - t0;
            (rebuilt ? profile_.neighbour_build : profile_.neighbour_check) += t2 - t1;
            profile_.rebuilds += rebuilt ? 1 : 0;
            if (rebuilt) {
                profile_.rebuild_list += t_list - t1;
                profile_.rebuild_walls += t_walls - t_list;
                profile_.rebuild_chunks += t_chunks - t_walls;
                profile_.rebuild_begin_order += t2 - t_chunks;
            }
        }
        moved_.resize(chunk_.size() - 1);
        decide_near(rebuilt);
        const std::size_t continued =
            dispatch_force_pass(domain, end_step, check, begin_next, more, std::make_integer_sequence<unsigned, 8>{});
        if (begun_) moved_known_ = RangedNeighbourSearch<Neighbours>;
        return continued;
    }

    /// Everything the per-pair kernel reads (contact/pair_contact.hpp).
    using PairView = granular::PairView<parameters>;
    static_assert(std::is_same_v<PairList::index_type, std::uint32_t>, "PairView reads the list as 32-bit indices");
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
        return {pairs_.first.data(), pairs_.second.data(), p_.x.data(), p_.y.data(),
                p_.z.data(), p_.vx.data(), p_.vy.data(), p_.vz.data(), p_.wx.data(), p_.wy.data(), p_.wz.data(),
                p_.radius.data(), p_.mass.data(), p_.species.data(), tables_.pair.data(), tables_.species_count,
                domain.periods(), half_periods(domain), history_dt_,
                options_.max_overlap_fraction};
    }

    /// The pair kernel runs several contacts at a time in vector lanes for the paper's law: eight
    /// in AVX-512 lanes on a target with AVX-512F (linear_spring_dashpot_x8.hpp), else four in
    /// AVX2 lanes on a target with AVX2 (linear_spring_dashpot_x4.hpp); the same bits as
    /// pair_contact either way. Other targets and other laws take the scalar path.
#if defined(__AVX512F__)
    using LawInLanes = PaperLawInLanes8;
#elif defined(__AVX2__)
    using LawInLanes = PaperLawInLanes4;
#endif
#if defined(__AVX512F__) || defined(__AVX2__)
    static constexpr bool contacts_in_lanes = std::is_same_v<Contact, LinearSpringDashpot>;
#else
    static constexpr bool contacts_in_lanes = false;
#endif

    /// Pass 1 of the pair loop: touching[k] = 1 when pair k overlaps (touch_test.hpp, which says
    /// why a separate pass; in AVX2 lanes where the target has them). Pairs [begin, end) of
    /// chunk c, with the near list (decide_near): over its pairs only, or building it.
    template <unsigned Periodic>
    void mark_touching(const PairView& v, std::size_t begin, std::size_t end, std::size_t c) noexcept {
        ChunkScratch& s = scratch_[c];
        if (s.near_mode == NearMode::listed) {
            const std::uint32_t* near = near_.data() + pair_chunk_[c];
            const std::uint32_t* from = std::lower_bound(near, near + s.near_count, begin);
            const std::uint32_t* to = std::lower_bound(from, near + s.near_count, end);
            mark_touching_listed_pairs<Periodic>(v, from, static_cast<std::size_t>(to - from), touching_.data());
        } else if (s.near_mode == NearMode::build && begin == s.near_built_to) {
            s.near_count += mark_touching_and_near<Periodic>(v, begin, end, options_.near_pair_gap, touching_.data(),
                                                             near_.data() + pair_chunk_[c] + s.near_count);
            s.near_built_to = end;
        } else {
            if (s.near_mode == NearMode::build) s.near_valid = false;  // ranges not in a row: no list
            granular::mark_touching<Periodic>(v, begin, end, touching_.data());
        }
    }
    /// The near list may run: fused passes (they measure the travel and the positions' extent),
    /// a gap; on threads, steps whose next drift the step before bounds (threads_begin_ahead:
    /// the end pass measures it).
    [[nodiscard]] bool near_list_enabled() const noexcept {
        return fused_begin && options_.near_pair_gap > 0.0 && (options_.threads == 1 || threads_begin_ahead());
    }
    /// Chunk c's next touch test builds its segment of the near list (decide_near).
    void start_near_build(std::size_t c) noexcept {
        ChunkScratch& s = scratch_[c];
        s.near_mode = NearMode::build;
        s.near_count = 0;
        s.near_built_to = pair_chunk_[c];
        s.near_travel = 0.0;
        s.near_valid = true;
        if (c == 0 && options_.profile) ++profile_.near_builds;  // (chunk 0's, by thread 0)
    }
    /// Before a force pass: how its touch test runs.
    /// One thread: over the near list when the Verlet list was kept, the near list is valid,
    /// and all the steps' relative travel since its build stays below near_pair_gap (less a
    /// margin of 1e-10 D for the rounding of the distances); else over the whole list,
    /// building the near list. A step whose begin pass is done adds the travel that pass
    /// measured; a step that begins ahead in its sweep adds the last end pass's bound on it
    /// (near_next_travel_; a step that did neither builds).
    /// Threads: each chunk builds its segment of the near list in the first step of a parallel
    /// region; the steps after it decide between two steps (decide_near_next).
    void decide_near(bool rebuilt) {
        for (ChunkScratch& s : scratch_) s.near_mode = NearMode::all;
        if constexpr (fused_begin) {
            const bool threads = chunk_.size() != 2;
            const double ahead_travel = std::exchange(near_next_travel_, std::numeric_limits<double>::infinity());
            if (!near_list_enabled() || scratch_.empty()) {
                for (ChunkScratch& s : scratch_) s.near_valid = false;
                return;
            }
            near_.resize(pairs_.size());
            if (threads) {
                for (std::size_t c = 0; c + 1 < chunk_.size(); ++c) start_near_build(c);
                return;
            }
            if (begin_ahead_) {  // this step's drift is still to come: the last pass bounded it
                keep_or_build_near(0, !rebuilt, ahead_travel);
                return;
            }
            PositionSums& m = scratch_[0].checks.positions[position_slot_];
            const bool measured = m.motion_known && !m.motion_missing;
            m.motion_known = false;  // one step's travel, counted once
            keep_or_build_near(0, !rebuilt && measured, range_length(m.motion_lo, m.motion_hi) * (1.0 + 1e-9));
        }
    }
    /// Chunk c's next touch test: over its near list when the list may hold (`holds`), its
    /// build was whole (range after range over the chunk's pairs), and the relative travel
    /// since the build, `travel` [D] more, stays below near_pair_gap less 1e-10 D (the rounding
    /// of the distances); else over the whole list, building the segment again.
    void keep_or_build_near(std::size_t c, bool holds, double travel) noexcept {
        ChunkScratch& s = scratch_[c];
        if (holds && s.near_valid && s.near_built_to == pair_chunk_[c + 1]) {
            s.near_travel += travel;
            if (s.near_travel + 1e-10 < options_.near_pair_gap) {
                s.near_mode = NearMode::listed;
                if (c == 0 && options_.profile) ++profile_.near_steps;  // (chunk 0's, by thread 0)
                return;
            }
        }
        start_near_build(c);
    }
    /// Threads, between two steps of a parallel region, by chunk c's thread: how the chunk's
    /// touch test runs in the next step, from `travel`, a bound on that step's relative travel
    /// of any two grains [D] (next_relative_travel); a list the last step did not run holds no more.
    void decide_near_next(std::size_t c, double travel) noexcept {
        keep_or_build_near(c, scratch_[c].near_mode != NearMode::all, travel);
    }
    /// What an end pass measures of the next begin pass's drift (next_drift): the largest
    /// square [D^2] and, per axis, the smallest and largest component [D]. The ranged
    /// integrators' end_step_drift2 gives the square only: the ranges stay empty (lo > hi),
    /// and an empty range's spread is infinite (range_length).
    struct NextDriftBound {
        static constexpr double inf_ = std::numeric_limits<double>::infinity();
        double max2 = 0.0;
        std::array<double, 3> lo{inf_, inf_, inf_}, hi{-inf_, -inf_, -inf_};
        void merge(const NextDriftBound& o) noexcept {
            max2 = std::max(max2, o.max2);
            for (std::size_t a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], o.lo[a]);
                hi[a] = std::max(hi[a], o.hi[a]);
            }
        }
    };
    /// The length of the diagonal of the box [lo, hi] (per axis): a bound on the distance
    /// between two points in it; infinite for an empty box (hi - lo = -inf).
    static double range_length(const std::array<double, 3>& lo, const std::array<double, 3>& hi) noexcept {
        double length2 = 0.0;
        for (std::size_t a = 0; a < 3; ++a) length2 += (hi[a] - lo[a]) * (hi[a] - lo[a]);
        return std::sqrt(length2);
    }
    /// A bound on the next step's relative travel of any two grains [D] (threads, and one-thread
    /// steps that begin ahead), from the end pass's bound of the next drift (every chunk's on
    /// threads) and the extent of the positions it starts from (PositionSums::extent): the
    /// smaller of twice the largest drift and the norm of the per-axis spreads of the drifts
    /// (|d_i - d_j| per axis is at most hi - lo), with the rounding of the bound (1e-9 of it),
    /// of the drifts' components against the begin pass's (1e-9 of the largest drift) and of
    /// the drift's addition at coordinates up to that extent (2^-53 of it per axis and grain).
    static double next_relative_travel(const NextDriftBound& next, double extent) noexcept {
        const double drift = std::sqrt(next.max2);
        return std::min(2.0 * drift, range_length(next.lo, next.hi)) * (1.0 + 1e-9) + 1e-9 * drift + std::ldexp(extent + drift, -50);
    }
    /// The first k in [k, end) with a[k] or b[k] non-zero (end if none): 8 flags per test.
    static std::size_t next_flagged(const std::uint8_t* a, const std::uint8_t* b, std::size_t k,
                                    std::size_t end) noexcept {
        if constexpr (std::endian::native == std::endian::little) {
            for (; k + 8 <= end; k += 8) {
                std::uint64_t x = 0, y = 0;
                std::memcpy(&x, a + k, 8);
                std::memcpy(&y, b + k, 8);
                if (const std::uint64_t m = x | y; m != 0) return k + static_cast<std::size_t>(std::countr_zero(m) >> 3);
            }
        }
        for (; k < end; ++k)
            if ((a[k] | b[k]) != 0) return k;
        return end;
    }
    /// Pairs of [begin, end) that mark_touching found touching (a vectorised byte sum; counting
    /// inside mark_touching was measured 5 % slower on its loop).
    [[nodiscard]] std::size_t count_touching(std::size_t begin, std::size_t end) const noexcept {
        const std::uint8_t* touching = touching_.data();
        std::uint32_t count = 0;
        for (std::size_t k = begin; k < end; ++k) count += touching[k];
        return count;
    }


    // ---- Pair forces: one fixed summation order, any number of threads -------------------
    // The half list is ordered by `first` (rows). Each particle's force is summed as
    //   F_i = m_i g + sum_{k: second[k] = i} (-f_k)  [increasing k]  + (sum_{k in row i} f_k)
    // (the row sum starts from zero), torques alike. A serial pass over the rows gives exactly
    // this order. The threaded pass splits the rows into chunks of whole rows; a thread
    // computes its pairs once (springs streamed from its segment of the pair list) and
    // records the contributions to `second` particles and its row sums; after a barrier each
    // thread adds, to its own particles, the records of earlier chunks, then its own, then
    // its row sums: the same additions in the same order, so the trajectory does not depend
    // on the thread count.

    /// What pair k adds (negated) to its `second` particle j: f_k and r_j n x F_t.
    struct SecondShare {
        std::uint32_t j;
        Vec3 force, torque;
    };
    /// Row sum of particle i: sum of f_k and of n x F_t over its touching pairs.
    struct RowShare {
        std::uint32_t i;
        Vec3 force, n_cross_ft;
    };
    /// Run-time check sums of a chunk. The position sums come from the begin pass, right after
    /// the drift while the positions are in cache (positions do not change until the check; a
    /// sort only permutes them, and these sums do not depend on the order); the velocity sums
    /// from the end pass, after the kick.
    struct PositionSums {
        double finite = 0.0;          ///< sum of x + y + z (finiteness)
        std::vector<double> closest;  ///< per wall: smallest signed distance of a centre
        /// the fused begin pass: per axis, the smallest and largest displacement of a grain
        /// in the step [D] (before the wrap), for the near list (decide_near)
        /// (known: a block measured them; missing: a block did not)
        std::array<double, 3> motion_lo{}, motion_hi{};
        bool motion_known = false, motion_missing = false;
        double extent = 0.0;  ///< the fused begin pass: largest |coordinate| of a centre [D]
    };
    struct CheckSums {
        double finite = 0.0, kinetic = 0.0;  ///< end pass: sum of w (finiteness), 2 x kinetic energy
        /// begin pass: the sums of the current positions are in positions[position_slot_]; the
        /// next begin pass writes the other slot, so that threads may start it while the
        /// others still judge this step's checks
        std::array<PositionSums, 2> positions;
    };
    /// The begin pass runs over ranges of particles: per chunk and cache block, fused into the
    /// force pass of the step before (chunk by chunk, or block by block on one thread).
    static constexpr bool ranged_begin = RangedIntegrator<Integ> && RangedBoundary<Bound>;
    /// The begin pass computes the position sums (else the end pass of a check step does).
    static constexpr bool positions_summed_in_begin_pass = ranged_begin;
    /// On one thread a step's begin pass may run inside its force sweep, ahead of the rows that
    /// read each block, when the last force pass could bound every grain's next displacement
    /// (an integrator with end_step_drift2, a neighbour search with the one-step-ahead test, and
    /// a list the simulator may keep without a rebuild). When that test cannot exclude a
    /// rebuild, the next step runs its begin pass on its own, with the exact test, as before:
    /// the rebuilds happen at the same steps either way.
    static constexpr bool begins_ahead = ranged_begin && DriftBoundIntegrator<Integ> &&
                                         AheadNeighbourSearch<Neighbours> && keeps_list<Neighbours>;
    /// The ahead begin pass takes the frame estimate's sample of each block while it is in
    /// cache (the sampled grains' positions and references are strided: ~30 us of cache misses
    /// per step at 1.5e5 grains when keep() reads them afterwards).
    static constexpr bool samples_frame = begins_ahead && SampledKeepNeighbourSearch<Neighbours>;
    struct NoFrameSample {
        void merge(const NoFrameSample&) noexcept {}
    };
    template <class N>
    struct FrameSampleOf {
        using type = NoFrameSample;
    };
    template <class N>
        requires SampledKeepNeighbourSearch<N>
    struct FrameSampleOf<N> {
        using type = typename N::FrameSample;
    };
    using FrameSample = typename FrameSampleOf<Neighbours>::type;
    /// The rows of the pair list that read a grain far before them (across a periodic seam when
    /// the seam's axis is the slowest of the sort) have their `second` from begin_tail_ on: the
    /// ahead begin pass does those grains first. Per chunk of the force pass, in cache blocks
    /// from the chunk's start: begin_need_[begin_block_at_[c] + q], the grain the ahead begin
    /// must have reached (in pair order, the tail aside) before the rows of chunk c's block q
    /// run; reads_tail_[c]: chunk c's rows read tail grains of a later chunk.
    void build_begin_order() {
        const std::size_t n = p_.size(), C = chunk_.size() - 1;
        const auto *first = pairs_.first.data(), *second = pairs_.second.data();
        constexpr std::size_t reach = 4 * block_size;  // beyond it a pair's `second` counts as far
        std::size_t tail = n;
        const std::size_t np = pairs_.size();
        [[maybe_unused]] const int T = rebuild_team();  // (read with OpenMP only)
#pragma omp parallel for schedule(static) num_threads(T) if (T > 1) reduction(min : tail)
        for (std::size_t k = 0; k < np; ++k)
            if (second[k] >= first[k] + reach) tail = std::min<std::size_t>(tail, second[k]);
        begin_block_at_.assign(C + 1, 0);
        for (std::size_t c = 0; c < C; ++c)
            begin_block_at_[c + 1] = begin_block_at_[c] + (chunk_[c + 1] - chunk_[c] + block_size - 1) / block_size;
        begin_need_.assign(begin_block_at_[C], 0);
        reads_tail_.assign(C, 0);
        std::size_t span = block_size;  // grains begun but not kicked: [block start, need)
#pragma omp parallel for schedule(static, 1) num_threads(T) if (T > 1) reduction(max : span)
        for (std::size_t c = 0; c < C; ++c) {
            const std::size_t b = chunk_[c], e = chunk_[c + 1];
            std::size_t* need = begin_need_.data() + begin_block_at_[c];
            for (std::size_t k = pair_chunk_[c]; k < pair_chunk_[c + 1]; ++k) {
                if (second[k] >= tail) {
                    if (second[k] >= e) reads_tail_[c] = 1;
                    continue;
                }
                std::size_t& q = need[(first[k] - b) / block_size];
                q = std::max<std::size_t>(q, second[k] + 1u);
            }
            std::size_t reached = b;
            for (std::size_t q = 0; q < begin_block_at_[c + 1] - begin_block_at_[c]; ++q) {
                reached = std::max({reached, need[q], std::min(e, b + (q + 1) * block_size)});
                need[q] = reached;
                span = std::max(span, reached - (b + q * block_size));
            }
        }
        begin_tail_ = tail;
        begin_span_ = span;
        begin_order_chunks_ = chunk_;
        begin_order_pairs_ = pairs_.size();
    }
    /// Chunk c's grains from here on are in the tail (begun first by the ahead begin).
    [[nodiscard]] std::size_t near_end(std::size_t c) const noexcept {
        return std::clamp(begin_tail_, chunk_[c], chunk_[c + 1]);
    }
    /// The ahead begin pass is compiled (begins_ahead) and chosen (one thread, enough grains).
    [[nodiscard]] bool begin_ahead_enabled() const noexcept {
        return begins_ahead && options_.threads == 1 && p_.size() >= options_.begin_ahead_min_particles;
    }
    /// On threads: the steps after the first of a parallel region may begin ahead in their
    /// pair sweep, each chunk ahead of its own rows (compiled and enough grains).
    [[nodiscard]] bool threads_begin_ahead() const noexcept {
        return begins_ahead && options_.threads > 1 && p_.size() >= options_.threads_begin_ahead_min_particles;
    }
    /// May the step after this one begin ahead in its sweep, as far as sorting and the wall
    /// lists go? (The rebuild test is the displacement bound of the force pass.)
    [[nodiscard]] bool next_step_may_begin_ahead() const noexcept { return step_after_may_begin_ahead(step_); }
    [[nodiscard]] bool step_after_may_begin_ahead(std::size_t step) const noexcept {
        const std::size_t next = step + 1;
        if (options_.sort_every > 0 && next % options_.sort_every == 0 && next != last_sort_step_) return false;
        return wall_lists_current_;
    }
    /// How a force pass's touch test runs over a chunk's pairs (decide_near): the whole list,
    /// the whole list while building the near list, or the near list only.
    enum class NearMode : std::uint8_t { all, build, listed };
    /// Per chunk of particles: the records of the threaded pass and the chunk's reductions;
    /// aligned to cache lines so that threads never write to the same line.
    struct alignas(64) ChunkScratch {
        std::vector<SecondShare> local, remote;  ///< second in this chunk / in a later chunk
        std::vector<RowShare> rows;
        /// The records of the chunk's head [chunk start, settled_from_) (second / row in it),
        /// apart from the others: the thread before reads them while this chunk's sweep goes
        /// on and records its tail, whose appends must not move them (a reallocation would).
        std::vector<SecondShare> head_local;
        std::vector<RowShare> head_rows;
        /// the springs this evaluation writes for the chunk's pairs (swapped with the pair
        /// list's segment afterwards); spring_read / spring_written: cursors in the old / new
        std::vector<Vec3> next_springs;
        std::size_t spring_read = 0, spring_written = 0;
        std::size_t contacts = 0, wall_contacts = 0;
        double excess = -std::numeric_limits<double>::infinity();
        double wall_excess = -std::numeric_limits<double>::infinity();
        CheckSums checks;
        /// threads_begin_ahead: the chunk's largest squared displacement since the list was
        /// built, measured by the begin pass of a step of that parity; the bound of the next
        /// drift of its last end pass
        std::array<double, 2> begin_max2{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
        std::array<NextDriftBound, 2> next_drift{};  ///< by the parity of the step whose end pass measured it
        FrameSample frame;  ///< the frame estimate's sample of the chunk's ahead begin pass (samples_frame)
        ForceRing ring;     ///< the chunk's forces on a ring step (rings_forces)
        double busy = 0.0;   ///< seconds spent on this chunk since the chunks were built (waits excluded)
        /// of which in the pair phase (body forces, pairs, an ahead begin pass; with a full team
        /// the settled grains' walls and kicks), what the chunks are balanced on when a
        /// barrier follows it (balance_whole_step_)
        double pair_busy = 0.0;
        double progress_wait = 0.0;  ///< seconds its thread waited for other chunks' begin pass or pair phase
        double model = 0.0;  ///< model cost of this chunk when built
        /// The near list's segment of this chunk (decide_near): how its next touch test runs;
        /// its near pairs at near_[pair_chunk_[c], + near_count), increasing; the pair its
        /// build has reached (a build runs range after range from the chunk's first pair);
        /// whether the build holds (its ranges came in a row); the relative travel [D] since it.
        NearMode near_mode = NearMode::all;
        std::size_t near_count = 0, near_built_to = 0;
        bool near_valid = false;
        double near_travel = 0.0;
    };

    /// Chunks of whole rows, each with its thread's share of the work (rebalance_shares): a
    /// particle costs like 8 list pairs, a touched pair (touching at the last evaluation) like
    /// 24 more. Only the balance depends on this.
    void build_chunks() {
        const auto C = static_cast<std::size_t>(options_.threads);
        const std::size_t n = p_.size(), np = pairs_.size();
        const std::vector<std::size_t> old_chunk = chunk_;
        chunk_.assign(C + 1, 0);
        pair_chunk_.assign(C + 1, 0);
        waits_marked_ = false;  // marked below for C > 1
        chunk_[C] = n;
        pair_chunk_[C] = np;
        scratch_.resize(C);
        if (C > 1) {
            // cost[i]: model cost of rows 0 .. i-1 (integers: exact)
            std::vector<std::uint64_t> cost(n + 1, 0);
            const auto* first = pairs_.first.data();
            const std::uint8_t* touched = pairs_.touched.data();
            // the pairs' costs by row, each thread over a range of whole rows
            const int T = rebuild_team();
            auto row_start_at = [first, np](std::size_t k) {  // the first row boundary at or after k
                while (k > 0 && k < np && first[k] == first[k - 1]) ++k;
                return k;
            };
#pragma omp parallel for schedule(static) num_threads(T) if (T > 1)
            for (int t = 0; t < T; ++t) {
                const std::size_t kb = row_start_at(np * static_cast<std::size_t>(t) / static_cast<std::size_t>(T));
                const std::size_t ke = row_start_at(np * static_cast<std::size_t>(t + 1) / static_cast<std::size_t>(T));
                for (std::size_t k = kb; k < ke; ++k) cost[first[k] + 1] += touched[k] != 0 ? 25u : 1u;
            }
            for (std::size_t i = 0; i < n; ++i) cost[i + 1] += cost[i] + 8u;
            // each chunk's share of the model cost follows the measured speed of its thread
            if (chunk_share_.size() != C) chunk_share_.assign(C, 1.0 / static_cast<double>(C));
            if (chunk_times_valid_ && old_chunk.size() == C + 1 && old_chunk.back() == n) {
                std::vector<double> model(C), busy(C);
                for (std::size_t c = 0; c < C; ++c) {
                    model[c] = scratch_[c].model;
                    busy[c] = balance_whole_step_ ? scratch_[c].busy : scratch_[c].pair_busy;
                }
                rebalance_shares(chunk_share_, model, busy);
            }
            // chunk c ends at the first row boundary where the cost reaches the shares of 0 .. c
            const auto total = static_cast<double>(cost[n]);
            double cut = 0.0;
            for (std::size_t c = 1; c < C; ++c) {
                cut += total * chunk_share_[c - 1];
                const auto at = std::lower_bound(cost.begin() + 1, cost.end(), cut,
                                                 [](std::uint64_t v, double x) { return static_cast<double>(v) < x; });
                chunk_[c] = std::clamp(static_cast<std::size_t>(at - cost.begin()), chunk_[c - 1], n);
            }
            // model cost of each new chunk, for the next correction
            for (std::size_t q = 0; q < C; ++q) {
                scratch_[q].model = static_cast<double>(cost[chunk_[q + 1]] - cost[chunk_[q]]);
                scratch_[q].busy = scratch_[q].pair_busy = 0.0;
            }
            chunk_times_valid_ = true;
            for (std::size_t q = 1; q < C; ++q)
                pair_chunk_[q] = static_cast<std::size_t>(
                    std::lower_bound(pairs_.first.begin(), pairs_.first.end(), chunk_[q]) - pairs_.first.begin());
            mark_waiting_particles();
            // records are made for touching pairs only: room for what the touched pairs of the
            // last evaluation would record in the new chunk, + 25 % for contacts that begin
            // (chunk by chunk on the team: each thread reserves its own chunk's records)
#pragma omp parallel for schedule(static, 1) num_threads(T) if (T > 1)
            for (std::size_t q = 0; q < C; ++q) {
                std::size_t local = 0, remote = 0, rows = 0, head_local = 0, head_rows = 0;
                const std::size_t head_end = settled_from_[q];
                for (std::size_t k = pair_chunk_[q], row = n; k < pair_chunk_[q + 1]; ++k) {
                    if (!pairs_.touched[k]) continue;
                    const std::size_t i = pairs_.first[k], j = pairs_.second[k];
                    if (j >= chunk_[q + 1]) ++remote;
                    else if (waits_for_records_[j]) ++(j < head_end ? head_local : local);
                    if (i != row && waits_for_records_[i]) {
                        ++(i < head_end ? head_rows : rows);
                        row = i;
                    }
                }
                auto& s = scratch_[q];
                // a buffer grown far beyond this (by doubling, or for other chunks) is released
                auto fit = [&](auto& records, std::size_t r, std::size_t spare = 64) {
                    r += r / 4 + spare;
                    if (records.capacity() > 2 * r) std::remove_reference_t<decltype(records)>().swap(records);
                    records.reserve(r);
                };
                fit(s.local, local);
                fit(s.rows, rows);
                fit(s.remote, remote);
                fit(s.head_local, head_local, 8);  // (a chunk's head is a few layers of grains)
                fit(s.head_rows, head_rows, 8);
            }
        }
        // sized here (no allocation in the parallel passes); the values of this step's begin pass stay
        for (auto& s : scratch_)
            for (auto& slot : s.checks.positions)
                if (slot.closest.size() != boundary_.walls().size())
                    slot.closest.assign(boundary_.walls().size(), std::numeric_limits<double>::infinity());
    }

    /// waits_for_records_[j] = 1 when some pair of an earlier chunk has `second` j: then j's
    /// additions must wait for that chunk's records (they come first in pair order), and its own
    /// chunk records them too. Every other particle receives its additions from its own chunk
    /// only, in pair order: the threaded pass adds them at once, as the serial pass does.
    void mark_waiting_particles() {
        const std::size_t C = chunk_.size() - 1;
        waits_for_records_.assign(p_.size(), 0);
        const auto* second = pairs_.second.data();
        std::uint8_t* waits = waits_for_records_.data();
        [[maybe_unused]] const int T = rebuild_team();  // (read with OpenMP only)
        // chunk by chunk on the team; two chunks may mark the same grain (the same value:
        // relaxed atomic stores, so that it is no data race)
#pragma omp parallel for schedule(static, 1) num_threads(T) if (T > 1)
        for (std::size_t c = 0; c < C; ++c)
            for (std::size_t k = pair_chunk_[c]; k < pair_chunk_[c + 1]; ++k)
                if (second[k] >= chunk_[c + 1]) std::atomic_ref<std::uint8_t>(waits[second[k]]).store(1, std::memory_order_relaxed);
        // Chunk c's waiting grains: those near its start (reached from the chunk before), and,
        // when a periodic axis is the slowest of the sort, those across its seam, near the end of
        // the last chunk (reached from chunk 0's rows). Split at the chunk's middle: its head
        // [chunk_[c], settled_from_[c]) holds the waiting grains of its first half, its tail
        // [settled_to_[c], chunk_[c + 1]) those of its second half; the grains between are
        // settled. The thread before finishes the head (post_pair_overlapped), the chunk's own
        // thread the tail after its sweep (tail_after_sweep).
        settled_from_.assign(C, 0);
        settled_to_.assign(C, 0);
#pragma omp parallel for schedule(static, 1) num_threads(T) if (T > 1)
        for (std::size_t c = 0; c < C; ++c) {
            const std::size_t mid = chunk_[c] + (chunk_[c + 1] - chunk_[c]) / 2;
            std::size_t from = chunk_[c], to = chunk_[c + 1];
            for (std::size_t i = chunk_[c]; i < mid; ++i)
                if (waits_for_records_[i]) from = i + 1;
            for (std::size_t i = chunk_[c + 1]; i > mid; --i)
                if (waits_for_records_[i - 1]) to = i - 1;
            settled_from_[c] = from;
            settled_to_[c] = to;
        }
        waits_marked_ = true;
    }

    /// The pairs of chunk c: mark touching, evaluate them, and either add the forces at once
    /// (Buffered = false: one chunk, serial; or a particle no earlier chunk reaches) or record
    /// them for the second pass.
    template <unsigned Periodic, bool Buffered>
    void pair_rows(const PairView& v, std::size_t c) noexcept {
        ChunkScratch& s = scratch_[c];
        start_chunk_pairs(s);
        pair_rows<Periodic, Buffered>(v, pair_chunk_[c], pair_chunk_[c + 1], chunk_[c + 1], s, c);
        finish_springs(s, c);
    }
    /// The same in cache blocks of grains from the chunk's start, with after_rows(at, to) after
    /// the rows of each block [at, to) (the overlapped post-pair phase).
    template <unsigned Periodic, class AfterRows>
    void pair_rows_in_blocks(const PairView& v, std::size_t c, AfterRows&& after_rows) noexcept {
        ChunkScratch& s = scratch_[c];
        start_chunk_pairs(s);
        std::size_t kb = pair_chunk_[c];
        for (std::size_t at = chunk_[c]; at < chunk_[c + 1]; at += block_size) kb = block_rows<Periodic>(v, c, at, kb, after_rows);
        finish_springs(s, c);
    }
    /// The rows of chunk c's block from grain `at` (block_size grains, or to the chunk's end),
    /// its pairs from kb on, then after_rows(at, end of the block); returns the next block's kb.
    template <unsigned Periodic, class AfterRows>
    std::size_t block_rows(const PairView& v, std::size_t c, std::size_t at, std::size_t kb, AfterRows& after_rows,
                           bool ring = false) noexcept {
        const std::size_t e = chunk_[c + 1], to = std::min(e, at + block_size);
        const auto* first = pairs_.first.data();
        const auto ke = static_cast<std::size_t>(std::lower_bound(first + kb, first + pair_chunk_[c + 1], to) - first);
        if (ring) pair_rows<Periodic, true, true>(v, kb, ke, e, scratch_[c], c);
        else pair_rows<Periodic, true>(v, kb, ke, e, scratch_[c], c);
        after_rows(at, to);
        return ke;
    }
    /// A chunk's pair evaluation starts: no records, contacts or overlap yet, springs from the start.
    static void start_chunk_pairs(ChunkScratch& s) noexcept {
        s.local.clear();
        s.remote.clear();
        s.rows.clear();
        s.head_local.clear();
        s.head_rows.clear();
        s.contacts = 0;
        s.excess = -std::numeric_limits<double>::infinity();
        start_springs(s);
    }
    /// Cursors of the evaluation of a chunk's springs: read from the old, write to the new.
    static void start_springs(ChunkScratch& s) noexcept { s.spring_read = s.spring_written = 0; }
    /// The chunk's springs are complete: they become its segment of the pair list.
    void finish_springs(ChunkScratch& s, std::size_t c) noexcept {
        PairList::SpringSegment& seg = pairs_.segment(c);
        seg.springs.swap(s.next_springs);
        seg.count = s.spring_written;
    }
    /// The rows in pairs [kb, ke) (whole rows, in segment c of the springs); e = end of the
    /// chunk's particles. Adds to the chunk's contact count and overlap excess. A pair that
    /// touched and no longer does drops its spring; one that starts touching starts from zero.
    /// Ring: the forces go to the ring's slots (ring steps).
    template <unsigned Periodic, bool Buffered, bool Ring = false>
    void pair_rows(const PairView& v, std::size_t kb, std::size_t ke, std::size_t e, ChunkScratch& s,
                   std::size_t c) noexcept {
        mark_touching<Periodic>(v, kb, ke, c);
        const std::size_t now = count_touching(kb, ke);
        // room for every spring written here (grows rarely: the buffers are kept)
        if (s.spring_written + now > s.next_springs.size())  // by a quarter, reserved exactly
            resize_exactly(s.next_springs,
                           std::max(s.spring_written + now, s.next_springs.size() + s.next_springs.size() / 4 + 64));
        const std::uint8_t* touching = touching_.data();
        std::uint8_t* had = pairs_.touched.data();
        const Vec3* old_spring = pairs_.segment(c).springs.data();
        Vec3* new_spring = s.next_springs.data();
        std::size_t read = s.spring_read, written = s.spring_written;
        ForceRing* ring = &s.ring;  // chunk c's (its direct additions go to its own grains only)
        const ForceColumns F = force_columns<Ring>(ring);  // (not a structured binding: clang 14 cannot capture one)
        double *fx = F.fx, *fy = F.fy, *fz = F.fz, *tx = F.tx, *ty = F.ty, *tz = F.tz;
        auto at = [ring](std::size_t i) noexcept { return force_index<Ring>(ring, i); };
        const std::uint8_t* waits = waits_for_records_.data();
        // the chunk's head (its records apart: ChunkScratch::head_local, head_rows)
        const std::size_t head_end = Buffered ? settled_from_[c] : 0;
        double excess = -std::numeric_limits<double>::infinity();
        constexpr std::size_t none = std::numeric_limits<std::size_t>::max();
        std::size_t row = none;
        Vec3 row_f{}, row_t{};
        auto flush = [&] {
            if (row == none) return;
            if (Buffered && waits[row] != 0) {
                (row < head_end ? s.head_rows : s.rows).push_back({static_cast<std::uint32_t>(row), row_f, row_t});
            } else {
                const double ri = v.radius[row];
                const std::size_t q = at(row);
                fx[q] += row_f.x; fy[q] += row_f.y; fz[q] += row_f.z;
                tx[q] -= ri * row_t.x; ty[q] -= ri * row_t.y; tz[q] -= ri * row_t.z;
            }
        };
        // the contact's forces, in pair order: the same additions in the same order on every path
        auto add_contact = [&](std::size_t i, std::size_t j, const Vec3& f, const Vec3& nxf) {
            if (i != row) {
                flush();
                row = i;
                row_f = row_t = Vec3{};
            }
            const double rj = v.radius[j];
            const Vec3 tj{rj * nxf.x, rj * nxf.y, rj * nxf.z};
            if (Buffered && (j >= e || waits[j] != 0)) {
                (j >= e ? s.remote : j < head_end ? s.head_local : s.local).push_back({static_cast<std::uint32_t>(j), f, tj});
            } else {
                const std::size_t q = at(j);
                fx[q] -= f.x; fy[q] -= f.y; fz[q] -= f.z;
                tx[q] -= tj.x; ty[q] -= tj.y; tz[q] -= tj.z;
            }
            row_f += f;
            row_t += nxf;
        };
        // only pairs that touch now or held a spring need work (about 1 in 14 in the chute):
        // jump from one to the next, 8 flags at a time
#if defined(__AVX512F__) || defined(__AVX2__)
        if constexpr (contacts_in_lanes) {
            // the paper's law W contacts at a time (LawInLanes), in batches of up to
            // batch_size: springs in, kernel, then the forces in pair order
            constexpr std::size_t W = LawInLanes::width, batch_size = 64;
            static_assert(batch_size % W == 0);
            alignas(64) std::array<std::uint32_t, batch_size> batch_i{}, batch_j{};
            alignas(64) std::array<typename LawInLanes::lanes_type, batch_size / W> lanes;
            typename LawInLanes::excess_type lane_excess = LawInLanes::no_excess();
            std::size_t in_batch = 0;
            auto run_batch = [&] {
                for (std::size_t q = in_batch; q % W != 0; ++q) {  // fill the last group with its last contact
                    batch_i[q] = batch_i[q - 1];
                    batch_j[q] = batch_j[q - 1];
                    for (int a = 0; a < 3; ++a) lanes[q / W].spring[a][q % W] = lanes[(q - 1) / W].spring[a][(q - 1) % W];
                }
                for (std::size_t g = 0; g * W < in_batch; ++g)
                    LawInLanes::template evaluate<Periodic>(v, batch_i.data() + W * g, batch_j.data() + W * g, lanes[g],
                                                           lane_excess);
                for (std::size_t q = 0; q < in_batch; ++q) {
                    const auto& l = lanes[q / W];
                    const std::size_t u = q % W;
                    new_spring[written++] = Vec3{l.spring[0][u], l.spring[1][u], l.spring[2][u]};
                    add_contact(batch_i[q], batch_j[q], Vec3{l.force[0][u], l.force[1][u], l.force[2][u]},
                                Vec3{l.n_cross_ft[0][u], l.n_cross_ft[1][u], l.n_cross_ft[2][u]});
                }
                in_batch = 0;
            };
            for (std::size_t k = next_flagged(touching, had, kb, ke); k < ke; k = next_flagged(touching, had, k + 1, ke)) {
                if (!touching[k]) {  // the contact ended: drop its spring
                    ++read;
                    had[k] = 0;
                    continue;
                }
                const Vec3 spring = had[k] ? old_spring[read++] : Vec3{};
                had[k] = 1;
                auto& l = lanes[in_batch / W];
                l.spring[0][in_batch % W] = spring.x;
                l.spring[1][in_batch % W] = spring.y;
                l.spring[2][in_batch % W] = spring.z;
                batch_i[in_batch] = v.first[k];
                batch_j[in_batch++] = v.second[k];
                if (in_batch == batch_size) run_batch();
            }
            if (in_batch > 0) run_batch();
            excess = LawInLanes::fold(lane_excess, excess);
        } else
#endif
        {
            for (std::size_t k = next_flagged(touching, had, kb, ke); k < ke; k = next_flagged(touching, had, k + 1, ke)) {
                if (!touching[k]) {  // the contact ended: drop its spring
                    ++read;
                    had[k] = 0;
                    continue;
                }
                // the spring is advanced in place in the new buffer
                Vec3& spring = new_spring[written++];
                if (had[k]) spring = old_spring[read++];
                else spring = Vec3{};
                had[k] = 1;
                const std::size_t i = v.first[k], j = v.second[k];
                Vec3 f, nxf;
                pair_contact<Periodic, Contact>(v, i, j, spring, f, nxf, excess);
                add_contact(i, j, f, nxf);
            }
        }
        flush();
        s.spring_read = read;
        s.spring_written = written;
        s.contacts += now;  // the loop visits every touching pair of [kb, ke)
        s.excess = std::max(s.excess, excess);
    }

    /// Second pass of the threaded pair loop for chunk c (see above), for its grains in [b, e)
    /// (default: all): each grain's records in pair order (earlier chunks' first).
    void add_pair_records(std::size_t c) noexcept { add_pair_records(c, chunk_[c], chunk_[c + 1]); }
    /// Ring: into chunk c's ring (ring steps).
    template <bool Ring = false>
    void add_pair_records(std::size_t c, std::size_t b, std::size_t e) noexcept {
        ForceRing* ring = Ring ? &scratch_[c].ring : nullptr;
        const ForceColumns F = force_columns<Ring>(ring);  // (not a structured binding: clang 14 cannot capture one)
        double *fx = F.fx, *fy = F.fy, *fz = F.fz, *tx = F.tx, *ty = F.ty, *tz = F.tz;
        auto at = [ring](std::size_t i) noexcept { return force_index<Ring>(ring, i); };
        auto add = [&](const SecondShare& r) {
            const std::size_t q = at(r.j);
            fx[q] -= r.force.x; fy[q] -= r.force.y; fz[q] -= r.force.z;
            tx[q] -= r.torque.x; ty[q] -= r.torque.y; tz[q] -= r.torque.z;
        };
        for (std::size_t c2 = 0; c2 < c; ++c2)
            for (const SecondShare& r : scratch_[c2].remote)
                if (r.j >= b && r.j < e) add(r);
        // a grain's records are all in the head's vectors or all in the others: its additions
        // keep their order (earlier chunks', its second shares, its row's)
        const bool whole = b == chunk_[c] && e == chunk_[c + 1];
        const std::size_t head_end = settled_from_[c];
        const bool head = b < head_end, rest = e > head_end;
        const ChunkScratch& s = scratch_[c];
        auto add_seconds = [&](const std::vector<SecondShare>& records) {
            for (const SecondShare& r : records)
                if (whole || (r.j >= b && r.j < e)) add(r);
        };
        const double* rad = p_.radius.data();
        auto add_rows = [&](const std::vector<RowShare>& records) {
            for (const RowShare& r : records) {
                const std::size_t i = r.i;
                if (!whole && (i < b || i >= e)) continue;
                const std::size_t q = at(i);
                fx[q] += r.force.x; fy[q] += r.force.y; fz[q] += r.force.z;
                tx[q] -= rad[i] * r.n_cross_ft.x; ty[q] -= rad[i] * r.n_cross_ft.y; tz[q] -= rad[i] * r.n_cross_ft.z;
            }
        };
        if (head) add_seconds(s.head_local);
        if (rest) add_seconds(s.local);
        if (head) add_rows(s.head_rows);
        if (rest) add_rows(s.rows);
    }

    /// What the overlapped post-pair work of one thread gathers (the walls and end kicks of its
    /// chunk's settled grains in its pair sweep, of its tail and of the next chunk's head after
    /// it): wall contacts, overlap excess, and (profile) seconds of walls and end kicks.
    struct PostPairWork {
        bool end_step = false, check = false;
        NextDriftBound* next = nullptr;  ///< the next drift's bound (bound_next), else null
        ForceMode mode;            ///< the step's (a ring step: the forces in the chunks' rings)
        std::size_t contacts = 0;
        double excess = -std::numeric_limits<double>::infinity();
        double walls = 0.0, end = 0.0;
    };
    /// Walls, then the end kick and check sums, of grains [from, to) (complete as far as pairs
    /// go), in cache blocks from `from`.
    void walls_and_end(std::size_t from, std::size_t to, PostPairWork& w, CheckSums& sums) noexcept {
        if (from >= to) return;
        const double w0 = wall_clock();
        if (w.mode.ring) wall_forces<true>(from, to, w.contacts, w.excess);
        else wall_forces(from, to, w.contacts, w.excess);
        const double w1 = wall_clock();
        if (w.end_step)
            for (std::size_t q = from; q < to; q += block_size)
                end_block(q, std::min(to, q + block_size), w.check, sums, w.next, w.mode);
        w.walls += w1 - w0;
        w.end += wall_clock() - w1;
    }
    /// pairs_done_ counts: 1 once a chunk's pair sweep has passed its waiting grains (their
    /// records, local and rows, are complete: later rows have first >= settled_from_ and add to
    /// later grains only), 2 once the sweep is done (its remote records too; its begin pass).
    static constexpr std::uint64_t waiting_records_done = 1, pair_sweep_done = 2;
    /// Overlapped post-pair phase, the part in chunk c's pair sweep: after the rows of the block
    /// [at, to), the walls and end kick of its settled grains (complete once these rows are:
    /// no earlier chunk adds to them), while the block is in cache, and the signal that the
    /// chunk's waiting grains have their records once the sweep passes them.
    auto settled_after_rows(std::size_t c, std::uint64_t token, PostPairWork& w) noexcept {
        return [this, c, token, &w](std::size_t at, std::size_t to) {
            const std::size_t settled = settled_from_[c];
            if (at <= settled && settled <= to) pairs_done_[c].publish(token, waiting_records_done);
            walls_and_end(std::max(at, settled), std::min(to, settled_to_[c]), w, scratch_[c].checks);
        };
    }
    /// Overlapped post-pair phase, chunk c's tail (settled_to_[c] on: grains that earlier chunks'
    /// rows reach across a periodic seam), by its own thread after its sweep, once the earlier
    /// chunks' sweeps (their remote records) are done: records, walls and end kick.
    void tail_after_sweep(std::size_t c, std::uint64_t token, PostPairWork& w, double& records) noexcept {
        const std::size_t from = settled_to_[c], e = chunk_[c + 1];
        if (from >= e) return;
        wait_for_pairs(0, c, c, token, pair_sweep_done);
        const double r = wall_clock();
        if (w.mode.ring) add_pair_records<true>(c, from, e);
        else add_pair_records(c, from, e);
        records += wall_clock() - r;
        walls_and_end(from, e, w, scratch_[c].checks);
    }
    /// The post-pair phase of chunk c when each thread owns one chunk, with no barrier after the
    /// pair phase. The thread's own settled grains got their walls and end kick in its pair
    /// sweep (settled_after_rows); here it finishes its own tail (tail_after_sweep), then the
    /// next chunk's head of waiting grains (chunk 0 has none; the thread before finishes the
    /// others' heads) once the records they take are complete: their records, walls and kick,
    /// while their force columns are in its cache. (When the next thread kicked them itself,
    /// after a signal that their records were in, their force lines came from the other core:
    /// 12 ns per grain against 2.5 for its settled grains on the development VM, on the phase's
    /// critical path.) Each grain still gets its pair forces, walls and kick in the same order;
    /// only the check sums of the head are added in this chunk's. Its waits for the pair sweeps
    /// go to the chunk's progress_wait.
    void post_pair_overlapped(std::size_t c, std::uint64_t token, PostPairWork& w, double& records) noexcept {
        const double a = wall_clock(), waited = scratch_[c].progress_wait;
        ChunkScratch& sc = scratch_[c];
        tail_after_sweep(c, token, w, records);
        if (c + 1 < chunk_.size() - 1) {
            // the records of chunk c + 1: its own (local, rows) and earlier chunks' remote ones
            wait_for_pairs(0, c + 1, c, token, pair_sweep_done);
            wait_progress(pairs_done_[c + 1], token, waiting_records_done, c);
            const double r = wall_clock();
            if (w.mode.ring) add_pair_records<true>(c + 1, chunk_[c + 1], settled_from_[c + 1]);
            else add_pair_records(c + 1, chunk_[c + 1], settled_from_[c + 1]);
            records += wall_clock() - r;
            walls_and_end(chunk_[c + 1], settled_from_[c + 1], w, sc.checks);
        }
        sc.wall_contacts = w.contacts;
        sc.wall_excess = w.excess;
        sc.busy += (wall_clock() - a) - (sc.progress_wait - waited);
    }
    /// Seconds of chunk c's pair phase (waits excluded): busy, and what the chunks are balanced on.
    void add_pair_phase_time(std::size_t c, double seconds) noexcept {
        scratch_[c].busy += seconds;
        scratch_[c].pair_busy += seconds;
    }
    /// Wait until the pair phases of chunks [from, to) but `own` have reached `count` in the
    /// step with `token` (the overlapped post-pair phase).
    void wait_for_pairs(std::size_t from, std::size_t to, std::size_t own, std::uint64_t token,
                        std::uint64_t count) noexcept {
        for (std::size_t d = from; d < to; ++d)
            if (d != own) wait_progress(pairs_done_[d], token, count, own);
    }
    /// Wait for another chunk's progress (token, count), timed into chunk own's progress_wait
    /// only when it would block.
    void wait_progress(const ProgressFlag& flag, std::uint64_t token, std::uint64_t count, std::size_t own) noexcept {
        if (flag.reached(token, count)) return;
        const double t = wall_clock();
        flag.wait_for(token, count);
        scratch_[own].progress_wait += wall_clock() - t;
    }

    /// integrator.end_step and the check sums for chunk c, cache-blocked.
    void finish_chunk(std::size_t c, bool check, NextDriftBound* next = nullptr) noexcept {
        const std::size_t b = chunk_[c], e = chunk_[c + 1];
        CheckSums& sums = scratch_[c].checks;
        if (check) start_end_sums(sums);
        for (std::size_t s = b; s < e; s += block_size) end_block(s, std::min(e, s + block_size), check, sums, next, {});
    }
    /// What chunk c's ahead begin pass measures, reset: the next positions' sums and, for the
    /// step of this parity, its largest squared displacement.
    struct AheadMeasures {
        PositionSums& sums;
        double& max2;
        FrameSample& frame;
    };
    AheadMeasures start_ahead_measures(std::size_t c, unsigned parity) noexcept {
        PositionSums& sums = scratch_[c].checks.positions[position_slot_ ^ 1u];
        reset_position_sums(sums);
        double& max2 = scratch_[c].begin_max2[parity];
        max2 = 0.0;
        scratch_[c].frame = FrameSample{};
        return {sums, max2, scratch_[c].frame};
    }
    /// The ahead begin pass of grains [from, to), in cache blocks: its positions summed into
    /// `sums`, its largest squared displacement into `max2`, its frame sample into `frame`.
    void begin_blocks_ahead(std::size_t from, std::size_t to, double dt, const Domain& domain, PositionSums& sums,
                            double& max2, FrameSample& frame, ForceMode mode) noexcept {
        mode.ahead = true;
        for (std::size_t q = from; q < to; q += block_size) {
            const std::size_t e = std::min(to, q + block_size);
            begin_block(q, e, dt, domain, sums, false, &max2, mode);
            if constexpr (samples_frame) neighbours_.sample_range(p_, domain, q, e, frame);  // (ahead: on a current list)
        }
    }
    /// threads_begin_ahead: the pairs of chunk c with the chunk's begin pass ahead of its rows,
    /// by the thread that owns it (one chunk per thread). The chunk's tail grains first (rows of
    /// earlier chunks read them across the seam), then each block just before the rows that read
    /// it; the rows wait for the later chunks' progress where they read their grains. Each step
    /// publishes its progress under `token`. The chunk's largest displacement goes to
    /// begin_max2[parity]. after_rows(at, to) runs after the rows of each block [at, to) (whose
    /// grains are begun). Returns the seconds of the begin pass.
    template <unsigned Periodic, class AfterRows>
    double pair_rows_begun_ahead(const PairView& v, std::size_t c, double dt, const Domain& domain,
                                 std::uint64_t token, unsigned parity, ForceMode mode, AfterRows&& after_rows) noexcept {
        const std::size_t C = chunk_.size() - 1;
        const std::size_t b = chunk_[c], e = chunk_[c + 1], near = near_end(c), tail = e - near;
        ChunkScratch& s = scratch_[c];
        const AheadMeasures m = start_ahead_measures(c, parity);
        PositionSums& sums = m.sums;  // (named: clang 14 cannot capture structured bindings)
        double& max2 = m.max2;
        FrameSample& frame = m.frame;
        double t_begin = 0.0;
        auto wait_for = [&](std::size_t d, std::uint64_t count) { wait_progress(begun_in_[d], token, count, c); };
        auto begin_range = [&](std::size_t from, std::size_t to) {
            const double t = wall_clock();
            begin_blocks_ahead(from, to, dt, domain, sums, max2, frame, mode);
            t_begin += wall_clock() - t;
        };
        if (tail > 0) begin_range(near, e);
        begun_in_[c].publish(token, tail);
        if (reads_tail_[c])
            for (std::size_t d = c + 1; d < C; ++d)
                if (chunk_[d + 1] > begin_tail_) wait_for(d, chunk_[d + 1] - near_end(d));
        start_chunk_pairs(s);
        const std::size_t* need = begin_need_.data() + begin_block_at_[c];
        std::size_t begun_to = b, waited_to = e, kb = pair_chunk_[c];
        for (std::size_t q = 0, at = b; at < e; ++q, at += block_size) {
            const std::size_t reach = need[q], own = std::min(reach, near);
            if (own > begun_to) {
                begin_range(begun_to, own);
                begun_to = own;
                begun_in_[c].publish(token, tail + (begun_to - b));
            }
            // the later chunks' grains these rows read (in their near parts: reach <= tail)
            if (reach > waited_to) {
                for (std::size_t d = c + 1; d < C && chunk_[d] < reach; ++d) {
                    const std::size_t upto = std::min(reach, near_end(d));
                    if (upto > chunk_[d]) wait_for(d, (chunk_[d + 1] - near_end(d)) + (upto - chunk_[d]));
                }
                waited_to = reach;
            }
            kb = block_rows<Periodic>(v, c, at, kb, after_rows, mode.ring);
        }
        if (near > begun_to) {
            begin_range(begun_to, near);
            begun_in_[c].publish(token, tail + (near - b));
        }
        finish_springs(s, c);
        return t_begin;
    }
    /// Reset the sums the end pass of a check step computes.
    void start_end_sums(CheckSums& sums) const {
        reset_velocity_sums(sums);
        if constexpr (!positions_summed_in_begin_pass) reset_position_sums(sums.positions[position_slot_]);
    }
    /// End kick of particles [b, e) (one cache block) and, on a check step, their sums. With
    /// `next` (begins_ahead), the bound of the next begin pass's drift is gathered there.
    void end_block(std::size_t b, std::size_t e, bool check, CheckSums& sums, NextDriftBound* next,
                   ForceMode mode) noexcept {
        if constexpr (fused_begin) {  // the end pass is fused where the begin pass is
            // on a ring step, in runs of consecutive slots, each kicked twice
            ForceRing* ring = mode.ring && e > b ? &scratch_[chunk_of(b)].ring : nullptr;  // a block is in one chunk
            const bool kick = mode.kick_next;  // (a ring step's mode has it set)
            for (std::size_t q = b; q < e;) {
                const std::size_t r = ring != nullptr ? ring->run_end(q, e) : e;
                if (check) {
                    if (next != nullptr) next->merge(end_run_fused<true, true>(q, r, sums, ring, kick));
                    else end_run_fused<true, false>(q, r, sums, ring, kick);
                } else {
                    if (next != nullptr) next->merge(end_run_fused<false, true>(q, r, sums, ring, kick));
                    else end_run_fused<false, false>(q, r, sums, ring, kick);
                }
                q = r;
            }
        } else if constexpr (RangedIntegrator<Integ>) {
            if constexpr (DriftBoundIntegrator<Integ>) {
                if (next != nullptr) next->max2 = std::max(next->max2, integrator_.end_step_drift2(p_, options_.time_step, b, e));
                else integrator_.end_step(p_, options_.time_step, b, e);
            } else {
                integrator_.end_step(p_, options_.time_step, b, e);
            }
            if (check) {
                add_velocity_sums(b, e, sums);
                if constexpr (!positions_summed_in_begin_pass) add_position_sums(b, e, sums.positions[position_slot_]);
            }
        }
    }
    /// The end pass as one loop over the grains of a block (with fused_begin): kick and check
    /// sums while the grain is in registers. The same kick, so the same trajectory; only the
    /// sums add in another order. With Check, adds the block's check sums; with NextDrift,
    /// returns the bound of its next drift (next_drift_bound; else an empty one).
    template <bool Check, bool NextDrift>
    NextDriftBound end_run_fused(std::size_t b, std::size_t e, CheckSums& sums, ForceRing* ring, bool kick_next) noexcept {
        if constexpr (rings_forces)
            if (ring != nullptr) return end_run_fused<Check, NextDrift, true>(b, e, sums, ring);
        if constexpr (kicks_ahead)
            if (kick_next) return end_run_fused<Check, NextDrift, false, true>(b, e, sums, nullptr);
        return end_run_fused<Check, NextDrift, false>(b, e, sums, nullptr);
    }
    /// Ring: the forces from the ring (grains [b, e) in consecutive slots) and, after the
    /// sums, the next begin pass's kick with them (kicked_ahead_).
    template <bool Check, bool NextDrift, bool Ring, bool KickNext = Ring>
    NextDriftBound end_run_fused(std::size_t b, std::size_t e, CheckSums& sums, ForceRing* ring) noexcept {
        const ParticleColumns c = columns_from(b, ring);
        const std::size_t n = e - b;
        [[maybe_unused]] const Vec3 g = boundary_.gravity();
        const Integ& integ = integrator_;
        const double dt = options_.time_step;
        double finite = 0.0, ke = 0.0;
        [[maybe_unused]] double t_end = 0.0, t_begin = 0.0;  // the kicks' times (KickingIntegrator)
        if constexpr (KickingIntegrator<Integ>) {
            t_end = Integ::end_kick_time(dt);
            t_begin = Integ::begin_kick_time(dt);
        }
#pragma omp simd reduction(+ : finite, ke)
        for (std::size_t i = 0; i < n; ++i) {
            if constexpr (KickingIntegrator<Integ>) {
                // end_particle, the check sums and begin_kick_particle with the grain's motion
                // in registers: one load and one store of each column. (Plain doubles: with
                // value forms that took and returned structs, GCC 12 made this loop 2-4x
                // slower; in omp simd loops a loop-local aggregate tends to become an array
                // of one element per lane, docs/performance.md.)
                const double im = c.inv_mass[i], ii = c.inv_inertia[i];
                const double fx = c.fx[i], fy = c.fy[i], fz = c.fz[i], tx = c.tx[i], ty = c.ty[i], tz = c.tz[i];
                double vx = kicked(c.vx[i], t_end, im, fx), vy = kicked(c.vy[i], t_end, im, fy),
                       vz = kicked(c.vz[i], t_end, im, fz);
                double wx = kicked(c.wx[i], t_end, ii, tx), wy = kicked(c.wy[i], t_end, ii, ty),
                       wz = kicked(c.wz[i], t_end, ii, tz);
                if constexpr (Check) {  // (as below)
                    finite += wx + wy + wz;
                    ke += c.mass[i] * (vx * vx + vy * vy + vz * vz);
                }
                if constexpr (KickNext && Integ::begins_with_kick) {
                    vx = kicked(vx, t_begin, im, fx); vy = kicked(vy, t_begin, im, fy); vz = kicked(vz, t_begin, im, fz);
                    wx = kicked(wx, t_begin, ii, tx); wy = kicked(wy, t_begin, ii, ty); wz = kicked(wz, t_begin, ii, tz);
                }
                c.vx[i] = vx; c.vy[i] = vy; c.vz[i] = vz;
                c.wx[i] = wx; c.wy[i] = wy; c.wz[i] = wz;
            } else {
                integ.end_particle(c, i, dt);
                if constexpr (Check) {
                    // a finiteness sum of the angular velocities and 2 x kinetic energy (a
                    // non-finite velocity makes the kinetic energy non-finite)
                    finite += c.wx[i] + c.wy[i] + c.wz[i];
                    ke += c.mass[i] * (c.vx[i] * c.vx[i] + c.vy[i] * c.vy[i] + c.vz[i] * c.vz[i]);
                }
                if constexpr (KickNext) integ.begin_kick_particle(c, i, dt);
            }
            if constexpr (KickNext && !Ring) {  // the next force evaluation's seed (mode.seeded)
                c.fx[i] = c.mass[i] * g.x; c.fy[i] = c.mass[i] * g.y; c.fz[i] = c.mass[i] * g.z;
                c.tx[i] = 0.0; c.ty[i] = 0.0; c.tz[i] = 0.0;
            }
        }
        if constexpr (Check) {
            sums.finite += finite;
            sums.kinetic += ke;
        }
        if constexpr (NextDrift) return next_drift_bound<KickNext>(c, n);
        return {};
    }
    /// The bound of the next drift of the n grains of c, after their end pass (Kicked: and
    /// the next begin kick). A loop of its own over the velocities (and, not Kicked, the
    /// forces) just written: in the end pass's loop, its seven maxima and minima spilled
    /// registers (that loop took ~20 % longer at 9 167 grains on two threads, Zen 3 VM).
    template <bool Kicked>
    NextDriftBound next_drift_bound(const ParticleColumns c, std::size_t n) const noexcept {
        const Integ& integ = integrator_;
        const double dt = options_.time_step;
        // (one initialised drift per grain: a drift assigned in branches became a lane array,
        // its columns gathered)
        const auto drift = [&integ, dt](const ParticleColumns& g, std::size_t i) {
            if constexpr (Kicked) return integ.begin_drift(g, i, dt);
            else return integ.next_drift(g, i, dt);
        };
        constexpr double inf = std::numeric_limits<double>::infinity();
        double drift2 = 0.0, lox = inf, loy = inf, loz = inf, hix = -inf, hiy = -inf, hiz = -inf;
#pragma omp simd reduction(max : drift2, hix, hiy, hiz) reduction(min : lox, loy, loz)
        for (std::size_t i = 0; i < n; ++i) {
            const Vec3 d = drift(c, i);
            drift2 = max_of(drift2, norm2(d));
            lox = min_of(lox, d.x); loy = min_of(loy, d.y); loz = min_of(loz, d.z);
            hix = max_of(hix, d.x); hiy = max_of(hiy, d.y); hiz = max_of(hiz, d.z);
        }
        return {drift2, {lox, loy, loz}, {hix, hiy, hiz}};
    }

    /// The begin pass of particles [s, f) (one cache block): kick, drift, wrap, the rebuild
    /// test (skipped once `moved`), position sums, body forces. Returns moved.
    /// With max2 (begins_ahead), the largest squared displacement is gathered there instead
    /// (every block measured; `moved` is left to the caller).
    bool begin_block(std::size_t s, std::size_t f, double dt, const Domain& domain, PositionSums& sums,
                     bool moved, double* max2, ForceMode mode) noexcept {
        if constexpr (fused_begin) {
            const double block_max2 = begin_block_fused(s, f, dt, domain, sums, mode);
            if (max2 != nullptr) *max2 = std::max(*max2, block_max2);
            else moved = moved || neighbours_.beyond_half_skin(block_max2);
        } else if constexpr (ranged_begin) {
            integrator_.begin_step(p_, dt, s, f);
            boundary_.wrap(p_, s, f);
            if (max2 != nullptr) {  // only where begins_ahead
                if constexpr (begins_ahead) *max2 = std::max(*max2, neighbours_.max_displacement2(p_, domain, s, f));
            } else if constexpr (RangedNeighbourSearch<Neighbours>) {
                moved = moved || neighbours_.moved_beyond_half_skin(p_, domain, s, f);
            }
            add_position_sums(s, f, sums);
            body_forces(s, f);  // the next force evaluation starts from m g (forces_seeded_)
        }
        return moved;
    }
    /// The begin pass runs as one loop over the grains of a block when every policy does its
    /// part grain by grain: each grain is kicked, drifted, wrapped, measured against the
    /// neighbour list's reference, summed and given its body force while in registers (the
    /// separate loops read and wrote each column up to four times: 2x slower). The same
    /// operations per grain as the separate loops, so the same trajectory; only the finiteness
    /// sum adds in another order.
    static constexpr bool fused_begin = ranged_begin && PointwiseIntegrator<Integ> && PointwiseBoundary<Bound> &&
                                        PointwiseNeighbourSearch<Neighbours>;
    /// The end pass may give the next step's begin kick (SplitBeginIntegrator).
    static constexpr bool kicks_ahead = fused_begin && SplitBeginIntegrator<Integ>;
    /// Ring steps are compiled (ForceRing).
    static constexpr bool rings_forces = kicks_ahead && begins_ahead;
    /// The fused begin pass of grains [s, f) (fused_begin); returns their largest squared
    /// displacement since the list was built (infinite without a reference).
    /// On a ring step, the body forces go to the ring (in runs of consecutive slots); after a
    /// ring step (kicked_ahead_), the grains only drift.
    double begin_block_fused(std::size_t s, std::size_t f, double dt, const Domain& domain, PositionSums& sums,
                             ForceMode mode) noexcept {
        const bool measured = neighbours_.has_reference(p_);
        ForceRing* ring = mode.ring && f > s ? &scratch_[chunk_of(s)].ring : nullptr;  // a block is in one chunk
        double max2 = 0.0;
        for (std::size_t b = s; b < f;) {
            const std::size_t e = ring != nullptr ? ring->run_end(b, f) : f;
            max2 = std::max(max2, measured ? begin_run_fused<true>(b, e, dt, domain, sums, mode, ring)
                                           : begin_run_fused<false>(b, e, dt, domain, sums, mode, ring));
            b = e;
        }
        return measured ? max2 : std::numeric_limits<double>::infinity();
    }
    template <bool Measured>
    double begin_run_fused(std::size_t s, std::size_t f, double dt, const Domain& domain, PositionSums& sums,
                           ForceMode mode, ForceRing* ring) noexcept {
        const bool kicked = mode.kicked;
        if constexpr (rings_forces) {
            if (ring != nullptr)
                return kicked ? begin_run_fused<Measured, false>(s, f, dt, domain, sums, ring)
                              : begin_run_fused<Measured, true>(s, f, dt, domain, sums, ring);
        }
        if constexpr (kicks_ahead) {
            // the end pass kicked and seeded: only the drift is left
            if (kicked && mode.seeded) return begin_run_measuring<Measured, false, false>(s, f, dt, domain, sums, mode);
            if (kicked) return begin_run_fused<Measured, false>(s, f, dt, domain, sums, nullptr);
        }
        return begin_run_measuring<Measured, true, true>(s, f, dt, domain, sums, mode);
    }
    /// Grains [s, f) outside a ring, with the near list's travel measured where it may be used:
    /// it cost 10-15 us of a ~270 us step in the begin pass at 9 167 grains (Zen 3 VM), in this
    /// loop or in loops of their own alike (docs/performance.md).
    template <bool Measured, bool Kick, bool Seed>
    double begin_run_measuring(std::size_t s, std::size_t f, double dt, const Domain& domain, PositionSums& sums,
                               ForceMode mode) noexcept {
        // (threads, and a begin pass ahead in its sweep, take the end pass's bound instead)
        if (near_list_enabled() && options_.threads == 1 && !mode.ahead)
            return begin_run_fused<Measured, Kick, true, Seed>(s, f, dt, domain, sums, nullptr);
        return begin_run_fused<Measured, Kick, false, Seed>(s, f, dt, domain, sums, nullptr);
    }
    /// Grains [s, f): Kick, the whole begin_particle, else only its drift; with a ring, the
    /// body forces into it (their slots consecutive). Motion: the displacements' range per
    /// axis into sums (the near list's travel).
    template <bool Measured, bool Kick, bool Motion = false, bool Seed = true>
    double begin_run_fused(std::size_t s, std::size_t f, double dt, const Domain& domain, PositionSums& sums,
                           ForceRing* ring) noexcept {
        const ParticleColumns c = columns_from(s, nullptr);
        const ParticleColumns seed = ring != nullptr ? columns_from(s, ring) : c;  // where F = m g, T = 0 go
        const std::size_t n = f - s;
        const Vec3 g = boundary_.gravity();
        const auto moved = neighbours_.displacements(domain);
        const Integ& integ = integrator_;
        const Bound& bound = boundary_;
        constexpr double inf = std::numeric_limits<double>::infinity();
        double max2 = 0.0, finite = 0.0;
        // per axis, the smallest and largest centre coordinate (each wall's closest centre follows)
        double lox = inf, loy = inf, loz = inf, hix = -inf, hiy = -inf, hiz = -inf;
        // per axis, the smallest and largest displacement (the near list's travel)
        double mlox = inf, mloy = inf, mloz = inf, mhix = -inf, mhiy = -inf, mhiz = -inf;
#pragma omp simd reduction(max : max2, hix, hiy, hiz, mhix, mhiy, mhiz) reduction(+ : finite) \
    reduction(min : lox, loy, loz, mlox, mloy, mloz)
        for (std::size_t i = 0; i < n; ++i) {
            [[maybe_unused]] const double x0 = c.x[i], y0 = c.y[i], z0 = c.z[i];
            if constexpr (Kick) integ.begin_particle(c, i, dt);
            else integ.begin_drift_particle(c, i, dt);
            if constexpr (Motion) {
                const double mx = c.x[i] - x0, my = c.y[i] - y0, mz = c.z[i] - z0;
                mlox = min_of(mlox, mx); mloy = min_of(mloy, my); mloz = min_of(mloz, mz);
                mhix = max_of(mhix, mx); mhiy = max_of(mhiy, my); mhiz = max_of(mhiz, mz);
            }
            bound.wrap_particle(c, i);
            const double x = c.x[i], y = c.y[i], z = c.z[i];
            if constexpr (Measured) max2 = max_of(max2, moved(s + i, x, y, z));
            finite += x + y + z;
            lox = min_of(lox, x); loy = min_of(loy, y); loz = min_of(loz, z);
            hix = max_of(hix, x); hiy = max_of(hiy, y); hiz = max_of(hiz, z);
            // the next force evaluation starts from m g (forces_seeded_)
            if constexpr (Seed) {
                seed.fx[i] = c.mass[i] * g.x; seed.fy[i] = c.mass[i] * g.y; seed.fz[i] = c.mass[i] * g.z;
                seed.tx[i] = 0.0; seed.ty[i] = 0.0; seed.tz[i] = 0.0;
            }
        }
        sums.finite += finite;
        // a wall's closest centre, min over i of dir (c_i - pos), is taken at the smallest c
        // for dir > 0 and at the largest for dir < 0 (the rounded product is monotonic in c)
        const auto walls = boundary_.walls();
        const std::array<double, 3> lo{lox, loy, loz}, hi{hix, hiy, hiz};
        if (n > 0)
            for (std::size_t a = 0; a < 3; ++a) sums.extent = std::max({sums.extent, std::abs(lo[a]), std::abs(hi[a])});
        if constexpr (Motion) {
            const std::array<double, 3> mlo{mlox, mloy, mloz}, mhi{mhix, mhiy, mhiz};
            for (std::size_t a = 0; a < 3; ++a) {
                sums.motion_lo[a] = std::min(sums.motion_lo[a], mlo[a]);
                sums.motion_hi[a] = std::max(sums.motion_hi[a], mhi[a]);
            }
            sums.motion_known = true;
        } else {
            sums.motion_missing = true;
        }
        for (std::size_t w = 0; w < walls.size(); ++w) {
            const Wall& wall = walls[w];
            const auto a = static_cast<std::size_t>(wall.axis);
            const double extreme = wall.direction > 0.0 ? lo[a] : hi[a];
            sums.closest[w] = std::min(sums.closest[w], wall.direction * (extreme - wall.position));
        }
        return max2;
    }

    /// The whole force pass (and, with end_step, the end of the step) over the chunks.
    /// Returns the number of steps after this one that ran in its parallel region: on threads,
    /// when this step's checks pass and the next step needs no rebuild (next_step_in_region),
    /// the threads go on with it after one barrier instead of ending the region, up to `more`
    /// steps; the arithmetic is the same as step by step.
    template <unsigned Periodic>
    std::size_t force_pass(const Domain& domain, bool end_step, bool check, bool begin_next, std::size_t more) {
        const PairView v = pair_view(domain);
        const std::size_t C = chunk_.size() - 1;
        const bool prof = options_.profile;
        const bool ahead = begin_ahead_;  // this step's begin pass runs here, ahead of the rows
        begin_ahead_ = false;
        const bool seeded = forces_seeded_ || ahead;  // the begin pass set (or sets) F = m g, T = 0
        forces_seeded_ = false;
        const double dt = options_.time_step;
        if (C == 1) {
            // one sweep per cache block: its rows (every particle of the block is then complete
            // as far as pairs go: a pair adds to `second` > `first` only), its wall contacts, its
            // end kick and check sums; the same additions in the same order as chunk by chunk
            const std::size_t n = p_.size();
            const double t0 = profile_now();
            double t_walls = 0.0, t_end = 0.0;
            if (!seeded) body_forces(0, n);
            ChunkScratch& s = scratch_[0];
            s.contacts = s.wall_contacts = 0;
            s.excess = s.wall_excess = -std::numeric_limits<double>::infinity();
            if (end_step && check) start_end_sums(s.checks);
            start_springs(s);
            // Without checks this step, the next step's begin pass needs no verdict: it runs on
            // each block right after the block's end kick, while its data are in cache. A
            // block is complete then: the rows of later blocks touch only later particles
            // (second > first), and their walls only their own.
            // (Where the begin pass can run ahead of the rows, begins_ahead, it does so instead.)
            const bool use_ahead = begin_ahead_enabled();
            const bool begin_in_blocks = !use_ahead && end_step && begin_next && !check && ranged_begin;
            bool moved = false;
            PositionSums& next_positions = s.checks.positions[position_slot_ ^ 1u];
            if (begin_in_blocks || ahead) reset_position_sums(next_positions);
            double t_begin = 0.0;
            // Ahead (begins_ahead): this step's begin pass runs block by block just before the
            // rows that read the block (begin_need_; the grains that rows far before them read,
            // across a periodic seam, from begin_tail_ on, first), so the step is one sweep.
            // Meanwhile a bound on each grain's next displacement is gathered after its end
            // kick, to decide whether the next step's begin may run ahead as well.
            const std::size_t tail = ahead ? begin_tail_ : n;
            if (ahead && prof) ++profile_.begun_ahead;
            // a ring step (ForceRing): the begin pass in this sweep, another step after this one
            // in the run, and a tail that is not most of the grains
            if constexpr (rings_forces) {
                ring_step_ = ahead && end_step && begin_next && n >= options_.ring_forces_min_particles &&
                             n - tail <= n / 4;
                if (ring_step_) {
                    s.ring.size_for(begin_span_, 0, 0, tail, n);
                    if (prof) ++profile_.ring_steps;
                }
            }
            // the ahead begin pass of grains [from, to), in cache blocks, displacements measured
            FrameSample frame;  // the frame estimate's sample (samples_frame), taken in the ahead begin
            auto begin_ahead_range = [&](std::size_t from, std::size_t to) {
                const double tb = profile_now();
                begin_blocks_ahead(from, to, dt, domain, next_positions, begin_max2_, frame, serial_mode());
                t_begin += profile_now() - tb;
            };
            std::size_t begun_to = 0;  // the ahead begin has done [0, begun_to) and [tail, n)
            if (ahead) {
                begin_max2_ = 0.0;  // this step's displacements, measured by the ahead begin pass
                if constexpr (begins_ahead) begin_shift_ = neighbours_.frame_shift();
                begin_ahead_range(tail, n);
            }
            const bool bound_next = use_ahead && end_step && begin_next;
            // the end pass gives the next step's begin kick, while the forces are in cache, when
            // another step of this run follows (the last one leaves its velocities synchronised)
            if constexpr (kicks_ahead) kick_next_ = end_step && begin_next && !ring_step_;
            NextDriftBound next;  // bound of the next step's drift
            const auto* first = pairs_.first.data();
            std::size_t kb = 0;
            for (std::size_t b = 0; b < n; b += block_size) {
                const std::size_t e = std::min(n, b + block_size);
                if (ahead) {
                    const std::size_t to = std::min(tail, begin_need_[b / block_size]);
                    if (to > begun_to) {
                        begin_ahead_range(begun_to, to);
                        begun_to = to;
                    }
                }
                const auto ke = static_cast<std::size_t>(
                    std::lower_bound(first + kb, first + pairs_.size(), e) - first);
                if (ring_step_) pair_rows<Periodic, false, true>(v, kb, ke, n, s, 0);
                else pair_rows<Periodic, false>(v, kb, ke, n, s, 0);
                kb = ke;
                const double t1 = profile_now();
                if (ring_step_) wall_forces<true>(b, e, s.wall_contacts, s.wall_excess);
                else wall_forces(b, e, s.wall_contacts, s.wall_excess);
                const double t2 = profile_now();
                if (end_step) end_block(b, e, check, s.checks, bound_next ? &next : nullptr, serial_mode());
                const double t3 = profile_now();
                if (begin_in_blocks)
                    moved = begin_block(b, e, dt, domain, next_positions, moved, nullptr,
                                        {false, kick_next_, false, kick_next_});
                t_walls += t2 - t1;
                t_end += t3 - t2;
                t_begin += profile_now() - t3;
            }
            finish_springs(s, 0);
            if (ahead) {
                // the bound of the step before guaranteed this (a failure is a bug, not a fault
                // of the run: the step may have missed contacts)
                if constexpr (begins_ahead) {
                    if (neighbours_.beyond_half_skin(begin_max2_))
                        throw std::logic_error(fmt::format(
                            "granular internal error at step {}: a step began ahead of its force sweep although a "
                            "grain had moved {:g} since the neighbour list was built (skin {:g}); please report",
                            step_, std::sqrt(begin_max2_), neighbours_.skin()));
                }
                // this step's positions are summed; the frame estimate follows them (what the
                // neighbour update before the sweep does otherwise)
                position_slot_ ^= 1u;
                if constexpr (keeps_list<Neighbours>) {
                    const double tk = profile_now();
                    if constexpr (samples_frame) neighbours_.keep(std::as_const(frame), domain);
                    else neighbours_.keep(p_, domain);
                    if (prof) profile_.neighbour_check += profile_now() - tk;
                }
            }
            const double t3 = profile_now();
            // this step's begin pass is done; after a ring step the velocities carry the next one's kick
            kicked_ahead_ = ring_step_ || (kick_next_ && !begin_in_blocks);
            seeded_ahead_ = kick_next_ && !begin_in_blocks;
            ring_step_ = kick_next_ = false;
            if (begin_in_blocks) {
                begun_ = true;
                moved_[0] = moved ? 1 : 0;
            } else {
                const bool go_on = end_step && begin_next && (!check || checks_pass());
                if constexpr (begins_ahead) {
                    // the next step's begin runs ahead in its sweep when no rebuild can be due
                    begin_ahead_ = go_on && use_ahead && next_step_may_begin_ahead() &&
                                   !neighbours_.may_move_beyond_half_skin(begin_max2_, std::sqrt(next.max2), begin_shift_,
                                                                          domain);
                    // the near list's bound for that step (decide_near), from this step's positions
                    if (begin_ahead_) near_next_travel_ = next_relative_travel(next, s.checks.positions[position_slot_].extent);
                }
                begun_ = go_on && !begin_ahead_;
                if (begun_) {
                    begin_chunk(0, dt, domain, step_ + 1, serial_mode());
                    kicked_ahead_ = seeded_ahead_ = false;
                }
            }
            if (prof) {
                profile_.pairs += (t3 - t0) - t_walls - t_end - t_begin;
                profile_.walls += t_walls;
                profile_.end_pass += t_end;
                profile_.begin_pass += t_begin + profile_now() - t3;
            }
            finish_force_pass();
            return 0;
        } else {
            // the chunks may have been reset without a rebuild (begin_step_pass)
            if (!waits_marked_) mark_waiting_particles();
            TeamBarrier barrier;  // shared by the team
            // one token per step of the region (the tokens start again, with every flag reset,
            // before they would wrap; a region takes at most max_region_steps of them)
            more = std::min<std::size_t>(more, ProgressTokens::max_region_steps - 1);
            const std::uint64_t first_token =
                tokens_.begin_region(more + 1, [this] { for_each_progress_flag([](ProgressFlag& f) { f.reset(); }); });
            std::size_t continued = 0;  // steps after the first done in the region (thread 0 counts)
            if (prof && profile_.thread_busy.size() < static_cast<std::size_t>(options_.threads)) {
                profile_.thread_busy.resize(static_cast<std::size_t>(options_.threads), 0.0);
                profile_.thread_wait.resize(static_cast<std::size_t>(options_.threads), 0.0);
            }
            const std::size_t first_step = step_;
            // threads_begin_ahead: a step after the first of the region may run its begin pass
            // inside its pair sweep (pair_rows_begun_ahead) when the step before bounded every
            // grain's next displacement within the skin; the bound is judged by every thread
            // from every chunk's measures, after the barrier that ends the step
            const bool use_ahead = threads_begin_ahead();
            if (use_ahead && begun_in_.size() != C) begun_in_.resize(C);
            // the near list (decide_near): built in the region's first step, then decided
            // between steps from the end passes' bound on the next drift (use_ahead measures
            // it: near_list_enabled requires it on threads)
            const bool near_on = near_list_enabled();
            // when each thread owns one chunk (a full team), the post-pair phase needs no barrier
            // before it (settled_after_rows, tail_after_sweep, post_pair_overlapped), only the
            // pair sweeps of the chunks whose records it adds (pairs_done_)
            if (pairs_done_.size() != C) pairs_done_.resize(C);
            const auto team_size = static_cast<std::size_t>(options_.threads);
            if (verdict_read_.size() != team_size) verdict_read_.resize(team_size);
            bool ahead_failed = false;  // a step began ahead with a grain beyond the limit (a bug)
            double ahead_failed_max2 = 0.0;
            // ring steps (ForceRing) in this region: with a full team, in the steps that begin
            // ahead and that another step of the run follows, when no chunk's head and tail (its
            // grains with slots of their own) are more than half of it
            bool region_rings = false;
            if constexpr (rings_forces) {
                region_rings = use_ahead && p_.size() >= options_.ring_forces_min_particles;
                for (std::size_t c = 0; region_rings && c < C; ++c) {
                    const std::size_t b = chunk_[c], e = chunk_[c + 1], from = settled_from_[c];
                    const std::size_t to = std::max(from, std::min(settled_to_[c], near_end(c)));
                    region_rings = 2 * ((from - b) + (e - to)) <= e - b;
                }
                for (std::size_t c = 0; region_rings && c < C; ++c) {
                    const std::size_t from = settled_from_[c];
                    scratch_[c].ring.size_for(begin_span_, chunk_[c], from,
                                              std::max(from, std::min(settled_to_[c], near_end(c))), chunk_[c + 1]);
                }
            }
            // read before the region: thread 0 sets the member when the region ends, while a
            // thread that has no work left with it may not have started yet
            const bool kicked_at_start = kicked_ahead_, seeded_at_start = seeded_ahead_;
#pragma omp parallel num_threads(options_.threads)
            {
                const auto [tid, nt] = thread_in_team();
                bool step_seeded = seeded, step_check = check, step_begin_next = begin_next;
                bool step_ahead = false;  // this step's begin pass runs in its pair sweep
                bool step_kicked = kicked_at_start;  // the velocities carry this step's begin kick
                bool step_found_seed = seeded_at_start;  // and the force arrays its seed (ForceMode::seeded)
                double waited = 0.0;  // (profile) this thread's seconds at the barriers
                const auto team = nt;  // clang 14 cannot capture a structured binding
                const bool overlapped = nt == C;  // one chunk per thread: no barrier after the pairs
                auto wait_at_barrier = [&barrier, &waited, team, prof] {
                    if (!prof) return barrier.arrive_and_wait(team);
                    const double w = wall_clock();
                    barrier.arrive_and_wait(team);
                    waited += wall_clock() - w;
                };
                // On with the step after `step` in the region: every thread has read that step's
                // sums and the kept kinetic energy for its verdict; thread 0 then keeps the
                // step's energy (accept_checked_step; it waits for the others' reads of the old
                // one) and says so. The next step resets a chunk's sums only after all of this.
                auto verdict_done = [this, me = static_cast<std::size_t>(tid), team](std::uint64_t token, std::size_t step) {
                    if (me == 0) {
                        for (std::size_t d = 1; d < team; ++d) wait_progress(verdict_read_[d], token, 1, 0);
                        if (check_step(step)) accept_checked_step();
                    }
                    verdict_read_[me].publish(token, 1);
                };
                for (std::size_t s = 0;; ++s) {
                    // every phase is timed: the chunks' busy times rebalance them at the next
                    // build, and thread 0's times are the profile (its timeline is the wall clock)
                    const std::uint64_t token = first_token + s;
                    const unsigned parity = static_cast<unsigned>((first_step + s) & 1u);
                    const double t0 = wall_clock();
                    double t_ahead = 0.0;  // of which this step's begin pass (thread 0)
                    // (profile) the busy and waiting seconds of this thread's chunks before the step
                    double busy0 = 0.0, wait0 = 0.0;
                    if (prof)
                        for (std::size_t c = tid; c < C; c += nt) {
                            busy0 += scratch_[c].busy;
                            wait0 += scratch_[c].progress_wait;
                        }
                    // with a full team (overlapped), the walls and end kick of the thread's settled
                    // grains run in its pair sweep (settled_after_rows), those of its tail and of
                    // the next chunk's head after it (post_pair_overlapped), with no barrier between
                    const bool bound_next = use_ahead && end_step && step_begin_next;
                    if (bound_next)
                        for (std::size_t c = tid; c < C; c += nt) scratch_[c].next_drift[parity] = {};
                    // a step after the first of the region resets its chunk's sums and overlaps,
                    // which every thread read for the verdict of the step before, and thread 0
                    // for the kinetic energy it keeps: once they have (verdict_done)
                    if (s > 0)
                        for (std::size_t d = 0; d < nt; ++d)
                            if (d != tid) wait_progress(verdict_read_[d], token - 1, 1, tid);
                    // a ring step: its forces in the chunks' rings, each grain kicked twice
                    const bool step_ring = region_rings && overlapped && step_ahead && end_step && step_begin_next;
                    // the end pass gives the next step's begin kick (and, outside the ring, its
                    // seed) when another step of the run follows; with a full team, whose post-pair
                    // phase carries the mode (finish_chunk does not)
                    const bool step_kick_next = step_ring || (kicks_ahead && overlapped && end_step && step_begin_next);
                    const bool step_seeds_next = step_kick_next && !step_ring;
                    PostPairWork work;
                    work.end_step = end_step;
                    work.check = step_check;
                    work.mode = {step_ring, step_kicked, step_kick_next, step_found_seed};
                    if (overlapped && bound_next) work.next = &scratch_[tid].next_drift[parity];
                    if (overlapped && end_step && step_check) start_end_sums(scratch_[tid].checks);
                    const auto settled_post = settled_after_rows(tid, token, work);
                    if (step_ahead && overlapped) {
                        const double a = wall_clock(), w = scratch_[tid].progress_wait;
                        t_ahead = pair_rows_begun_ahead<Periodic>(v, tid, dt, domain, token, parity, work.mode, settled_post);
                        add_pair_phase_time(tid, (wall_clock() - a) - (scratch_[tid].progress_wait - w));
                    } else {
                        if (step_ahead) {  // a smaller team than chunks: every chunk begins first
                            for (std::size_t c = tid; c < C; c += nt) {
                                const AheadMeasures m = start_ahead_measures(c, parity);
                                begin_blocks_ahead(chunk_[c], chunk_[c + 1], dt, domain, m.sums, m.max2, m.frame,
                                                   {false, step_kicked, false, step_found_seed});
                            }
                            wait_at_barrier();
                        }
                        for (std::size_t c = tid; c < C; c += nt) {
                            const double a = wall_clock();
                            if (!step_seeded) body_forces(chunk_[c], chunk_[c + 1]);
                            if (overlapped) pair_rows_in_blocks<Periodic>(v, c, settled_post);
                            else pair_rows<Periodic, true>(v, c);
                            add_pair_phase_time(c, wall_clock() - a);
                        }
                    }
                    const double t1 = wall_clock();
                    const double in_sweep = work.walls + work.end;  // (profile) of the pair phase's time
                    if (overlapped) pairs_done_[tid].publish(token, pair_sweep_done);
                    else wait_at_barrier();
                    const double t2 = wall_clock();
                    double records = 0.0, walls = 0.0, end = 0.0;
                    if (overlapped) {
                        post_pair_overlapped(tid, token, work, records);
                        walls = work.walls;
                        end = work.end;
                    }
                    for (std::size_t c = tid; !overlapped && c < C; c += nt) {
                        const double a = wall_clock();
                        add_pair_records(c);
                        const double b = wall_clock();
                        wall_forces(c);
                        const double d = wall_clock();
                        if (end_step) finish_chunk(c, step_check, bound_next ? &scratch_[c].next_drift[parity] : nullptr);
                        const double e = wall_clock();
                        scratch_[c].busy += e - a;
                        records += b - a;
                        walls += d - b;
                        end += e - d;
                    }
                    // the step's bookkeeper: the last thread when the phase overlapped (its
                    // post-pair phase is the shortest: nobody's records to add), else thread 0
                    const std::size_t bookkeeper = overlapped ? nt - 1 : 0;
                    if (step_ahead && tid == bookkeeper) {
                        // every chunk has begun: the step's positions are summed and the frame
                        // estimate follows them (as continue_in_region does after a begin pass);
                        // nobody reads either before the next barrier
                        if (overlapped) wait_for_pairs(0, C, tid, token, pair_sweep_done);  // every chunk's begin
                        double max2 = 0.0;
                        for (std::size_t c = 0; c < C; ++c) max2 = std::max(max2, scratch_[c].begin_max2[parity]);
                        if constexpr (begins_ahead) {
                            if (neighbours_.beyond_half_skin(max2)) {
                                ahead_failed = true;
                                ahead_failed_max2 = max2;
                            }
                            begin_shift_ = neighbours_.frame_shift();
                        }
                        position_slot_ ^= 1u;
                        const double k0 = wall_clock();
                        if constexpr (samples_frame) {
                            FrameSample frame;  // every chunk's, sampled in its ahead begin pass
                            for (std::size_t c = 0; c < C; ++c) frame.merge(scratch_[c].frame);
                            neighbours_.keep(std::as_const(frame), domain);
                        } else if constexpr (keeps_list<Neighbours>) {
                            neighbours_.keep(p_, domain);
                        }
                        const double kept = wall_clock() - k0;
                        if (overlapped) scratch_[tid].busy += kept;  // the bookkeeper's chunk carries it
                        if (prof && tid == 0) profile_.neighbour_check += kept;  // thread 0's timeline
                    }
                    // the next step's begin pass, chunk by chunk, once every chunk passed its checks
                    const double t6 = wall_clock();
                    bool begin = end_step && step_begin_next;
                    if (begin && (step_check || use_ahead || overlapped)) {
                        // every thread judges, once every chunk's sums are in: the same sums
                        // reduced in the same order give the same verdict in every thread. A
                        // thread may then start its begin pass while another still reads the
                        // sums: the begin pass writes the other slot of the position sums (and of
                        // the displacement measures).
                        wait_at_barrier();
                        begin = !ahead_failed && (!step_check || checks_pass());
                    }
                    // the next step begins ahead in its sweep when no rebuild, sort or new wall
                    // list can be due (the same decision in every thread, from the same values)
                    // the next drift's bound of every chunk's end pass (bound_next), for both
                    bool next_ahead = false;
                    NextDriftBound next_drift;
                    if (begin && use_ahead && s < more)
                        for (std::size_t c = 0; c < C; ++c) next_drift.merge(scratch_[c].next_drift[parity]);
                    if constexpr (begins_ahead) {
                        if (begin && use_ahead && s < more && step_after_may_begin_ahead(first_step + s)) {
                            double max2 = 0.0;
                            for (std::size_t c = 0; c < C; ++c) max2 = std::max(max2, scratch_[c].begin_max2[parity]);
                            next_ahead = !neighbours_.may_move_beyond_half_skin(max2, std::sqrt(next_drift.max2), begin_shift_, domain);
                        }
                    }
                    // the near list in the next step (decide_near_next): the same bound in every
                    // thread, from that drift and the extent of this step's positions
                    double near_travel = std::numeric_limits<double>::infinity();
                    if (near_on && begin && s < more) {
                        double extent = 0.0;
                        for (std::size_t c = 0; c < C; ++c)
                            extent = std::max(extent, scratch_[c].checks.positions[position_slot_].extent);
                        near_travel = next_relative_travel(next_drift, extent);
                    }
                    const double t7 = wall_clock();
                    if (begin && !next_ahead) {
                        for (std::size_t c = tid; c < C; c += nt) {
                            const double a = wall_clock();
                            begin_chunk(c, dt, domain, first_step + s + 1, {false, step_kick_next, false, step_seeds_next});
                            scratch_[c].busy += wall_clock() - a;
                        }
                    }
                    const double t8 = wall_clock();
                    if (prof) {
                        double busy1 = 0.0, wait1 = 0.0;
                        for (std::size_t c = tid; c < C; c += nt) {
                            busy1 += scratch_[c].busy;
                            wait1 += scratch_[c].progress_wait;
                        }
                        profile_.thread_busy[tid] += busy1 - busy0;
                        profile_.thread_wait[tid] += wait1 - wait0;
                    }
                    if (tid == 0 && prof) {
                        profile_.pairs += t1 - t0 - t_ahead - in_sweep;
                        profile_.pair_wait += t2 - t1;
                        profile_.pair_records += records;
                        profile_.walls += walls;
                        profile_.end_pass += end;
                        profile_.end_wait += t7 - t6;
                        profile_.begin_pass += t8 - t7 + t_ahead;
                        if (step_ahead) ++profile_.begun_ahead;
                        if (step_ring) ++profile_.ring_steps;
                        if (overlapped) ++profile_.post_without_barrier;
                    }
                    if (next_ahead) {  // on with the next step: no begin pass, no rebuild test here
                        verdict_done(token, first_step + s);
                        if (tid == 0) {
                            ++step_;
                            time_ = static_cast<double>(step_) * options_.time_step + time_origin_;
                            if (prof) ++profile_.steps;
                            ++continued;
                        }
                        if (near_on)
                            for (std::size_t c = tid; c < C; c += nt) decide_near_next(c, near_travel);
                        step_seeded = true;
                        step_ahead = true;
                        step_kicked = step_kick_next;  // the next step's begin pass, ahead in its sweep
                        step_found_seed = step_seeds_next;
                        step_check = check_step(first_step + s + 1);
                        step_begin_next = s + 1 < more;
                        continue;
                    }
                    // the same decision in every thread: begin, s and the step count are the
                    // same, and the rebuild flags are read after every chunk's begin pass
                    bool next = begin && s < more;
                    if (next) {
                        wait_at_barrier();
                        next = next_step_in_region(first_step + s);
                        if (tid == 0 && prof) profile_.begin_wait += wall_clock() - t8;
                    }
                    if (!next) {
                        if (tid == 0) {
                            begun_ = begin;
                            balance_whole_step_ = overlapped;
                            // (a failed check: no begin pass took the kick and the seed)
                            kicked_ahead_ = step_kick_next && !begin;
                            seeded_ahead_ = step_seeds_next && !begin;
                        }
                        if (prof) profile_.thread_wait[tid] += waited;
                        break;
                    }
                    verdict_done(token, first_step + s);
                    if (tid == 0) {
                        continue_in_region(domain);
                        ++continued;
                    }
                    if (near_on)
                        for (std::size_t c = tid; c < C; c += nt) decide_near_next(c, near_travel);
                    step_seeded = true;
                    step_ahead = false;
                    step_kicked = step_found_seed = false;  // the next step's begin pass ran (begin_chunk)
                    step_check = check_step(first_step + s + 1);
                    step_begin_next = s + 1 < more;
                }
            }
            tokens_.end_region(continued + 1);  // also when the region failed (below)
            if (ahead_failed)
                throw std::logic_error(fmt::format(
                    "granular internal error at step {}: a step began ahead of its force sweep although a grain had "
                    "moved {:g} since the neighbour list was built (skin {:g}); please report",
                    step_, std::sqrt(ahead_failed_max2), neighbours_.skin()));
            bool went_back = false;
            for_each_progress_flag([&went_back](const ProgressFlag& f) { went_back = went_back || f.went_back(); });
            if (went_back)
                throw std::logic_error(fmt::format(
                    "granular internal error at step {}: a thread's progress went back to an earlier step's "
                    "(progress tokens reused, {} used); please report",
                    step_, tokens_.used()));
            finish_force_pass();
            return continued;
        }
    }
    /// After the force pass of the last step: a fused begin pass summed the next positions
    /// and seeded the next evaluation's forces; the contact counts and overlaps of the chunks.
    void finish_force_pass() noexcept {
        if (begun_) position_slot_ ^= 1u;
        forces_seeded_ = begun_;
        contacts_ = wall_contacts_ = 0;
        for (const ChunkScratch& s : scratch_) {
            contacts_ += s.contacts;
            wall_contacts_ += s.wall_contacts;
        }
        std::tie(overlap_excess_, wall_overlap_excess_) = chunk_overlap_excess();
    }

    /// Largest pair and wall overlap beyond the allowed fraction over the chunks.
    [[nodiscard]] std::pair<double, double> chunk_overlap_excess() const noexcept {
        double excess = -std::numeric_limits<double>::infinity(), wall_excess = excess;
        for (const ChunkScratch& s : scratch_) {
            excess = std::max(excess, s.excess);
            wall_excess = std::max(wall_excess, s.wall_excess);
        }
        return {excess, wall_excess};
    }

    /// The kinetic-energy blow-up test of the checks.
    [[nodiscard]] bool kinetic_energy_blew_up(double ke) const noexcept {
        return ke > options_.kinetic_energy_growth * previous_kinetic_energy_ + static_cast<double>(p_.size());
    }

    /// Run the force pass compiled for this domain's periodic axes.
    template <unsigned... Masks>
    std::size_t dispatch_force_pass(const Domain& domain, bool end_step, bool check, bool begin_next, std::size_t more,
                                    std::integer_sequence<unsigned, Masks...>) {
        const unsigned mask = periodic_mask(domain);
        std::size_t continued = 0;
        (void)((mask == Masks && (continued = force_pass<Masks>(domain, end_step, check, begin_next, more), true)) || ...);
        return continued;
    }

    /// Particles that can touch each wall until the next neighbour rebuild: those within
    /// r + skin of it at the rebuild (between rebuilds no particle moves more than skin/2).
    /// Their springs are kept in a list parallel to the candidates, carried from the last
    /// list by particle index (both sorted); every other particle's wall spring is zero.
    void build_wall_candidates() {
        const auto walls = boundary_.walls();
        const std::size_t n = p_.size(), W = walls.size();
        wall_candidates_.resize(W);
        wall_spring_.resize(W);
        const auto T = static_cast<std::size_t>(rebuild_team());
        if (T == 1) {
            for (std::size_t w = 0; w < W; ++w) {
                std::vector<std::uint32_t> list;
                std::vector<Vec3> spring;
                list.reserve(wall_candidates_[w].size() + 16);
                spring.reserve(wall_candidates_[w].size() + 16);
                wall_candidates_in(w, 0, n, list, spring);
                wall_candidates_[w].swap(list);
                wall_spring_[w].swap(spring);
            }
        } else {
            // each thread the candidates of a range of the particles, then each wall's ranges
            // joined in order
            std::vector<std::vector<std::uint32_t>> lists(T * W);
            std::vector<std::vector<Vec3>> springs(T * W);
#pragma omp parallel num_threads(static_cast<int>(T))
            {
                const auto team = thread_in_team();  // (not a structured binding: the omp for below captures it)
                const std::size_t t = team.first, nt = team.second;
                for (std::size_t w = 0; w < W; ++w) {
                    auto& list = lists[t * W + w];
                    auto& spring = springs[t * W + w];
                    list.reserve(wall_candidates_[w].size() / nt + 16);
                    spring.reserve(wall_candidates_[w].size() / nt + 16);
                    const auto [b, e] = team_share(n, t, nt);
                    wall_candidates_in(w, b, e, list, spring);
                }
#pragma omp barrier
#pragma omp for schedule(static, 1)
                for (std::size_t w = 0; w < W; ++w) {
                    std::size_t count = 0;
                    for (std::size_t u = 0; u < nt; ++u) count += lists[u * W + w].size();
                    std::vector<std::uint32_t> list;
                    std::vector<Vec3> spring;
                    list.reserve(count);
                    spring.reserve(count);
                    for (std::size_t u = 0; u < nt; ++u) {
                        list.insert(list.end(), lists[u * W + w].begin(), lists[u * W + w].end());
                        spring.insert(spring.end(), springs[u * W + w].begin(), springs[u * W + w].end());
                    }
                    wall_candidates_[w].swap(list);
                    wall_spring_[w].swap(spring);
                }
            }
        }
        wall_lists_current_ = true;
    }
    /// The candidates of wall w among the particles [b, e), in increasing index, appended to
    /// `list`, with their springs carried from the current candidate list (zero for new ones).
    void wall_candidates_in(std::size_t w, std::size_t b, std::size_t e, std::vector<std::uint32_t>& list,
                            std::vector<Vec3>& spring) const {
        const Wall& wall = boundary_.walls()[w];
        const double skin = neighbours_.skin();
        const std::vector<double>& coord = wall.axis == 0 ? p_.x : wall.axis == 1 ? p_.y : p_.z;
        const auto& old_list = wall_candidates_[w];
        const auto& old_spring = wall_spring_[w];
        auto q = static_cast<std::size_t>(std::lower_bound(old_list.begin(), old_list.end(), b) - old_list.begin());
        for (std::size_t i = b; i < e; ++i) {
            if (!(wall.direction * (coord[i] - wall.position) < p_.radius[i] + skin)) continue;
            while (q < old_list.size() && old_list[q] < i) ++q;
            list.push_back(static_cast<std::uint32_t>(i));
            spring.push_back(q < old_list.size() && old_list[q] == i ? old_spring[q] : Vec3{});
        }
    }
    /// Threads for the passes over the particles at a rebuild (chunks, wall lists, the ahead
    /// begin's order): the team from rebuild_team_min_particles on.
    [[nodiscard]] int rebuild_team() const noexcept { return p_.size() >= rebuild_team_min_particles ? options_.threads : 1; }

    /// Wall contacts of the particles of chunk c (each wall's candidates in that chunk).
    void wall_forces(std::size_t c) noexcept {
        std::size_t contacts = 0;
        double excess = -std::numeric_limits<double>::infinity();
        wall_forces(chunk_[c], chunk_[c + 1], contacts, excess);
        scratch_[c].wall_contacts = contacts;
        scratch_[c].wall_excess = excess;
    }
    /// Wall contacts of particles [b, e); adds to the contact count and the overlap excess.
    /// Ring: the forces go to the ring's slots (ring steps).
    template <bool Ring = false>
    void wall_forces(std::size_t b, std::size_t e, std::size_t& contacts, double& excess) noexcept {
        ForceRing* ring = Ring ? &scratch_[chunk_of(b)].ring : nullptr;  // [b, e) is in one chunk
        const ForceColumns F = force_columns<Ring>(ring);
        const auto walls = boundary_.walls();
        const double dt = history_dt_;  // spring increment: 0 in a setup evaluation
        const double frac = options_.max_overlap_fraction;
        for (std::size_t w = 0; w < walls.size(); ++w) {
            const Wall& wall = walls[w];
            const std::vector<double>& coord = wall.axis == 0 ? p_.x : wall.axis == 1 ? p_.y : p_.z;
            Vec3 nrm{};
            (wall.axis == 0 ? nrm.x : wall.axis == 1 ? nrm.y : nrm.z) = wall.direction;
            const auto& list = wall_candidates_[w];
            Vec3* hist = wall_spring_[w].data();
            auto q = static_cast<std::size_t>(std::lower_bound(list.begin(), list.end(), b) - list.begin());
            for (; q < list.size() && list[q] < e; ++q) {
                const std::size_t i = list[q];
                const double dist = wall.direction * (coord[i] - wall.position);
                const double r = p_.radius[i];
                if (dist >= r) {
                    hist[q] = Vec3{};
                    continue;
                }
                ++contacts;
                const Vec3 vrel = p_.velocity(i) - r * cross(p_.angular_velocity(i), nrm);
                const ContactKinematics kin{nrm, r - dist, vrel, std::sqrt(p_.mass[i])};
                excess = std::max(excess, kin.overlap - frac * r);
                const ContactForce f = Contact::evaluate(tables_.wall[static_cast<std::size_t>(p_.species[i])], kin,
                                                         hist[q], dt);
                const std::size_t k = force_index<Ring>(ring, i);
                F.fx[k] += f.force.x; F.fy[k] += f.force.y; F.fz[k] += f.force.z;
                const Vec3 nxf = cross(nrm, f.tangential);
                F.tx[k] -= r * nxf.x; F.ty[k] -= r * nxf.y; F.tz[k] -= r * nxf.z;
            }
        }
    }

    void reset_position_sums(PositionSums& s) const {
        s.finite = 0.0;
        s.motion_lo.fill(std::numeric_limits<double>::infinity());
        s.motion_hi.fill(-std::numeric_limits<double>::infinity());
        s.motion_known = s.motion_missing = false;
        s.extent = 0.0;
        s.closest.assign(boundary_.walls().size(), std::numeric_limits<double>::infinity());
    }
    void reset_velocity_sums(CheckSums& s) const noexcept { s.finite = s.kinetic = 0.0; }
    /// Over particles [b, e): a finiteness sum of the positions and, per wall, the smallest
    /// signed distance of a centre.
    void add_position_sums(std::size_t b, std::size_t e, PositionSums& s) const noexcept {
        double sum = 0.0;
        const double *x = p_.x.data(), *y = p_.y.data(), *z = p_.z.data();
#pragma omp simd reduction(+ : sum)
        for (std::size_t i = b; i < e; ++i) sum += x[i] + y[i] + z[i];
        s.finite += sum;
        s.motion_missing = true;  // (no displacements here)
        const auto walls = boundary_.walls();
        for (std::size_t w = 0; w < walls.size(); ++w) {
            const Wall& wall = walls[w];
            const double* c = wall.axis == 0 ? x : wall.axis == 1 ? y : z;
            double closest = s.closest[w];
            const double dir = wall.direction, pos = wall.position;
#pragma omp simd reduction(min : closest)
            for (std::size_t i = b; i < e; ++i) closest = min_of(closest, dir * (c[i] - pos));
            s.closest[w] = closest;
        }
    }
    /// Over particles [b, e): a finiteness sum of the angular velocities and 2 x kinetic energy
    /// (a non-finite velocity makes the kinetic energy non-finite).
    void add_velocity_sums(std::size_t b, std::size_t e, CheckSums& s) const noexcept {
        double sum = 0.0, ke = 0.0;
        const double* m = p_.mass.data();
        const double *vx = p_.vx.data(), *vy = p_.vy.data(), *vz = p_.vz.data();
        const double *wx = p_.wx.data(), *wy = p_.wy.data(), *wz = p_.wz.data();
#pragma omp simd reduction(+ : sum, ke)
        for (std::size_t i = b; i < e; ++i) {
            sum += wx[i] + wy[i] + wz[i];
            ke += m[i] * (vx[i] * vx[i] + vy[i] * vy[i] + vz[i] * vz[i]);
        }
        s.finite += sum;
        s.kinetic += ke;
    }

    /// Check sums of all chunks in chunk order; ke is the kinetic energy.
    void reduce_check_sums(double& sum, double& ke, double* closest, std::size_t walls) const noexcept {
        sum = 0.0;
        ke = 0.0;
        for (std::size_t w = 0; w < walls; ++w) closest[w] = std::numeric_limits<double>::infinity();
        for (const ChunkScratch& c : scratch_) {
            const PositionSums& positions = c.checks.positions[position_slot_];
            sum += c.checks.finite + positions.finite;
            ke += c.checks.kinetic;
            for (std::size_t w = 0; w < walls && w < positions.closest.size(); ++w)
                closest[w] = std::min(closest[w], positions.closest[w]);
        }
        ke *= 0.5;
    }

    /// Would check_state(true) pass? From the chunk sums and overlaps of this force pass, with
    /// exactly its reductions; no allocation (called inside the parallel region). When it
    /// says no, the next begin pass is not fused and check_state reports the fault.
    [[nodiscard]] bool checks_pass() const noexcept {
        constexpr std::size_t max_walls = 16;
        const std::size_t walls = boundary_.walls().size();
        if (walls > max_walls) return false;
        double sum = 0.0, ke = 0.0;
        std::array<double, max_walls> closest{};
        reduce_check_sums(sum, ke, closest.data(), walls);
        if (!std::isfinite(sum) || !std::isfinite(ke)) return false;
        for (std::size_t w = 0; w < walls; ++w)
            if (!(closest[w] >= 0.0)) return false;
        const auto [excess, wall_excess] = chunk_overlap_excess();
        if (excess > 0.0 || wall_excess > 0.0) return false;
        return !kinetic_energy_blew_up(ke);
    }

    /// NaN/Inf, escape, overlap and kinetic-energy checks; throws simulation_error naming
    /// particle, step and time. The sums come from the fused end-of-step pass (sums_ready) or
    /// are computed here. Slow paths (finding the culprit) run only on failure.
    void check_state(bool sums_ready = false) {
        const std::size_t n = p_.size();
        if (!sums_ready || scratch_.empty()) {
            if (scratch_.empty()) scratch_.resize(1);
            for (auto& c : scratch_) {
                reset_position_sums(c.checks.positions[position_slot_]);
                reset_velocity_sums(c.checks);
            }
            add_position_sums(0, n, scratch_[0].checks.positions[position_slot_]);
            add_velocity_sums(0, n, scratch_[0].checks);
        }
        double sum = 0.0, ke = 0.0;
        std::vector<double>& closest = closest_scratch_;
        closest.assign(boundary_.walls().size(), std::numeric_limits<double>::infinity());
        reduce_check_sums(sum, ke, closest.data(), closest.size());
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
        for (std::size_t w = 0; w < closest.size(); ++w) {
            const Wall& wall = boundary_.walls()[w];
            const std::vector<double>& coord = wall.axis == 0 ? p_.x : wall.axis == 1 ? p_.y : p_.z;
            if (closest[w] >= 0.0) continue;
            for (std::size_t i = 0; i < n; ++i)
                if (wall.direction * (coord[i] - wall.position) < 0.0)
                    throw simulation_error(fmt::format(
                        "particle id {} (index {}) escaped through the {} at step {}, time {:g}: position ({:g}, "
                        "{:g}, {:g})",
                        p_.id[i], i, wall.name, step_, time_, p_.x[i], p_.y[i], p_.z[i]));
        }
        if (overlap_excess_ > 0.0) report_overlap();
        if (wall_overlap_excess_ > 0.0) report_wall_overlap();
        if (kinetic_energy_blew_up(ke)) {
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

    /// After checks_pass() held inside the force pass: the kinetic-energy baseline of the next
    /// check is this step's (the velocity sums are still this step's).
    void accept_checked_step() noexcept {
        double sum = 0.0, ke = 0.0;
        closest_scratch_.resize(boundary_.walls().size());
        reduce_check_sums(sum, ke, closest_scratch_.data(), closest_scratch_.size());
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
    std::vector<std::vector<std::uint32_t>> wall_candidates_;  ///< per wall, sorted particle indices
    std::vector<std::vector<Vec3>> wall_spring_;               ///< per wall, parallel to the candidates
    bool wall_lists_current_ = false;
    std::vector<std::uint8_t> touching_;  ///< scratch of the pair pass: pair k overlaps now
    std::vector<std::uint8_t> waits_for_records_;  ///< per particle (threaded pass; mark_waiting_particles)
    bool waits_marked_ = false;  ///< waits_for_records_ belongs to the current chunks and pair list
    std::vector<std::size_t> settled_from_;  ///< per chunk: the end of its head of waiting grains
    std::vector<std::size_t> settled_to_;    ///< per chunk: the start of its tail of waiting grains
    std::vector<ProgressFlag> begun_in_;     ///< per chunk: how far its ahead begin pass is (threads_begin_ahead)
    std::vector<ProgressFlag> pairs_done_;   ///< per chunk: its pair sweep's progress (overlapped post phase)
    std::vector<ProgressFlag> verdict_read_;  ///< per thread: it has read the sums for a step's verdict
    ProgressTokens tokens_;                  ///< the tokens of the threaded passes' progress flags
    /// f(flag) for every progress flag of the threaded passes (begun_in_, pairs_done_, verdict_read_).
    template <class F>
    void for_each_progress_flag(F&& f) {
        for (auto* flags : {&begun_in_, &pairs_done_, &verdict_read_})
            for (ProgressFlag& flag : *flags) f(flag);
    }
    std::size_t last_sort_step_ = static_cast<std::size_t>(-1);
    std::vector<std::size_t> chunk_, pair_chunk_;  ///< particle and pair boundaries of the chunks
    std::vector<double> chunk_share_;  ///< each chunk's share of the model cost (from its thread's speed)
    std::vector<ChunkScratch> scratch_;            ///< one per chunk
    std::vector<double> closest_scratch_;
    std::vector<std::uint8_t> moved_;  ///< per chunk: some particle moved beyond skin/2 (begin pass)
    bool moved_known_ = false;         ///< moved_ is valid for the coming force evaluation
    bool begun_ = false;               ///< the next step's begin pass ran in the last force pass
    bool begin_ahead_ = false;         ///< the next step's begin pass runs ahead in its force sweep (begins_ahead)
    std::vector<std::size_t> begin_need_;  ///< per cache block (build_begin_order)
    std::size_t begin_tail_ = 0;           ///< first grain begun before the others (build_begin_order)
    std::size_t begin_span_ = block_size;  ///< most grains begun but not yet kicked, from a block's start (build_begin_order)
    std::vector<std::size_t> begin_block_at_;     ///< chunk c's blocks in begin_need_ (build_begin_order)
    std::vector<std::uint8_t> reads_tail_;        ///< per chunk (build_begin_order)
    std::vector<std::size_t> begin_order_chunks_;  ///< the chunks the order was built for
    std::size_t begin_order_pairs_ = 0;           ///< the pair count it was built for
    /// the largest squared displacement at the last begin pass (one thread, begins_ahead), and
    /// the frame shift it was measured with
    double begin_max2_ = std::numeric_limits<double>::infinity();
    std::array<double, 3> begin_shift_{};
    /// The last threaded pass had one barrier per step (a full team): the chunks are balanced
    /// on their whole busy time; else on the pair phase's (the barrier after it makes its
    /// imbalance a loss of its own)
    bool balance_whole_step_ = false;
    bool chunk_times_valid_ = false;   ///< scratch_[c].pair_busy measured over the current chunks
    StepProfile profile_;
    std::size_t step_ = 0;
    double time_ = 0.0, time_origin_ = 0.0;
    std::size_t contacts_ = 0, wall_contacts_ = 0;
    double overlap_excess_ = -std::numeric_limits<double>::infinity();
    double wall_overlap_excess_ = -std::numeric_limits<double>::infinity();
    double previous_kinetic_energy_ = std::numeric_limits<double>::infinity();
    double history_dt_ = 0.0;  ///< dt given to the contact histories: time_step, 0 in setup_evaluation()
    bool forces_seeded_ = false;  ///< the begin pass set F = m g, T = 0 for the coming force evaluation
    bool ring_step_ = false;      ///< this step's forces live in ring_, and its end pass kicks twice
    /// The velocities carry the next begin pass's kick already (the last step was a ring step):
    /// that begin pass only drifts.
    bool kicked_ahead_ = false;
    bool kick_next_ = false;  ///< one thread: this step's end pass gives the next one's begin kick
    bool seeded_ahead_ = false;  ///< the end pass of the step before set F = m g, T = 0 (with its kick)
    unsigned position_slot_ = 0;  ///< CheckSums::positions slot of the current positions' sums
    /// The near list (SimulationOptions::near_pair_gap, decide_near): the near pairs of every
    /// chunk, each in its segment of the pair list's length (ChunkScratch::near_count).
    std::vector<std::uint32_t> near_;
    /// One thread: a bound on the relative travel of the next step's drift [D] when that step
    /// begins ahead in its sweep (next_relative_travel; decide_near takes it), else infinite.
    double near_next_travel_ = std::numeric_limits<double>::infinity();
    double shortest_tc_ = 0.0;
};

} // namespace granular
