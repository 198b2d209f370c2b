#pragma once
// Steady-state detection with the paper's criterion (section 2): "the flow reaches a steady
// state in which flow kinematic and segregation patterns remain stationary (i.e. relative
// variations are less than 1 %)".
//
// Implementation: chosen global quantities (the run driver uses the mass flow rate, the
// translational kinetic energy and the centre-of-mass heights of the mixture, the small and
// the large grains) are sampled at a fixed interval and averaged over consecutive windows of
// `window` time units. After each completed window the relative change of every quantity's
// window mean against the previous window, |m_k - m_{k-1}| / |m_{k-1}|, is computed; the
// flow is steady when all of them are below `tolerance` (1 %) for `consecutive` successive
// window pairs (default 2, i.e. three windows that agree). Steady time = end of the last
// window of that sequence. The detector never stops a run by itself: the driver stops the
// transient at the steady time or at the user maximum, whichever comes first, and records
// which one happened.
//
// Consequences (tested in tests/test_steady_state.cpp): a signal converging exponentially is
// declared steady once its window-to-window change falls below the tolerance; a stationary
// oscillation or noise with period (correlation time) much shorter than the window is steady;
// a drift of more than 1 % per window, or an oscillation slower than the window, is not.
// Quantities whose mean is 0 (e.g. a species that is absent) have relative change 0.
#include <cmath>
#include <cstdint>
#include <istream>
#include <limits>
#include <ostream>
#include <span>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "granular/binary_io.hpp"
#include "granular/error.hpp"

namespace granular {

struct SteadyStateOptions {
    double window = 50.0;     ///< window length [time units], > 0
    double tolerance = 0.01;  ///< relative change allowed between successive window means, (0, 1)
    int consecutive = 2;      ///< successive passing comparisons required, >= 1

    void validate() const {
        require_positive("steady window", window);
        require_range("steady tolerance", tolerance, 0.0, bound::open, 1.0, bound::open);
        require_range("steady consecutive", consecutive, 1, bound::closed, 1000, bound::closed);
    }
};

/// One completed window: end time, mean of each quantity, relative change to the previous window.
struct SteadyWindow {
    double end_time = 0;
    std::vector<double> mean;
    std::vector<double> change;  ///< empty for the first window
};

class SteadyStateDetector {
public:
    /// `names` of the monitored quantities; one sample per `sample_interval` time units.
    SteadyStateDetector(std::vector<std::string> names, double sample_interval, SteadyStateOptions options = {})
        : names_(std::move(names)), options_(options) {
        options_.validate();
        require_positive("steady sample interval", sample_interval);
        if (names_.empty()) throw parameter_error("steady-state detector: no quantity to monitor");
        const double per = std::round(options_.window / sample_interval);
        if (per < 1.0)
            throw parameter_error(fmt::format("steady window = {:g} is outside the allowed range [sample interval = "
                                              "{:g}, inf)", options_.window, sample_interval));
        samples_per_window_ = static_cast<std::size_t>(per);
        sum_.assign(names_.size(), 0.0);
    }

    /// Add one sample taken at `time`; returns steady().
    bool add(double time, std::span<const double> values) {
        if (values.size() != names_.size())
            throw parameter_error(fmt::format("steady-state detector: {} values given, {} quantities monitored",
                                              values.size(), names_.size()));
        for (std::size_t k = 0; k < values.size(); ++k) {
            if (!std::isfinite(values[k]))
                throw simulation_error(fmt::format("steady-state detector: {} = {} at time {:g} is not finite",
                                                   names_[k], values[k], time));
            sum_[k] += values[k];
        }
        if (++count_ < samples_per_window_) return steady();
        SteadyWindow w;
        w.end_time = time;
        for (double s : sum_) w.mean.push_back(s / static_cast<double>(samples_per_window_));
        if (!windows_.empty()) {
            bool pass = true;
            for (std::size_t k = 0; k < w.mean.size(); ++k) {
                w.change.push_back(relative_change(windows_.back().mean[k], w.mean[k]));
                pass = pass && w.change.back() < options_.tolerance;
            }
            passes_ = pass ? passes_ + 1 : 0;
            if (!steady_ && passes_ >= options_.consecutive) {
                steady_ = true;
                steady_time_ = time;
            }
        }
        windows_.push_back(std::move(w));
        std::fill(sum_.begin(), sum_.end(), 0.0);
        count_ = 0;
        return steady();
    }

