#pragma once
// The boundary policy: what lies around the particles. It gives the periodic axes and box
// (Domain), a uniform body-force acceleration (gravity), a set of flat axis-aligned frictional
// walls, and wraps positions on periodic axes. Wall contacts are evaluated by the simulator
// with the same contact model as pairs (wall of infinite mass, at rest).
#include <concepts>
#include <cstddef>
#include <span>

#include "granular/domain.hpp"
#include "granular/particles.hpp"
#include "granular/vec3.hpp"

namespace granular {

/// A flat wall perpendicular to axis `axis` at coordinate `position`; particles live on the
/// side `direction` (+1: coordinate > position, -1: coordinate < position).
struct Wall {
    int axis;
    double position;
    double direction;
    const char* name;
};

template <class B>
concept Boundary = requires(const B& cb, ParticleData& p) {
    { cb.domain() } -> std::same_as<Domain>;
    { cb.gravity() } -> std::convertible_to<Vec3>;
    { cb.walls() } -> std::convertible_to<std::span<const Wall>>;
    cb.wrap(p);
};

/// A boundary that can also wrap a sub-range [begin, end) of the particles (for the
/// simulator's parallel, cache-blocked passes); optional.
template <class B>
concept RangedBoundary = Boundary<B> && requires(const B& cb, ParticleData& p, std::size_t b, std::size_t e) {
    cb.wrap(p, b, e);
};

/// A boundary that can also wrap grain i alone, wrap_particle(c, i), with the operations of
/// its ranged wrap (for the simulator's fused per-grain loops); optional.
template <class B>
concept PointwiseBoundary = RangedBoundary<B> && requires(const B& cb, const ParticleColumns& c, std::size_t i) {
    { cb.wrap_particle(c, i) } noexcept;
};

} // namespace granular
