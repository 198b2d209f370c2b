#pragma once
// Run driver for chute simulations: transient to steady state (or to a user maximum), then a
// time-averaging phase of the coarse-grained fields, with a time series, progress on stderr,
// periodic atomic checkpoints and exact resume. It holds no physics: it takes a simulator
// (anything with step(), particles(), pairs(), wall_history(), restore(), step_count(),
// time(), time_step(), contact_count() and boundary().length(), e.g. ChuteSimulation) and a
// coarse grainer.
//
//   RunPlan plan;                         // max_transient, average_time, sample/cg/checkpoint intervals
//   RunDriver driver(sim, cg, plan, "out/run", fingerprint);
//   driver.resume();                      // continue from out/run/checkpoint.bin if it exists
//   RunResult r = driver.run();           // r.fields: time-averaged fields, r.mean: observables
//
// Phases (all decisions are taken on step counts, so a resumed run repeats them exactly):
//   transient  every sample: a time-series row and one sample of the steady-state detector
//              (mass flow, kinetic energy, centre-of-mass heights of mixture, small, large);
//              ends when the detector reports steady or at max_transient, whichever is first
//              (detect_steady = false: always at max_transient);
//   averaging  average_time long: time-series rows, observables averaged, one coarse-graining
//              snapshot every cg_every;
// then fields.csv / fields.vti, steady_state.csv (window means and changes) and
// final_state.txt are written into the folder.
//
// Checkpoints (every checkpoint_every time units, 0 = never) hold the simulator state (see
// checkpoint.hpp) and the driver's: phase, steady-state detector, observable sums, the
// coarse-graining time average, the length of timeseries.csv (rows written after the
// checkpoint are cut off on resume, so the file is exactly that of an uninterrupted run) and
// a fingerprint of the parameters (a checkpoint of other parameters is refused).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <unistd.h>

#include <fmt/format.h>

#include "granular/cg/io.hpp"
#include "granular/cg/time_average.hpp"
#include "granular/checkpoint.hpp"
#include "granular/error.hpp"
#include "granular/observables.hpp"
#include "granular/state_io.hpp"
#include "granular/steady_state.hpp"

namespace granular {

/// A run's fingerprint without the settings that do not change its results: every " skin=..."
/// token (the Verlet skin; the trajectory does not depend on it). Checkpoints and finished
/// cases are matched on this, so a folder written with another skin resumes (the default skin
/// was 0.03 D until the twenty-first session, 0.05 D since).
inline std::string result_fingerprint(std::string_view fingerprint) {
    std::string out;
    out.reserve(fingerprint.size());
    constexpr std::string_view token = " skin=";
    for (std::size_t at = 0; at < fingerprint.size();) {
        const std::size_t found = fingerprint.find(token, at);
        if (found == std::string_view::npos) {
            out.append(fingerprint.substr(at));
            break;
        }
        out.append(fingerprint.substr(at, found - at));
        const std::size_t end = fingerprint.find(' ', found + token.size());
        at = end == std::string_view::npos ? fingerprint.size() : end;
    }
    return out;
}

/// Progress on stderr: simulated time, percentage, particle-steps/s, ETA. On a terminal one
/// line rewritten every 2 s; otherwise (log files, parallel runs) a new line every 10 s.
class Progress {
public:
    explicit Progress(bool quiet = false, std::string label = {}, bool line_mode = false)
        : quiet_(quiet), label_(std::move(label)), line_(line_mode || !::isatty(::fileno(stderr))) {}

