#pragma once
// The neighbour-search policy concept (Cabana-style: interchangeable, each tested against the
// all-pairs reference). A policy fills a PairList with every pair that may be in contact:
// at least all pairs with |x_i - x_j| < r_i + r_j (minimum image on periodic axes).
#include <concepts>
#include <utility>
#include <cstddef>

#include "granular/domain.hpp"
#include "granular/neighbour/pair_list.hpp"
#include "granular/particles.hpp"

namespace granular {

template <class N>
concept NeighbourSearch = requires(N& n, const N& cn, const ParticleData& p, const Domain& d, PairList& l) {
    /// bring the list up to date for the current positions; true when it was rebuilt
    { n.update(p, d, l) } -> std::same_as<bool>;
    /// force a rebuild at the next update (after reordering, reading a state, ...)
    n.invalidate();
    { cn.rebuild_count() } -> std::convertible_to<std::size_t>;
    /// extra distance beyond r_i + r_j kept in the list [D]
    { cn.skin() } -> std::convertible_to<double>;
};

/// A neighbour search whose rebuild test can run over sub-ranges of the particles inside the
/// simulator's own passes (fused, threaded); optional.
template <class N>
concept RangedNeighbourSearch =
    NeighbourSearch<N> && requires(N& n, const N& cn, const ParticleData& p, const Domain& d, PairList& l,
                                   std::size_t b, std::size_t e, bool moved) {
        { cn.moved_beyond_half_skin(p, d, b, e) } -> std::same_as<bool>;
        { n.update(p, d, l, moved) } -> std::same_as<bool>;
    };

/// A ranged neighbour search that can also tell, one step ahead, whether a bound on every
/// particle's next displacement may trigger a rebuild (VerletList); optional.
template <class N>
concept AheadNeighbourSearch =
    RangedNeighbourSearch<N> && requires(const N& cn, const ParticleData& p, const Domain& d, std::size_t b,
                                         std::size_t e, double x) {
        { cn.max_displacement2(p, d, b, e) } -> std::same_as<double>;
        { cn.beyond_half_skin(x) } -> std::same_as<bool>;
        { cn.may_move_beyond_half_skin(x, x, cn.frame_shift(), d) } -> std::same_as<bool>;
    };

/// An ahead neighbour search whose displacement measure can run grain by grain inside the
/// simulator's fused begin pass: displacements(d)(i, x, y, z), valid while has_reference(p)
/// (else every displacement counts as infinite); optional.
template <class N>
concept PointwiseNeighbourSearch =
    AheadNeighbourSearch<N> && requires(const N& cn, const ParticleData& p, const Domain& d, std::size_t i, double x) {
        { cn.has_reference(p) } -> std::same_as<bool>;
        { cn.displacements(d)(i, x, x, x) } -> std::same_as<double>;
    };

/// A neighbour search whose no-rebuild update can take its frame estimate's sample from ranges
/// sampled inside the simulator's passes, while the grains are in cache: sample_frame over
/// ranges that cover every particle, merged, then keep(sample, d) = keep(p, d); optional.
template <class N>
concept SampledKeepNeighbourSearch =
    requires(N& n, const N& cn, const ParticleData& p, const Domain& d, std::size_t b, typename N::FrameSample& s) {
        cn.sample_frame(p, d, b, b, s);
        { cn.sample_range(p, d, b, b, s) } noexcept;  // the same without its checks
        n.keep(std::as_const(s), d);
        s.merge(std::as_const(s));
    };

} // namespace granular
