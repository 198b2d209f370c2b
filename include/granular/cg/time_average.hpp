#pragma once
// granular/cg/time_average.hpp — time averaging of snapshots with block-averaged standard errors,
// and the steady-state test the paper uses (relative change of global quantities < 1 % between
// successive windows).
//
// Any fields policy F: BasicTimeAverage<F>, BasicCoarseGrainedFields<F>; TimeAverage and
// CoarseGrainedFields are those of the default BinaryMixtureFields.
// Mean:  the raw moments (Σφ, Σ m v φ, Σ m v⊗v φ, ...) are summed over all snapshots and the fields
//        derived once from their time average, so V = ⟨Σ m v φ⟩/⟨Σ m φ⟩ (mass-weighted) and the
//        kinetic stress is taken about the time-averaged velocity.
// Error: the snapshots are cut into consecutive blocks of `snapshots_per_block`; the fields of each
//        completed block are derived from that block's mean moments, and the standard error of the
//        mean is  se = sqrt( Σ_b (f_b − f̄)² / (B (B − 1)) )  over the B completed blocks.  Blocks
//        should be longer than the correlation time.  With B < 2 the error is NaN (written "nan").

#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <string_view>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "granular/cg/coarse_grainer.hpp"
#include "granular/cg/fields.hpp"
#include "granular/cg/validation.hpp"

namespace granular::cg {

/// Fields of policy F on a grid: the time mean, its standard error, and what produced them.
template <CoarseGrainingFields F>
struct BasicCoarseGrainedFields {
  using Policy = F;
  Grid grid;
  CoarseGrainingMetadata metadata;
  typename F::Values mean;
  typename F::Values se;           ///< standard error of the mean (NaN where unavailable)
  std::size_t snapshots = 0;
  std::size_t blocks = 0;          ///< completed blocks used for se
  std::size_t snapshots_per_block = 0;
};

/// Fields of the default policy (BinaryMixtureFields).
using CoarseGrainedFields = BasicCoarseGrainedFields<BinaryMixtureFields>;

/// Fields of a single snapshot (se = NaN).
template <class C, class K, class F>
[[nodiscard]] BasicCoarseGrainedFields<F> snapshot_fields(const CoarseGrainer<C, K, F>& cg, const ParticleSpans& particles) {
  BasicCoarseGrainedFields<F> out;
  out.grid = cg.grid();
  out.metadata = cg.metadata();
  out.mean = derive_fields(cg.moments(particles));
  out.se = make_values<F>(cg.grid().size(), std::numeric_limits<double>::quiet_NaN());
  out.snapshots = 1;
  return out;
}

template <CoarseGrainingFields F>
class BasicTimeAverage {
 public:
  using Moments = BasicRawMoments<F>;
  using Values = typename F::Values;

  /// `snapshots_per_block` >= 1: length of the blocks used for the standard error.
  template <class C, class K>
  explicit BasicTimeAverage(const CoarseGrainer<C, K, F>& cg, std::size_t snapshots_per_block = 10)
      : grid_(cg.grid()), metadata_(cg.metadata()), per_block_(snapshots_per_block) {
    if (snapshots_per_block < 1) throw_invalid_argument("snapshots_per_block", snapshots_per_block, ">= 1");
  }

  /// Add one snapshot's raw moments (from the same grid).
  void add(const Moments& snapshot) {
    if (snapshot.points != grid_.size())
      throw_invalid_argument("snapshot.points", snapshot.points, "equal to the grid size " + std::to_string(grid_.size()));
    if (snapshots_ == 0) {
      total_ = Moments(grid_.size(), snapshot.reference_velocity);
      block_ = total_;
    }
    total_.add(snapshot);
    block_.add(snapshot);
    ++snapshots_;
    if (++in_block_ == per_block_) {
      Moments m = block_;
      m.scale(1.0 / static_cast<double>(per_block_));
      add_block(derive_fields(m));
      block_.clear();
      in_block_ = 0;
    }
  }
  /// Coarse-grain `particles` with `cg` and add the snapshot.
  template <class C, class K>
  void add(const CoarseGrainer<C, K, F>& cg, const ParticleSpans& particles) {
    cg.moments(particles, scratch_);
    add(scratch_);
  }