    void begin(std::size_t particles, std::size_t step) {
        particles_ = particles;
        step0_ = step;
        t0_ = last_ = std::chrono::steady_clock::now();
    }
    [[nodiscard]] double elapsed() const {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    }
    /// Particle-steps per second since begin().
    [[nodiscard]] double rate(std::size_t step) const {
        const double el = elapsed();
        return el > 0 ? static_cast<double>(particles_) * static_cast<double>(step - step0_) / el : 0.0;
    }
    void report(double t, double t_end, std::size_t step, std::size_t step_end, std::string_view phase,
                bool force = false) {
        if (quiet_) return;
        const auto now = std::chrono::steady_clock::now();
        if (!force && now - last_ < std::chrono::seconds(line_ ? 10 : 2)) return;
        last_ = now;
        const double el = elapsed();
        const double done = static_cast<double>(step - step0_);
        const double left = step_end > step ? static_cast<double>(step_end - step) : 0.0;
        const double eta = done > 0 ? el / done * left : std::numeric_limits<double>::quiet_NaN();
        const double pct = step_end > 0 ? 100.0 * static_cast<double>(step) / static_cast<double>(step_end) : 100.0;
        fmt::print(stderr, "{}{}t = {:.3f} / {:.6g} ({}) {:5.1f} %  {:.3g} particle-steps/s  ETA {}{}",
                   line_ ? "" : "\r", label_.empty() ? "" : "[" + label_ + "] ", t, t_end, phase, pct, rate(step),
                   format_duration(eta), line_ ? "\n" : "   ");
        std::fflush(stderr);
    }
    void end() {
        if (!quiet_ && !line_) fmt::print(stderr, "\n");
    }
    [[nodiscard]] bool quiet() const noexcept { return quiet_; }

    static std::string format_duration(double s) {
        if (!std::isfinite(s)) return "--:--:--";
        const auto t = static_cast<long long>(std::llround(s));
        return fmt::format("{:02d}:{:02d}:{:02d}", t / 3600, (t / 60) % 60, t % 60);
    }

private:
    bool quiet_;
    std::string label_;
    bool line_;
    std::size_t particles_ = 0, step0_ = 0;
    std::chrono::steady_clock::time_point t0_, last_;
};

struct RunPlan {
    double max_transient = 1000;      ///< user maximum of the transient [time units], >= 0
    double average_time = 200;        ///< length of the averaging phase, > 0
    double sample_every = 0.1;        ///< time-series rows and steady-state samples, > 0
    double cg_every = 0.2;            ///< coarse-graining snapshots during averaging, > 0
    double checkpoint_every = 0;      ///< [time units]; 0: no periodic checkpoints
    bool detect_steady = true;        ///< false: the transient always lasts max_transient
    SteadyStateOptions steady{};      ///< window, tolerance (1 %), consecutive
    std::size_t snapshots_per_block = 10;  ///< block length of the field standard errors

