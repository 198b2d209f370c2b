#pragma once
// Command-line options shared by the study programs (regime_map, composition_sweep,
// theory_comparison): scale, output folder, resume/fresh, jobs, progress, plotting, and
// overrides of the scale's cell, times and steady-state criterion.
#include <cstdint>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <granular/study.hpp>

struct StudyCli {
    std::string scale = "reduced";
    granular::study::StudyOptions options;
    bool no_plot = false;
    double mu_gg = granular::paper_grain_grain().friction;
    std::uint64_t seed = 1;
    std::optional<double> length, width, hold_up, dt, max_transient, average_time, window, tolerance,
        checkpoint_every, sample_every, cg_every, grid;
    std::optional<int> consecutive;

    void add(CLI::App& app, const std::string& default_output) {
        options.output = default_output;
        app.add_option("--scale", scale,
                       "reduced (default: L = 10, W = 20, H = 4, minutes), paper (L = 20, W = 40, H = 6, transient up "
                       "to 1000, averages over 200: days) or tiny (seconds, for tests)")
            ->check(CLI::IsMember({"tiny", "reduced", "paper"}))
            ->capture_default_str();
        app.add_option("--output,-o", options.output, "output folder (re-running the same command resumes it)")
            ->capture_default_str();
        app.add_flag("--fresh", options.fresh, "discard earlier results and checkpoints in the output folder");
        app.add_option("--jobs,-j", options.jobs, "cases run at the same time (one core each)")->capture_default_str();
        app.add_flag("--keep-checkpoints", options.keep_checkpoints, "keep each case's last checkpoint.bin");
        app.add_flag("--quiet,-q", options.quiet, "no progress on stderr");
        app.add_flag("--no-plot", no_plot, "do not call the plotting scripts");
        app.add_option("--mu-gg", mu_gg, "grain-grain friction (not printed in the paper)")->capture_default_str();
        app.add_option("--seed", seed, "random seed of the initial states")->capture_default_str();
        auto* g = "scale overrides";
        app.add_option("--length", length, "periodic length L [D]")->group(g);
        app.add_option("--width", width, "channel width W [D]")->group(g);
        app.add_option("--hold-up", hold_up, "mass hold-up H [D]")->group(g);
        app.add_option("--dt", dt, "time step [sqrt(D/g)]")->group(g);
        app.add_option("--max-transient", max_transient, "user maximum of the transient [time units]")->group(g);
        app.add_option("--average-time", average_time, "averaging time after the transient")->group(g);
        app.add_option("--steady-window", window, "window of the steady-state criterion [time units]")->group(g);
        app.add_option("--steady-tolerance", tolerance, "relative change allowed between windows (paper: 0.01)")->group(g);
        app.add_option("--steady-consecutive", consecutive, "successive passing window pairs required")->group(g);
        app.add_option("--checkpoint-every", checkpoint_every, "checkpoint interval [time units], 0: none")->group(g);
        app.add_option("--sample-every", sample_every, "time-series interval")->group(g);
        app.add_option("--cg-every", cg_every, "interval of the coarse-graining snapshots")->group(g);
        app.add_option("--grid", grid, "coarse-graining grid spacing [D]")->group(g);
    }

    [[nodiscard]] granular::study::ScaleSettings settings() const {
        auto s = granular::study::scale_settings(granular::study::parse_scale(scale));
        std::string changed;
        auto over = [&](const std::optional<double>& v, double& target, const char* name) {
            if (v) { target = *v; changed += fmt::format("{}{} = {:g}", changed.empty() ? "" : ", ", name, *v); }
        };
        over(length, s.length, "L");
        over(width, s.width, "W");
        over(hold_up, s.hold_up, "H");
        over(dt, s.dt, "dt");
        over(max_transient, s.plan.max_transient, "max transient");
        over(average_time, s.plan.average_time, "averaging time");
        over(window, s.plan.steady.window, "steady window");
        over(tolerance, s.plan.steady.tolerance, "steady tolerance");
        over(checkpoint_every, s.plan.checkpoint_every, "checkpoint interval");
        over(sample_every, s.plan.sample_every, "sample interval");
        over(cg_every, s.plan.cg_every, "cg interval");
        over(grid, s.grid_spacing, "grid");
        if (consecutive) {
            s.plan.steady.consecutive = *consecutive;
            changed += fmt::format("{}steady consecutive = {}", changed.empty() ? "" : ", ", *consecutive);
        }
        if (!changed.empty()) s.description += "; overridden: " + changed;
        s.plan.validate();
        return s;
    }

    /// A case with the scale's cell, times and grid, and this command line's friction and seed.
    [[nodiscard]] granular::study::CaseSpec base_case(const granular::study::ScaleSettings& s) const {
        granular::study::CaseSpec c;
        c.chute.length = s.length;
        c.chute.width = s.width;
        c.chute.hold_up = s.hold_up;
        c.chute.seed = seed;
        c.dt = s.dt;
        c.grid_spacing = s.grid_spacing;
        c.plan = s.plan;
        c.mu_gg = mu_gg;
        return c;
    }

    [[nodiscard]] granular::study::Record study_record(const granular::study::ScaleSettings& s) const {
        granular::study::Record r;
        r.set("scale", s.name);
        r.set("mu_gg", mu_gg);
        r.set("seed", static_cast<std::size_t>(seed));
        r.set("jobs", options.jobs);
        return r;
    }
};

/// The scripts folder of the source tree (set by the example's CMakeLists.txt).
inline std::string scripts_dir() {
#ifdef GRANULAR_SCRIPTS_DIR
    return GRANULAR_SCRIPTS_DIR;
#else
    return "scripts";
#endif
}