    /// True once the criterion has been met (latched).
    [[nodiscard]] bool steady() const noexcept { return steady_; }
    /// Time at which it was met (NaN before).
    [[nodiscard]] double steady_time() const noexcept { return steady_time_; }
    [[nodiscard]] const std::vector<SteadyWindow>& windows() const noexcept { return windows_; }
    [[nodiscard]] const std::vector<std::string>& names() const noexcept { return names_; }
    [[nodiscard]] const SteadyStateOptions& options() const noexcept { return options_; }
    [[nodiscard]] std::size_t samples_per_window() const noexcept { return samples_per_window_; }
    /// Largest relative change of the last comparison (NaN before two windows).
    [[nodiscard]] double last_max_change() const noexcept {
        if (windows_.empty() || windows_.back().change.empty()) return std::numeric_limits<double>::quiet_NaN();
        double m = 0;
        for (double c : windows_.back().change) m = std::max(m, c);
        return m;
    }

    [[nodiscard]] static double relative_change(double a, double b) noexcept {
        if (a == 0.0) return b == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
        return std::abs(b - a) / std::abs(a);
    }

    /// Exact state for checkpoints (the options and names must match on load).
    void save(std::ostream& os) const {
        os.write("STDY", 4);
        binary::put<std::uint64_t>(os, names_.size());
        binary::put<std::uint64_t>(os, samples_per_window_);
        binary::put<std::uint64_t>(os, count_);
        binary::put_vector(os, sum_);
        binary::put<std::int32_t>(os, passes_);
        binary::put<std::uint8_t>(os, steady_ ? 1 : 0);
        binary::put<double>(os, steady_time_);
        binary::put<std::uint64_t>(os, windows_.size());
        for (const auto& w : windows_) {
            binary::put<double>(os, w.end_time);
            binary::put_vector(os, w.mean);
            binary::put_vector(os, w.change);
        }
    }
    /// Restore a state written by save(); throws std::runtime_error (unchanged on error).
    void load(std::istream& is) {
        binary::expect_tag(is, "STDY", "steady-state detector");
        const auto n = binary::get<std::uint64_t>(is, "steady.names");
        const auto per = binary::get<std::uint64_t>(is, "steady.samples_per_window");
        if (n != names_.size() || per != samples_per_window_)
            throw std::runtime_error("steady-state detector saved with other quantities or window length");
        const auto count = binary::get<std::uint64_t>(is, "steady.count");
        auto sum = binary::get_vector<double>(is, "steady.sum");
        const auto passes = binary::get<std::int32_t>(is, "steady.passes");
        const bool steady = binary::get<std::uint8_t>(is, "steady.flag") != 0;
        const double st = binary::get<double>(is, "steady.time");
        const auto nw = binary::get<std::uint64_t>(is, "steady.windows");
        if (sum.size() != n || count >= per || nw > binary::remaining(is))
            throw std::runtime_error("steady-state detector: inconsistent saved state");
        std::vector<SteadyWindow> ws;
        for (std::uint64_t k = 0; k < nw; ++k) {
            SteadyWindow w;
            w.end_time = binary::get<double>(is, "steady.window.end");
            w.mean = binary::get_vector<double>(is, "steady.window.mean");
            w.change = binary::get_vector<double>(is, "steady.window.change");
            if (w.mean.size() != n) throw std::runtime_error("steady-state detector: window of the wrong size");
            ws.push_back(std::move(w));
        }
        count_ = static_cast<std::size_t>(count);
        sum_ = std::move(sum);
        passes_ = passes;
        steady_ = steady;
        steady_time_ = st;
        windows_ = std::move(ws);
    }

private:
    std::vector<std::string> names_;
    SteadyStateOptions options_;
    std::size_t samples_per_window_ = 1, count_ = 0;
    std::vector<double> sum_;
    int passes_ = 0;
    bool steady_ = false;
    double steady_time_ = std::numeric_limits<double>::quiet_NaN();
    std::vector<SteadyWindow> windows_;
};

} // namespace granular
