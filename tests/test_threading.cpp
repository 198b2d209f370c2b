// The threading primitives of the force pass: the team barrier (every write before it is seen
// by every thread after it, also when a thread arrives late enough that the others sleep) and
// the rebalancing of the threads' work shares (it converges to the shares at which threads of
// different speeds are busy for the same time).
#include <catch2/catch.hpp>

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <thread>
#include <vector>

#include <granular/error.hpp>
#include <granular/load_balance.hpp>
#include <granular/team_barrier.hpp>

using namespace granular;

TEST_CASE("team barrier: no thread passes before all arrived, and all see each other's writes", "[threads]") {
    // more threads than the CI machine's 2 cores: the waiting threads must spin, then sleep
    constexpr std::size_t team = 4;
    constexpr int rounds = 2000;
    TeamBarrier barrier;
    std::array<std::atomic<int>, team> slot{};
    std::atomic<int> stale{0};
    std::vector<std::thread> threads;
    for (std::size_t t = 0; t < team; ++t)
        threads.emplace_back([&, t] {
            for (int r = 1; r <= rounds; ++r) {
                slot[t].store(r, std::memory_order_relaxed);
                barrier.arrive_and_wait(team);
                for (std::size_t u = 0; u < team; ++u)
                    if (slot[u].load(std::memory_order_relaxed) != r) stale.fetch_add(1);
                barrier.arrive_and_wait(team);  // nobody writes round r + 1 before all have read
            }
        });
    for (auto& th : threads) th.join();
    CHECK(stale.load() == 0);
}

TEST_CASE("team barrier: threads that waited past the spin limit (asleep) are woken", "[threads]") {
    constexpr std::size_t team = 3;
    TeamBarrier barrier;
    std::atomic<long long> arrived_late{0};
    std::array<long long, team> left{};
    auto now = [] {
        return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch())
            .count();
    };
    std::vector<std::thread> threads;
    for (std::size_t t = 0; t < team; ++t)
        threads.emplace_back([&, t] {
            for (int r = 0; r < 3; ++r) {
                if (t == 0) {
                    // far beyond TeamBarrier::spin_limit pauses: the others are asleep by now
                    std::this_thread::sleep_for(std::chrono::milliseconds(20));
                    arrived_late.store(now());
                }
                barrier.arrive_and_wait(team);
                if (r == 2) left[t] = now();
            }
        });
    for (auto& th : threads) th.join();
    for (std::size_t t = 0; t < team; ++t) CHECK(left[t] >= arrived_late.load());
}

TEST_CASE("work shares converge to the threads' speeds", "[threads][balance]") {
    // chunk c holds share[c] of the model cost and its thread does speed[c] units per second
    auto converge = [](std::vector<double> share, const std::vector<double>& speed, int builds) {
        for (int b = 0; b < builds; ++b) {
            std::vector<double> model(share.size()), busy(share.size());
            for (std::size_t c = 0; c < share.size(); ++c) {
                model[c] = 1000.0 * share[c];
                busy[c] = model[c] / speed[c];
            }
            REQUIRE(rebalance_shares(share, model, busy));
        }
        return share;
    };
    SECTION("two threads, one twice as fast: shares 1/3 and 2/3, equal busy times") {
        const auto s = converge({0.5, 0.5}, {1.0, 2.0}, 40);
        CHECK(s[0] == Approx(1.0 / 3.0).margin(1e-9));
        CHECK(s[1] == Approx(2.0 / 3.0).margin(1e-9));
        CHECK(s[0] / 1.0 == Approx(s[1] / 2.0));  // busy time share / speed
    }
    SECTION("three threads, one at half speed, from an uneven start") {
        const auto s = converge({0.2, 0.3, 0.5}, {1.0, 1.0, 0.5}, 40);
        CHECK(s[0] == Approx(0.4).margin(1e-9));
        CHECK(s[1] == Approx(0.4).margin(1e-9));
        CHECK(s[2] == Approx(0.2).margin(1e-9));
    }
    SECTION("equal speeds keep equal shares") {
        const auto s = converge({0.5, 0.5}, {3.0, 3.0}, 1);
        CHECK(s[0] == Approx(0.5));
        CHECK(s[1] == Approx(0.5));
    }
    SECTION("a thread almost stopped still gets a quarter of an equal share") {
        const auto s = converge({0.5, 0.5}, {1.0, 1e-6}, 40);
        CHECK(s[1] >= 0.125 / (0.125 + 1.0) - 1e-12);
        CHECK(s[0] + s[1] == Approx(1.0));
    }
    SECTION("a measurement that is not positive changes nothing") {
        std::vector<double> share{0.3, 0.7};
        const std::vector<double> model{1.0, 1.0};
        CHECK_FALSE(rebalance_shares(share, model, std::vector<double>{0.0, 1.0}));
        CHECK_FALSE(rebalance_shares(share, std::vector<double>{-1.0, 1.0}, std::vector<double>{1.0, 1.0}));
        CHECK(share == std::vector<double>{0.3, 0.7});
    }
    SECTION("sizes that do not match are named") {
        std::vector<double> share{0.5, 0.5};
        CHECK_THROWS_MATCHES(rebalance_shares(share, std::vector<double>{1.0}, std::vector<double>{1.0, 1.0}),
                             parameter_error, Catch::Message("rebalance_shares: 1 model costs and 2 busy times for 2 "
                                                             "shares (allowed: one of each per share)"));
    }
}