    void validate() const {
        require_non_negative("max_transient", max_transient);
        require_positive("average_time", average_time);
        require_positive("sample_every", sample_every);
        require_positive("cg_every", cg_every);
        require_non_negative("checkpoint_every", checkpoint_every);
        steady.validate();
        if (snapshots_per_block < 1) throw parameter_error("snapshots_per_block = 0 is outside the allowed range [1, inf)");
    }
    [[nodiscard]] std::string fingerprint() const {
        return fmt::format("max_transient={:.17g} average_time={:.17g} sample_every={:.17g} cg_every={:.17g} "
                           "detect_steady={} window={:.17g} tolerance={:.17g} consecutive={} per_block={}",
                           max_transient, average_time, sample_every, cg_every, detect_steady, steady.window,
                           steady.tolerance, steady.consecutive, snapshots_per_block);
    }
};

struct RunResult {
    bool steady_reached = false;
    double steady_time = std::numeric_limits<double>::quiet_NaN();  ///< NaN if not reached
    double transient_end = 0;   ///< time at which averaging started
    double end_time = 0;
    std::size_t steps = 0, particles = 0;
    FlowObservables mean;       ///< observables averaged over the averaging phase
    std::size_t samples_averaged = 0;
    cg::CoarseGrainedFields fields;
    bool resumed = false;
    double resumed_at = std::numeric_limits<double>::quiet_NaN();
    double wall_seconds = 0;        ///< this process
    double total_wall_seconds = 0;  ///< including the sessions before a resume
    double particle_steps_per_second = 0;
    int checkpoints_written = 0;
};

namespace detail {
/// Sums of FlowObservables (checkpointable, exact).
struct ObservableSums {
    double v[10] = {};
    std::uint64_t count = 0;
    void add(const FlowObservables& o) {
        const double x[10] = {o.kinetic_translational, o.kinetic_rotational, o.mass_flow, o.mass_flow_small,
                              o.mass_flow_large, o.com_height, o.com_height_small, o.com_height_large,
                              o.mean_vx, static_cast<double>(o.contacts)};
        for (int k = 0; k < 10; ++k) v[k] += x[k];
        ++count;
    }
    [[nodiscard]] FlowObservables mean(double time) const {
        FlowObservables o;
        o.time = time;
        if (count == 0) return o;
        const double n = static_cast<double>(count);
        o.kinetic_translational = v[0] / n; o.kinetic_rotational = v[1] / n; o.mass_flow = v[2] / n;
        o.mass_flow_small = v[3] / n; o.mass_flow_large = v[4] / n; o.com_height = v[5] / n;
        o.com_height_small = v[6] / n; o.com_height_large = v[7] / n; o.mean_vx = v[8] / n;
        o.contacts = static_cast<std::size_t>(std::llround(v[9] / n));
        return o;
    }
};

inline std::size_t steps_of(double time, double dt, std::string_view what) {
    const double s = std::round(time / dt);
    if (!(s >= 0 && s < 9e15)) throw parameter_error(fmt::format("{} = {:g} gives an invalid step count", what, time));
    return static_cast<std::size_t>(s);
}
} // namespace detail

template <class Sim, class CG>
class RunDriver {
public:
    RunDriver(Sim& sim, const CG& cg, RunPlan plan, std::string folder, std::string fingerprint = {},
              Progress progress = Progress{})
        : sim_(sim), cg_(cg), plan_(plan), folder_(std::move(folder)),
          fingerprint_(std::move(fingerprint) + " | " + plan.fingerprint()), progress_(std::move(progress)),
          average_(cg, plan.snapshots_per_block),
          steady_({"mass_flow", "kinetic_energy", "com_height", "com_height_small", "com_height_large"},
                  plan.sample_every, plan.steady) {
        plan_.validate();
        const double dt = sim_.time_step();
        sample_steps_ = std::max<std::size_t>(1, detail::steps_of(plan_.sample_every, dt, "sample_every"));
        cg_steps_ = std::max<std::size_t>(1, detail::steps_of(plan_.cg_every, dt, "cg_every"));
        max_transient_steps_ = detail::steps_of(plan_.max_transient, dt, "max_transient");
        average_steps_ = std::max<std::size_t>(1, detail::steps_of(plan_.average_time, dt, "average_time"));
        checkpoint_steps_ = plan_.checkpoint_every > 0
                                ? std::max<std::size_t>(1, detail::steps_of(plan_.checkpoint_every, dt, "checkpoint_every"))
                                : 0;
        start_step_ = sim_.step_count();
        std::filesystem::create_directories(folder_);
    }

    RunDriver(const RunDriver&) = delete;
    RunDriver& operator=(const RunDriver&) = delete;
    ~RunDriver() {
        if (ts_) std::fclose(ts_);
    }

    /// Called after every time-series sample (e.g. for a live monitor); must not modify the run.
    void set_observer(std::function<void(const Sim&)> f) { observer_ = std::move(f); }

    [[nodiscard]] std::string checkpoint_path() const { return folder_ + "/checkpoint.bin"; }
    [[nodiscard]] std::string timeseries_path() const { return folder_ + "/timeseries.csv"; }
    [[nodiscard]] const std::string& fingerprint() const noexcept { return fingerprint_; }