  [[nodiscard]] std::size_t snapshots() const noexcept { return snapshots_; }
  [[nodiscard]] std::size_t completed_blocks() const noexcept { return blocks_; }

  /// Serialise the whole accumulated state (exact: raw IEEE doubles, native byte order) so that
  /// load() on an average built from the same coarse grainer continues bit-identically (used
  /// by checkpoints). Format version 2: "TAVG", u32 2, the policy name and slot count, grid size,
  /// block length, counters, the total and current-block moments (BasicRawMoments::data,
  /// point-major), and the block mean / M2 of every field of F::table.
  void save(std::ostream& os) const {
    os.write("TAVG", 4);
    put_raw(os, std::uint32_t{2});
    put_raw(os, static_cast<std::uint64_t>(F::name.size()));
    os.write(F::name.data(), static_cast<std::streamsize>(F::name.size()));
    put_raw(os, static_cast<std::uint64_t>(F::slots));
    put_raw(os, static_cast<std::uint64_t>(grid_.size()));
    put_raw(os, static_cast<std::uint64_t>(per_block_));
    put_raw(os, static_cast<std::uint64_t>(snapshots_));
    put_raw(os, static_cast<std::uint64_t>(in_block_));
    put_raw(os, static_cast<std::uint64_t>(blocks_));
    for (const Moments* m : {&total_, &block_}) {
      put_raw(os, static_cast<std::uint64_t>(m->points));
      for (int k = 0; k < 3; ++k) put_raw(os, m->reference_velocity[static_cast<std::size_t>(k)]);
      put_array(os, m->data.data(), m->data.size());
    }
    const bool have_blocks = blocks_ > 0;
    put_raw(os, static_cast<std::uint8_t>(have_blocks));
    if (have_blocks)
      for (const auto& info : F::table)
        for (const Values* f : {&block_mean_, &block_m2_}) put_array(os, (f->*(info.member)).data(), static_cast<std::size_t>((f->*(info.member)).size()));
    if (!os) throw std::runtime_error("granular::cg::TimeAverage::save: write failed");
  }
  /// Restore a state written by save() (format 2; the default policy also reads format 1, which
  /// held the S and L moments as two arrays). Throws std::runtime_error on truncated or
  /// inconsistent data or another fields policy, and std::invalid_argument if it was saved for
  /// another grid size or block length; on any error this average is left unchanged.
  void load(std::istream& is) {
    char tag[4];
    if (!is.read(tag, 4) || std::string_view(tag, 4) != "TAVG")
      throw std::runtime_error("granular::cg::TimeAverage::load: not a saved time average (tag TAVG missing)");
    const auto version = get_raw<std::uint32_t>(is);
    constexpr bool v1_layout = std::same_as<F, BinaryMixtureFields>;
    if (version == 2) {
      const auto name_size = get_raw<std::uint64_t>(is);
      if (name_size != F::name.size()) throw std::runtime_error("granular::cg::TimeAverage::load: saved for another fields policy");
      std::string name(F::name.size(), '\0');
      if (!name.empty() && !is.read(name.data(), static_cast<std::streamsize>(name.size())))
        throw std::runtime_error("granular::cg::TimeAverage::load: truncated data");
      if (name != F::name || get_raw<std::uint64_t>(is) != F::slots)
        throw std::runtime_error("granular::cg::TimeAverage::load: saved for another fields policy");
    } else if (!(version == 1 && v1_layout)) {
      throw std::runtime_error("granular::cg::TimeAverage::load: unknown format version");
    }
    const auto points = get_raw<std::uint64_t>(is), per_block = get_raw<std::uint64_t>(is);
    if (points != grid_.size())
      throw_invalid_argument("saved grid size", points, "equal to the grid size " + std::to_string(grid_.size()));
    if (per_block != per_block_)
      throw_invalid_argument("saved snapshots_per_block", per_block, "equal to " + std::to_string(per_block_));
    const auto snapshots = get_raw<std::uint64_t>(is), in_block = get_raw<std::uint64_t>(is), blocks = get_raw<std::uint64_t>(is);
    if (in_block >= per_block_ || blocks * per_block_ + in_block != snapshots)
      throw std::runtime_error("granular::cg::TimeAverage::load: inconsistent snapshot counters");
    Moments total, block;
    for (Moments* m : {&total, &block}) {
      m->points = static_cast<std::size_t>(get_raw<std::uint64_t>(is));
      if (m->points != 0 && m->points != grid_.size())
        throw std::runtime_error("granular::cg::TimeAverage::load: saved moments of the wrong size");
      for (int k = 0; k < 3; ++k) m->reference_velocity[static_cast<std::size_t>(k)] = get_raw<double>(is);
      if (version == 2) {
        m->data = get_array(is, m->points * F::slots);
      } else {  // format 1 (BinaryMixtureFields only): species arrays S, L of points × 12
        m->data.assign(m->points * F::slots, 0.0);
        for (std::size_t s = 0; s < 2; ++s) {
          const std::vector<double> v = get_array(is, m->points * moments_per_point);
          for (std::size_t g = 0; g < m->points; ++g)
            for (std::size_t k = 0; k < moments_per_point; ++k)
              m->data[g * F::slots + s * moments_per_point + k] = v[g * moments_per_point + k];
        }
      }
    }
    Values mean, m2;
    if (get_raw<std::uint8_t>(is) != 0) {
      mean = make_values<F>(grid_.size());
      m2 = make_values<F>(grid_.size());
      for (const auto& info : F::table)
        for (Values* f : {&mean, &m2}) {
          const std::vector<double> v = get_array(is, grid_.size());
          (f->*(info.member)) = Eigen::Map<const Eigen::ArrayXd>(v.data(), static_cast<Eigen::Index>(v.size()));
        }
    } else if (blocks != 0) {
      throw std::runtime_error("granular::cg::TimeAverage::load: block statistics missing");
    }
    total_ = std::move(total);
    block_ = std::move(block);
    block_mean_ = std::move(mean);
    block_m2_ = std::move(m2);
    snapshots_ = static_cast<std::size_t>(snapshots);
    in_block_ = static_cast<std::size_t>(in_block);
    blocks_ = static_cast<std::size_t>(blocks);
  }

