#pragma once
// A barrier for the threads of one parallel region (an OpenMP team), and a progress flag for
// the waits between two threads. The simulator's threaded step meets at one to three barriers;
// on the 2-core development VM an OpenMP barrier took 1.5 us and a barrier followed by
// `omp single` 2.6 us, this one 0.3-0.5 us (docs/performance.md). It spins on the
// generation counter for a bounded time, then sleeps on it (C++20 atomic wait: a futex on
// Linux), so a thread that waits long, or shares its core, does not burn the core.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <thread>

#include "granular/error.hpp"

namespace granular {

/// Pause hint for spin-waits (lets the sibling hyperthread and the memory system breathe).
inline void spin_pause() noexcept {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    asm volatile("yield");
#endif
}

class TeamBarrier {
public:
    /// Spins (with a pause hint) before a waiting thread sleeps: about 0.1-0.5 ms.
    static constexpr int spin_limit = 1 << 13;

    /// Wait until `team` threads (every thread of the team, the same number in each) have
    /// arrived. Writes made before the call by any thread are visible to all after it.
    void arrive_and_wait(std::size_t team) noexcept {
        const unsigned generation = generation_.load(std::memory_order_acquire);
        if (arrived_.fetch_add(1, std::memory_order_acq_rel) + 1 == team) {
            // the last one: reset the count before releasing the others (they may arrive at
            // the next barrier as soon as they see the new generation)
            arrived_.store(0, std::memory_order_relaxed);
            generation_.store(generation + 1, std::memory_order_release);
            generation_.notify_all();  // no system call when nobody sleeps
            return;
        }
        for (int k = 0; k < spin_limit; ++k) {
            if (generation_.load(std::memory_order_acquire) != generation) return;
            spin_pause();
        }
        while (generation_.load(std::memory_order_acquire) == generation) generation_.wait(generation, std::memory_order_acquire);
    }

private:
    // on lines of their own: the arrivals do not disturb the spinning readers of the generation
    alignas(64) std::atomic<std::size_t> arrived_{0};
    alignas(64) std::atomic<unsigned> generation_{0};
};

/// Progress of one thread through a step's work, for the threads that wait on part of it:
/// publish(token, count) after the first `count` items of the step with `token` are done;
/// wait_for(token, count) until they are (or a later step's progress is published). Tokens
/// increase from step to step, from 1 up to max_token (ProgressTokens hands them out and
/// starts again, after reset(), before they would pass it); counts stay below 2^32.
class ProgressFlag {
public:
    static constexpr std::uint64_t max_token = (std::uint64_t{1} << 32) - 1;
    static constexpr std::uint64_t max_count = (std::uint64_t{1} << 32) - 1;

    ProgressFlag() = default;
    ProgressFlag(const ProgressFlag&) noexcept {}
    ProgressFlag& operator=(const ProgressFlag&) noexcept { return *this; }
    ~ProgressFlag() = default;

    /// By the one thread that owns the flag. Progress never goes back: if it would (a token
    /// reused without reset()), went_back() says so afterwards.
    void publish(std::uint64_t token, std::uint64_t count) noexcept {
        const std::uint64_t value = encode(token, count);
        if (value < value_.load(std::memory_order_relaxed)) went_back_ = true;
        value_.store(value, std::memory_order_release);
    }
    /// Whether a publish went back since the last reset (read after the threads have joined).
    [[nodiscard]] bool went_back() const noexcept { return went_back_; }
    /// Whether the progress (token, count) has been published (wait_for would not wait).
    [[nodiscard]] bool reached(std::uint64_t token, std::uint64_t count) const noexcept {
        return value_.load(std::memory_order_acquire) >= encode(token, count);
    }
    void wait_for(std::uint64_t token, std::uint64_t count) const noexcept {
        const std::uint64_t wanted = encode(token, count);
        for (int k = 0; value_.load(std::memory_order_acquire) < wanted; ++k) {
            if (k < TeamBarrier::spin_limit) spin_pause();
            else std::this_thread::yield();
        }
    }
    /// Back to "nothing published"; only while no thread publishes or waits on the flag.
    void reset() noexcept {
        value_.store(0, std::memory_order_relaxed);
        went_back_ = false;
    }

private:
    // the token in the high half, the count in the low: later steps compare greater
    [[nodiscard]] static constexpr std::uint64_t encode(std::uint64_t token, std::uint64_t count) noexcept {
        return token << 32 | count;
    }
    alignas(64) std::atomic<std::uint64_t> value_{0};
    bool went_back_ = false;  // the owner's, on the value's line
};

/// The tokens of the ProgressFlags of successive parallel regions, one per step of a region.
/// A region asks for at most max_region_steps tokens; when they would pass
/// ProgressFlag::max_token, every flag is reset and the tokens start again at 1 (otherwise
/// token << 32 would wrap and an old step's progress would compare greater than a new one's).
class ProgressTokens {
public:
    static constexpr std::uint64_t max_region_steps = std::uint64_t{1} << 31;

    ProgressTokens() = default;
    /// As if `used` (<= ProgressFlag::max_token) tokens had been handed out already (tests
    /// start near the limit).
    explicit ProgressTokens(std::uint64_t used) : used_(used) {
        require_range("used", static_cast<double>(used), 0.0, bound::closed, static_cast<double>(ProgressFlag::max_token),
                      bound::closed);
    }

    /// The first token of a region of at most `steps` (<= max_region_steps) steps, between
    /// regions (no thread waits on a flag). `reset_flags()` resets every flag of the caller's
    /// when the tokens start again.
    template <class ResetFlags>
    [[nodiscard]] std::uint64_t begin_region(std::uint64_t steps, ResetFlags&& reset_flags) {
        require_range("steps", static_cast<double>(steps), 1.0, bound::closed, static_cast<double>(max_region_steps),
                      bound::closed);
        if (used_ + steps > ProgressFlag::max_token) {
            reset_flags();
            used_ = 0;
            ++restarts_;
        }
        asked_ = steps;
        return used_ + 1;
    }
    /// After a region that used `steps` tokens (its first token and the steps continued after
    /// it): at most the steps its begin_region asked for.
    void end_region(std::uint64_t steps) {
        require_range("steps", static_cast<double>(steps), 0.0, bound::closed, static_cast<double>(asked_), bound::closed);
        used_ += steps;
        asked_ = 0;
    }

    [[nodiscard]] std::uint64_t used() const noexcept { return used_; }
    /// How often the tokens started again (for tests).
    [[nodiscard]] std::uint64_t restarts() const noexcept { return restarts_; }

private:
    std::uint64_t used_ = 0;
    std::uint64_t restarts_ = 0;
    std::uint64_t asked_ = 0;  ///< the steps of the region begun (0 between regions)
};

} // namespace granular