    /// Continue from the folder's checkpoint if there is one. Returns true if it resumed.
    /// Throws file_error for an unreadable/corrupted checkpoint or one of other parameters.
    bool resume() {
        if (!std::filesystem::exists(checkpoint_path())) return false;
        Checkpoint cp = read_checkpoint(checkpoint_path());
        load_state(cp);
        restore(sim_, cp);
        resumed_ = true;
        resumed_at_ = sim_.time();
        return true;
    }

    /// Write a checkpoint of the current state now (also done periodically by run()).
    void write_checkpoint_now() {
        if (ts_) std::fflush(ts_);
        Checkpoint cp = capture(sim_);
        save_state(cp);
        write_checkpoint(checkpoint_path(), cp);
        ++checkpoints_;
    }

    /// Run to the end of the averaging phase (or continue a resumed run), write the outputs.
    RunResult run() {
        open_timeseries();
        const std::size_t n = sim_.particles().size();
        const double length = sim_.boundary().length();
        const double dt = sim_.time_step();
        progress_.begin(n, sim_.step_count());
        while (phase_ != phase_done) {
            try {
                sim_.step();
            } catch (const simulation_error&) {
                // post-mortem: the state at the failing step (not a checkpoint: it would resume into the failure)
                std::fflush(ts_);
                write_state(folder_ + "/failed_state.txt", sim_.particles(),
                            {fmt::format(" state at the failure, time {:.17g}, step {}", sim_.time(), sim_.step_count())});
                throw;
            }
            const std::size_t s = sim_.step_count() - start_step_;
            if (s % sample_steps_ == 0) {
                const FlowObservables o = measure_flow(sim_.particles(), length, sim_.time(), sim_.contact_count());
                write_row(flow_csv_row(o));
                if (phase_ == phase_transient) {
                    const double q[5] = {o.mass_flow, o.kinetic_translational, o.com_height, o.com_height_small,
                                         o.com_height_large};
                    if (plan_.detect_steady && steady_.add(sim_.time(), q)) begin_averaging(s);
                } else {
                    sums_.add(o);
                }
                if (observer_) observer_(sim_);
            }
            if (phase_ == phase_transient && s >= max_transient_steps_) begin_averaging(s);
            if (phase_ == phase_averaging && s > transient_end_step_) {
                const std::size_t a = s - transient_end_step_;
                if (a % cg_steps_ == 0) {
                    const auto& p = sim_.particles();
                    average_.add(cg_, cg::ParticleSpans{p.x, p.y, p.z, p.vx, p.vy, p.vz, p.radius, p.mass, p.species});
                }
                if (a >= average_steps_) phase_ = phase_done;
            }
            if (checkpoint_steps_ && s % checkpoint_steps_ == 0 && phase_ != phase_done) write_checkpoint_now();
            const std::size_t planned =
                (phase_ == phase_transient ? max_transient_steps_ : transient_end_step_) + average_steps_;
            progress_.report(sim_.time(), static_cast<double>(start_step_ + planned) * dt, sim_.step_count(),
                             start_step_ + planned, phase_ == phase_transient ? "transient" : "averaging",
                             phase_ == phase_done);
        }
        progress_.end();
        std::fclose(ts_);
        ts_ = nullptr;
        return finish();
    }

private:
    enum : std::uint32_t { phase_transient = 0, phase_averaging = 1, phase_done = 2 };

    void begin_averaging(std::size_t s) {
        phase_ = phase_averaging;
        transient_end_step_ = s;
    }