  /// Mean fields and standard errors so far (throws std::logic_error before the first snapshot).
  [[nodiscard]] BasicCoarseGrainedFields<F> result() const {
    if (snapshots_ == 0) throw std::logic_error("granular::cg::TimeAverage::result: no snapshot added");
    BasicCoarseGrainedFields<F> out;
    out.grid = grid_;
    out.metadata = metadata_;
    Moments m = total_;
    m.scale(1.0 / static_cast<double>(snapshots_));
    out.mean = derive_fields(m);
    out.snapshots = snapshots_;
    out.blocks = blocks_;
    out.snapshots_per_block = per_block_;
    if (blocks_ < 2) {
      out.se = make_values<F>(grid_.size(), std::numeric_limits<double>::quiet_NaN());
    } else {
      out.se = block_m2_;
      const double B = static_cast<double>(blocks_);
      for (const auto& info : F::table) {
        Eigen::ArrayXd& a = out.se.*(info.member);
        // std::sqrt per cell, not Eigen's .sqrt(): with AVX-512, Eigen 3.4's packet sqrt under its
        // default EIGEN_FAST_MATH is rsqrt14 and two Newton steps (not correctly rounded:
        // sqrt(0.5625) = 0.75000000000000011; sqrt(inf) = NaN; below DBL_MIN, 0)
        a = (a / (B * (B - 1.0))).unaryExpr([](double v) { return std::sqrt(v); });
      }
    }
    return out;
  }

 private:
  template <class T>
  static void put_raw(std::ostream& os, const T& v) { os.write(reinterpret_cast<const char*>(&v), sizeof(T)); }
  static void put_array(std::ostream& os, const double* p, std::size_t n) {
    put_raw(os, static_cast<std::uint64_t>(n));
    os.write(reinterpret_cast<const char*>(p), static_cast<std::streamsize>(n * sizeof(double)));
  }
  template <class T>
  static T get_raw(std::istream& is) {
    T v;
    if (!is.read(reinterpret_cast<char*>(&v), sizeof(T)))
      throw std::runtime_error("granular::cg::TimeAverage::load: truncated data");
    return v;
  }
  static std::vector<double> get_array(std::istream& is, std::size_t expected) {
    const auto n = get_raw<std::uint64_t>(is);
    if (n != expected) throw std::runtime_error("granular::cg::TimeAverage::load: array of the wrong length");
    std::vector<double> v(expected);
    if (expected != 0 && !is.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(expected * sizeof(double))))
      throw std::runtime_error("granular::cg::TimeAverage::load: truncated data");
    return v;
  }
  void add_block(const Values& f) {  // Welford update of block mean and Σ (f_b − f̄)²
    if (blocks_ == 0) {
      block_mean_ = make_values<F>(grid_.size());
      block_m2_ = make_values<F>(grid_.size());
    }
    ++blocks_;
    const double B = static_cast<double>(blocks_);
    for (const auto& info : F::table) {
      Eigen::ArrayXd& mean = block_mean_.*(info.member);
      Eigen::ArrayXd& m2 = block_m2_.*(info.member);
      const Eigen::ArrayXd& x = f.*(info.member);
      const Eigen::ArrayXd delta = x - mean;
      mean += delta / B;
      m2 += delta * (x - mean);
    }
  }

