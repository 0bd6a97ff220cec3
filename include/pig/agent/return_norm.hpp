// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Percentile return normalisation (DreamerV3 `Moments`, impl perc_ema).
///
/// algo.md §3: each update, lo ← 0.99·lo + 0.01·P5(R) and hi ← 0.99·hi + 0.01·P95(R)
/// over all H·N λ-returns (linear-interpolation percentiles, numpy's default),
/// state initialised at 0, no debiasing; the scale is S = max(1/max, hi − lo)
/// with max = 1, i.e. S = max(1, hi − lo). Advantages are (R − V)/S. Dividing by
/// a scale that never drops below 1 keeps small returns from being amplified
/// into noise.

#include <algorithm>
#include <array>
#include <cstddef>

#include "pig/core/error.hpp"

namespace pig::agent {

/// Linear-interpolation percentile q in [0, 100] of v[0..n), reordering v.
/// Matches numpy.percentile(method="linear"): position q/100·(n−1).
template <class S>
S percentile_inplace(S* v, std::size_t n, double q) {
  PIG_CHECK(n > 0, "percentile of an empty set");
  const double pos = q / 100.0 * static_cast<double>(n - 1);
  const std::size_t lo = static_cast<std::size_t>(pos);
  const double frac = pos - static_cast<double>(lo);
  std::nth_element(v, v + lo, v + n);
  const S a = v[lo];
  if (frac == 0.0 || lo + 1 >= n) return a;
  // The next order statistic is the minimum of the upper part after nth_element.
  const S b = *std::min_element(v + lo + 1, v + n);
  return static_cast<S>(a + frac * (b - a));
}

/// The normaliser's state and update. `Count` is the number of returns per
/// update (H·N), fixed at compile time so the scratch copy never allocates.
template <class S, int Count>
class ReturnNormalizer {
 public:
  struct Config {
    double decay = 0.99;
    double max = 1.0;  ///< S >= 1/max
    double perclo = 5.0;
    double perchi = 95.0;
  };

  explicit ReturnNormalizer(Config c = {}) : cfg_(c) {}

  /// Updates lo/hi from the returns ret[0..Count) and returns the new scale S.
  S update(const S* ret) {
    std::copy(ret, ret + Count, scratch_.begin());
    const S plo = percentile_inplace(scratch_.data(), Count, cfg_.perclo);
    const S phi = percentile_inplace(scratch_.data(), Count, cfg_.perchi);
    lo_ = static_cast<S>(cfg_.decay * lo_ + (1 - cfg_.decay) * plo);
    hi_ = static_cast<S>(cfg_.decay * hi_ + (1 - cfg_.decay) * phi);
    return scale();
  }
  S scale() const { return std::max(static_cast<S>(1.0 / cfg_.max), hi_ - lo_); }
  S lo() const { return lo_; }
  S hi() const { return hi_; }
  /// For checkpoints.
  void set_state(S lo, S hi) {
    lo_ = lo;
    hi_ = hi;
  }

 private:
  Config cfg_;
  S lo_ = 0, hi_ = 0;
  std::array<S, Count> scratch_{};
};

}  // namespace pig::agent
