#pragma once
// Work shares of the threads of the simulator's force pass. Each thread runs one chunk of
// whole pair-list rows; the chunks are cut where a cost model (particles and list pairs)
// reaches each thread's share. The shares follow the threads' measured speeds, so that a core
// slowed by the host or by another process gets less. Only the balance depends on this,
// never the results (the summation order does not depend on the chunks).
#include <algorithm>
#include <cstddef>
#include <limits>
#include <span>

#include <fmt/format.h>

#include "granular/error.hpp"

namespace granular {

/// One rebalancing step of the shares of C chunks (they sum to 1), from the model cost
/// `model[c]` each chunk had and the seconds `busy[c]` its thread spent on it. The target share
/// of chunk c is its thread's speed model[c] / busy[c] over the sum of the speeds, the share
/// at which every thread would be busy for the same time. Each share moves half way to its
/// target (the measurements are noisy), is clamped to [1/(4C), 2/C] and the shares are
/// renormalised. With constant speeds the shares converge geometrically to the target, whatever
/// the split they start from. Returns false, and changes nothing, when a measurement is not
/// positive and finite.
inline bool rebalance_shares(std::span<double> share, std::span<const double> model, std::span<const double> busy) {
    if (model.size() != share.size() || busy.size() != share.size())
        throw parameter_error(fmt::format("rebalance_shares: {} model costs and {} busy times for {} shares "
                                          "(allowed: one of each per share)",
                                          model.size(), busy.size(), share.size()));
    const std::size_t C = share.size();
    if (C == 0) return false;
    double speed_sum = 0.0;
    for (std::size_t c = 0; c < C; ++c) {
        const double speed = model[c] / busy[c];
        if (!(model[c] > 0.0 && busy[c] > 0.0 && speed < std::numeric_limits<double>::infinity())) return false;
        speed_sum += speed;
    }
    const auto Cd = static_cast<double>(C);
    double sum = 0.0;
    for (std::size_t c = 0; c < C; ++c) {
        const double target = model[c] / busy[c] / speed_sum;
        share[c] = std::clamp(0.5 * (share[c] + target), 0.25 / Cd, 2.0 / Cd);
        sum += share[c];
    }
    for (double& s : share) s /= sum;
    return true;
}

} // namespace granular