  Grid grid_;
  CoarseGrainingMetadata metadata_;
  std::size_t per_block_;
  Moments total_, block_, scratch_;
  std::size_t snapshots_ = 0, in_block_ = 0, blocks_ = 0;
  Values block_mean_, block_m2_;
};

template <class C, class K, class F>
BasicTimeAverage(const CoarseGrainer<C, K, F>&, std::size_t) -> BasicTimeAverage<F>;
template <class C, class K, class F>
BasicTimeAverage(const CoarseGrainer<C, K, F>&) -> BasicTimeAverage<F>;

/// Time average of the default policy (BinaryMixtureFields).
using TimeAverage = BasicTimeAverage<BinaryMixtureFields>;

/// Relative change |b − a| / |a| (0 if both are 0, +inf if only a is 0).
[[nodiscard]] inline double relative_change(double a, double b) noexcept {
  if (a == 0.0) return b == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
  return std::abs(b - a) / std::abs(a);
}

/// Steady-state test: feed one sample of each chosen global quantity (e.g. total kinetic energy,
/// mass flow rate, centre-of-mass height) per call; the samples are averaged over consecutive
/// windows of `window` samples, and the flow is steady when every quantity's window mean changed by
/// less than `tolerance` (default 1 %) relative to the previous window.
class SteadyStateMonitor {
 public:
  SteadyStateMonitor(std::size_t quantities, std::size_t window, double tolerance = 0.01)
      : quantities_(quantities), window_(window), tolerance_(tolerance), sum_(quantities, 0.0) {
    if (quantities < 1) throw_invalid_argument("quantities", quantities, ">= 1");
    if (window < 1) throw_invalid_argument("window", window, ">= 1");
    require_positive("tolerance", tolerance);
  }
  /// Add one sample (values.size() must equal the number of quantities); returns steady().
  bool add(std::span<const double> values) {
    if (values.size() != quantities_)
      throw_invalid_argument("values.size()", values.size(), "equal to the number of quantities " + std::to_string(quantities_));
    for (std::size_t k = 0; k < quantities_; ++k) {
      require_finite("values[" + std::to_string(k) + "]", values[k]);
      sum_[k] += values[k];
    }
    if (++count_ == window_) {
      std::vector<double> mean(quantities_);
      for (std::size_t k = 0; k < quantities_; ++k) mean[k] = sum_[k] / static_cast<double>(window_);
      if (!previous_.empty()) {
        change_.assign(quantities_, 0.0);
        for (std::size_t k = 0; k < quantities_; ++k) change_[k] = relative_change(previous_[k], mean[k]);
      }
      previous_ = std::move(mean);
      std::fill(sum_.begin(), sum_.end(), 0.0);
      count_ = 0;
      ++windows_;
    }
    return steady();
  }
  /// True once two successive completed windows agree within the tolerance for every quantity.
  [[nodiscard]] bool steady() const noexcept {
    if (change_.empty()) return false;
    for (double c : change_)
      if (!(c < tolerance_)) return false;
    return true;
  }
  [[nodiscard]] std::size_t windows() const noexcept { return windows_; }
  /// Relative changes between the last two windows (empty before two windows are complete).
  [[nodiscard]] const std::vector<double>& last_relative_change() const noexcept { return change_; }

 private:
  std::size_t quantities_, window_;
  double tolerance_;
  std::vector<double> sum_, previous_, change_;
  std::size_t count_ = 0, windows_ = 0;
};

}  // namespace granular::cg