TEST_CASE("progress flag: a later step's progress compares greater, and reset forgets it", "[threads]") {
    ProgressFlag flag;
    CHECK_FALSE(flag.reached(1, 0 + 1));
    flag.publish(7, 100);
    CHECK(flag.reached(7, 100));
    CHECK(flag.reached(7, 99));
    CHECK(flag.reached(6, ProgressFlag::max_count));  // any count of an earlier step
    CHECK_FALSE(flag.reached(7, 101));
    CHECK_FALSE(flag.reached(8, 0));
    // the largest token with the largest count
    flag.publish(ProgressFlag::max_token, ProgressFlag::max_count);
    CHECK(flag.reached(ProgressFlag::max_token, ProgressFlag::max_count));
    CHECK(flag.reached(ProgressFlag::max_token - 1, ProgressFlag::max_count));
    flag.reset();
    CHECK_FALSE(flag.reached(1, 0));
    CHECK(flag.reached(0, 0));
    // wait_for returns once another thread publishes
    std::thread other([&flag] {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        flag.publish(3, 2);
    });
    flag.wait_for(3, 2);
    CHECK(flag.reached(3, 2));
    other.join();
}

TEST_CASE("progress tokens start again, with the flags reset, before they would wrap", "[threads]") {
    int resets = 0;
    auto reset = [&resets] { ++resets; };
    ProgressTokens tokens;
    CHECK(tokens.begin_region(10, reset) == 1);
    tokens.end_region(4);  // the region ended after 4 of its 10 steps
    CHECK(tokens.begin_region(10, reset) == 5);
    tokens.end_region(10);
    CHECK(resets == 0);
    // a region that fits below the limit exactly, then one that does not
    ProgressTokens late(ProgressFlag::max_token - 10);
    CHECK(late.begin_region(10, reset) == ProgressFlag::max_token - 9);
    late.end_region(10);
    CHECK(late.used() == ProgressFlag::max_token);
    CHECK(resets == 0);
    CHECK(late.begin_region(1, reset) == 1);
    CHECK(resets == 1);
    CHECK(late.restarts() == 1);
    // the longest region from anywhere: its last token stays at or below the limit
    ProgressTokens any(ProgressFlag::max_token - ProgressTokens::max_region_steps + 1);
    const auto first = any.begin_region(ProgressTokens::max_region_steps, reset);
    CHECK(first + ProgressTokens::max_region_steps - 1 <= ProgressFlag::max_token);
}

TEST_CASE("progress tokens reject regions out of range", "[threads]") {
    auto reset = [] {};
    ProgressTokens tokens;
    CHECK_THROWS_WITH((void)tokens.begin_region(0, reset), Catch::Contains("steps = 0") && Catch::Contains("[1, "));
    CHECK_THROWS_AS((void)tokens.begin_region(ProgressTokens::max_region_steps + 1, reset), parameter_error);
    CHECK(tokens.used() == 0);  // a rejected region hands out nothing
    CHECK(tokens.begin_region(10, reset) == 1);
    // a region ends after at most the steps it asked for
    CHECK_THROWS_WITH(tokens.end_region(11), Catch::Contains("steps = 11") && Catch::Contains("10]"));
    tokens.end_region(10);
    CHECK(tokens.used() == 10);
    CHECK_THROWS_AS(tokens.end_region(1), parameter_error);  // no region begun
    CHECK_THROWS_WITH(ProgressTokens(ProgressFlag::max_token + 1), Catch::Contains("used = "));
    CHECK_NOTHROW(ProgressTokens(ProgressFlag::max_token));
}

TEST_CASE("progress flag: progress that goes back is reported", "[threads]") {
    ProgressFlag flag;
    flag.publish(5, 3);
    flag.publish(5, 3);  // the same progress again is not going back
    flag.publish(6, 0);
    CHECK_FALSE(flag.went_back());
    flag.publish(5, 10);  // an earlier step's: a token reused without reset
    CHECK(flag.went_back());
    flag.reset();
    CHECK_FALSE(flag.went_back());
    flag.publish(1, 0);
    CHECK_FALSE(flag.went_back());
}
