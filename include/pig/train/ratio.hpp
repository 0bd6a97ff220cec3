// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Ratio: how many updates to run after each policy step for a target train
/// ratio (algo.md §5, DreamerV3 `embodied/core/when.py: Ratio`).
///
/// Updates per policy step = train_ratio / (B·T): with the paper's 512 and
/// 64·16 that is one update every second policy step. The first call returns
/// 1 (so training starts as soon as prefill ends); afterwards
/// n = floor((step − prev) · ratio) and prev advances by n / ratio, so the
/// fractional remainder carries over and the long-run rate is exact.

#include <cmath>
#include <cstdint>

#include "pig/core/error.hpp"

namespace pig::train {

class Ratio {
 public:
  /// updates_per_step = train_ratio / (B·T); 0 disables training.
  explicit Ratio(double updates_per_step) : ratio_(updates_per_step) {
    PIG_CHECK(updates_per_step >= 0 && std::isfinite(updates_per_step),
              "Ratio: updates per step must be finite and >= 0, got ", updates_per_step);
  }
  /// Number of updates owed at policy step `step` (non-decreasing).
  int operator()(std::int64_t step) {
    if (ratio_ == 0) return 0;
    if (prev_ < 0) {
      prev_ = static_cast<double>(step);
      return 1;
    }
    const int n = static_cast<int>(std::floor((static_cast<double>(step) - prev_) * ratio_));
    prev_ += n / ratio_;
    return n;
  }
  double prev() const { return prev_; }
  /// For checkpoints: resume continues the same schedule.
  void set_prev(double p) { prev_ = p; }

 private:
  double ratio_;
  double prev_ = -1;
};

}  // namespace pig::train