    void open_timeseries() {
        const std::string path = timeseries_path();
        if (resumed_) {
            namespace fs = std::filesystem;
            const auto have = fs::exists(path) ? fs::file_size(path) : 0;
            if (have < ts_offset_)
                throw file_error(fmt::format("{}: {} bytes, shorter than the {} bytes recorded in the checkpoint {}; "
                                             "the run folder was modified", path, have, ts_offset_, checkpoint_path()));
            fs::resize_file(path, ts_offset_);
            ts_ = std::fopen(path.c_str(), "ab");
        } else {
            ts_ = std::fopen(path.c_str(), "wb");
            if (ts_) write_row(flow_csv_header());
        }
        if (!ts_) throw file_error(fmt::format("{}: cannot open for writing", path));
    }
    void write_row(std::string_view row) {
        std::fwrite(row.data(), 1, row.size(), ts_);
        std::fputc('\n', ts_);
        ts_offset_ += row.size() + 1;
    }

    void save_state(Checkpoint& cp) const {
        cp.sections["fingerprint"] = fingerprint_;
        std::ostringstream d(std::ios::binary);
        d.write("DRVR", 4);
        binary::put<std::uint32_t>(d, phase_);
        binary::put<std::uint64_t>(d, start_step_);
        binary::put<std::uint64_t>(d, transient_end_step_);
        for (double v : sums_.v) binary::put<double>(d, v);
        binary::put<std::uint64_t>(d, sums_.count);
        binary::put<std::uint64_t>(d, ts_offset_);
        binary::put<double>(d, previous_wall_ + progress_.elapsed());
        cp.sections["driver"] = std::move(d).str();
        std::ostringstream st(std::ios::binary);
        steady_.save(st);
        cp.sections["steady"] = std::move(st).str();
        std::ostringstream av(std::ios::binary);
        average_.save(av);
        cp.sections["cg_average"] = std::move(av).str();
    }
    void load_state(const Checkpoint& cp) {
        const std::string path = checkpoint_path();
        for (const char* need : {"fingerprint", "driver", "steady", "cg_average"})
            if (!cp.has(need))
                throw file_error(fmt::format("{}: not a run-driver checkpoint (section '{}' missing)", path, need));
        if (result_fingerprint(cp.sections.at("fingerprint")) != result_fingerprint(fingerprint_))
            throw file_error(fmt::format("{}: the checkpoint was written for other parameters:\n  checkpoint: {}\n  "
                                         "this run:   {}\nremove the folder (or use --fresh) to start again",
                                         path, cp.sections.at("fingerprint"), fingerprint_));
        try {
            std::istringstream d(cp.sections.at("driver"), std::ios::binary);
            binary::expect_tag(d, "DRVR", "run-driver state");
            const auto phase = binary::get<std::uint32_t>(d, "driver.phase");
            if (phase > phase_averaging) throw std::runtime_error("driver.phase out of range");
            const auto start = binary::get<std::uint64_t>(d, "driver.start_step");
            const auto tend = binary::get<std::uint64_t>(d, "driver.transient_end_step");
            detail::ObservableSums sums;
            for (double& v : sums.v) v = binary::get<double>(d, "driver.sums");
            sums.count = binary::get<std::uint64_t>(d, "driver.sums.count");
            const auto offset = binary::get<std::uint64_t>(d, "driver.timeseries_offset");
            const double wall = binary::get<double>(d, "driver.wall_seconds");
            SteadyStateDetector steady = steady_;
            std::istringstream st(cp.sections.at("steady"), std::ios::binary);
            steady.load(st);
            cg::TimeAverage average = average_;
            std::istringstream av(cp.sections.at("cg_average"), std::ios::binary);
            average.load(av);
            if (cp.particles.size() != sim_.particles().size())
                throw std::runtime_error(fmt::format("{} particles in the checkpoint, {} in this set-up",
                                                     cp.particles.size(), sim_.particles().size()));
            phase_ = phase;
            start_step_ = start;
            transient_end_step_ = tend;
            sums_ = sums;
            ts_offset_ = offset;
            previous_wall_ = wall;
            steady_ = std::move(steady);
            average_ = std::move(average);
        } catch (const file_error&) {
            throw;
        } catch (const std::exception& e) {
            throw file_error(fmt::format("{}: not a usable checkpoint: {}", path, e.what()));
        }
    }

