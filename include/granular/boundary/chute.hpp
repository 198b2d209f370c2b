#pragma once
// The paper's chute (section 2, figure 1): periodic in x with length L, flat frictional side
// walls at y = 0 and y = W, flat frictional floor at z = 0, open top. The cell is tilted by
// theta: gravity g (sin theta, 0, -cos theta) in the frame of the cell (x downslope, z normal).
#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <span>

#include "granular/boundary/concepts.hpp"
#include "granular/error.hpp"

namespace granular {

class ChuteBoundary {
public:
    /// length L, width W [D], inclination [degrees] in [0, 90), gravity magnitude [g]
    ChuteBoundary(double length, double width, double angle_degrees, double gravity = 1.0)
        : length_(length), width_(width), angle_(angle_degrees), g_(gravity) {
        require_positive("length", length);
        require_positive("width", width);
        require_range("angle", angle_degrees, 0.0, bound::closed, 90.0, bound::open);
        require_non_negative("gravity", gravity);
        walls_ = {Wall{1, 0.0, +1.0, "side wall y = 0"}, Wall{1, width, -1.0, "side wall y = W"},
                  Wall{2, 0.0, +1.0, "floor z = 0"}};
    }

    [[nodiscard]] Domain domain() const noexcept {
        return Domain{{0.0, 0.0, 0.0}, {length_, width_, 0.0}, {true, false, false}};
    }
    [[nodiscard]] Vec3 gravity() const noexcept {
        const double t = angle_ * std::numbers::pi / 180.0;
        return {g_ * std::sin(t), 0.0, -g_ * std::cos(t)};
    }
    [[nodiscard]] std::span<const Wall> walls() const noexcept { return walls_; }
    /// Positions move less than L per step, so one compare-and-add per side suffices.
    void wrap(ParticleData& p) const noexcept { wrap(p, 0, p.size()); }
    void wrap(ParticleData& p, std::size_t b, std::size_t e) const noexcept {
        const ParticleColumns c = p.columns();
        for (std::size_t i = b; i < e; ++i) wrap_particle(c, i);
    }
    [[gnu::always_inline]] void wrap_particle(const ParticleColumns& c, std::size_t i) const noexcept {
        const double L = length_;
        c.x[i] += c.x[i] < 0.0 ? L : 0.0;
        c.x[i] -= c.x[i] >= L ? L : 0.0;
    }

    [[nodiscard]] double length() const noexcept { return length_; }
    [[nodiscard]] double width() const noexcept { return width_; }
    [[nodiscard]] double angle() const noexcept { return angle_; }

private:
    double length_, width_, angle_, g_;
    std::array<Wall, 3> walls_;
};

/// A fully periodic box without walls; optional uniform gravity. For gas tests.
class PeriodicBox {
public:
    PeriodicBox(Vec3 lengths, Vec3 gravity = {}) : l_(lengths), g_(gravity) {
        require_finite("gravity x", gravity.x);
        require_finite("gravity y", gravity.y);
        require_finite("gravity z", gravity.z);
        require_positive("box length x", lengths.x);
        require_positive("box length y", lengths.y);
        require_positive("box length z", lengths.z);
    }
    [[nodiscard]] Domain domain() const noexcept { return Domain{{0, 0, 0}, {l_.x, l_.y, l_.z}, {true, true, true}}; }
    [[nodiscard]] Vec3 gravity() const noexcept { return g_; }
    [[nodiscard]] std::span<const Wall> walls() const noexcept { return {}; }
    void wrap(ParticleData& p) const noexcept { wrap(p, 0, p.size()); }
    void wrap(ParticleData& p, std::size_t b, std::size_t e) const noexcept {
        const ParticleColumns c = p.columns();
        for (std::size_t i = b; i < e; ++i) wrap_particle(c, i);
    }
    [[gnu::always_inline]] void wrap_particle(const ParticleColumns& c, std::size_t i) const noexcept {
        c.x[i] -= l_.x * std::floor(c.x[i] / l_.x);
        c.y[i] -= l_.y * std::floor(c.y[i] / l_.y);
        c.z[i] -= l_.z * std::floor(c.z[i] / l_.z);
    }

private:
    Vec3 l_, g_;
};

/// Open space with a flat floor at z = 0 and gravity; for single-particle tests.
class FloorBoundary {
public:
    explicit FloorBoundary(Vec3 gravity) : g_(gravity) {
        require_finite("gravity x", gravity.x);
        require_finite("gravity y", gravity.y);
        require_finite("gravity z", gravity.z);
    }
    [[nodiscard]] Domain domain() const noexcept { return Domain{{0, 0, 0}, {0, 0, 0}, {false, false, false}}; }
    [[nodiscard]] Vec3 gravity() const noexcept { return g_; }
    [[nodiscard]] std::span<const Wall> walls() const noexcept { return {&floor_, 1}; }
    void wrap(ParticleData&) const noexcept {}
    void wrap(ParticleData&, std::size_t, std::size_t) const noexcept {}
    [[gnu::always_inline]] void wrap_particle(const ParticleColumns&, std::size_t) const noexcept {}

private:
    Vec3 g_;
    Wall floor_{2, 0.0, +1.0, "floor z = 0"};
};

static_assert(RangedBoundary<ChuteBoundary>);
static_assert(RangedBoundary<PeriodicBox>);
static_assert(RangedBoundary<FloorBoundary>);
static_assert(PointwiseBoundary<ChuteBoundary>);
static_assert(PointwiseBoundary<PeriodicBox>);
static_assert(PointwiseBoundary<FloorBoundary>);

} // namespace granular