    static void write_text_atomically(const std::string& path, const std::string& text) {
        write_file_atomically(path, text);
    }

    RunResult finish() {
        RunResult r;
        const double dt = sim_.time_step();
        r.steady_reached = steady_.steady();
        r.steady_time = steady_.steady_time();
        r.transient_end = static_cast<double>(start_step_ + transient_end_step_) * dt;
        r.end_time = sim_.time();
        r.steps = sim_.step_count() - start_step_;
        r.particles = sim_.particles().size();
        r.mean = sums_.mean(sim_.time());
        r.samples_averaged = sums_.count;
        r.fields = average_.result();
        r.resumed = resumed_;
        r.resumed_at = resumed_at_;
        r.wall_seconds = progress_.elapsed();
        r.total_wall_seconds = previous_wall_ + r.wall_seconds;
        r.particle_steps_per_second = progress_.rate(sim_.step_count());
        r.checkpoints_written = checkpoints_;
        {
            std::ostringstream os;
            cg::write_csv(r.fields, os);
            write_text_atomically(folder_ + "/fields.csv", std::move(os).str());
        }
        {
            std::ostringstream os;
            cg::write_vti(r.fields, os);
            write_text_atomically(folder_ + "/fields.vti", std::move(os).str());
        }
        {
            std::string s = "# steady-state detector: window means of the monitored quantities and their relative change "
                            "to the previous window\n";
            s += fmt::format("# window = {:g} time units ({} samples), tolerance = {:g}, consecutive = {}, "
                             "detection {}\n", plan_.steady.window, steady_.samples_per_window(), plan_.steady.tolerance,
                             plan_.steady.consecutive, plan_.detect_steady ? "on" : "off");
            s += fmt::format("# steady reached: {}{}; transient ended at t = {:.17g} ({})\n",
                             r.steady_reached ? "yes" : "no",
                             r.steady_reached ? fmt::format(" at t = {:.17g}", r.steady_time) : "", r.transient_end,
                             r.steady_reached ? "steady state" : "user maximum max_transient");
            s += "end_time";
            for (const auto& nme : steady_.names()) s += "," + nme;
            for (const auto& nme : steady_.names()) s += ",change_" + nme;
            s += "\n";
            for (const auto& w : steady_.windows()) {
                s += fmt::format("{:.17g}", w.end_time);
                for (double v : w.mean) s += fmt::format(",{:.17g}", v);
                for (std::size_t k = 0; k < w.mean.size(); ++k)
                    s += k < w.change.size() ? fmt::format(",{:.17g}", w.change[k]) : std::string(",nan");
                s += "\n";
            }
            write_text_atomically(folder_ + "/steady_state.csv", s);
        }
        write_state(folder_ + "/final_state.txt", sim_.particles(),
                    {fmt::format(" final state, time {:.17g}, step {}", sim_.time(), sim_.step_count())});
        return r;
    }

    Sim& sim_;
    const CG& cg_;
    RunPlan plan_;
    std::string folder_, fingerprint_;
    Progress progress_;
    cg::TimeAverage average_;
    SteadyStateDetector steady_;
    detail::ObservableSums sums_;
    std::size_t sample_steps_ = 1, cg_steps_ = 1, max_transient_steps_ = 0, average_steps_ = 1, checkpoint_steps_ = 0;
    std::size_t start_step_ = 0, transient_end_step_ = 0;
    std::uint32_t phase_ = phase_transient;
    std::uint64_t ts_offset_ = 0;
    std::FILE* ts_ = nullptr;
    bool resumed_ = false;
    double resumed_at_ = std::numeric_limits<double>::quiet_NaN();
    double previous_wall_ = 0;
    int checkpoints_ = 0;
    std::function<void(const Sim&)> observer_;
};

} // namespace granular
