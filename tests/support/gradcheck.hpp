// SPDX-License-Identifier: MIT
#pragma once
// Central-difference gradient checks (tests only).
//
// check_gradient perturbs entries x[i] by +-eps, evaluates the scalar loss, and
// compares (L(x+eps) - L(x-eps)) / 2eps with the analytic gradient g[i]. The
// error measure is |a - n| / max(atol_floor, |a| + |n|), so entries whose true
// gradient is ~0 are judged absolutely. Use double: float's 1e-7 resolution
// cannot resolve central differences to useful precision.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "pig/core/rng.hpp"

namespace pig::test {

struct GradCheckResult {
  double max_rel_error = 0;   ///< worst relative error over checked entries
  std::size_t worst_index = 0;
  double worst_analytic = 0;
  double worst_numeric = 0;
  std::size_t checked = 0;
  std::size_t nonzero = 0;    ///< entries with |analytic| > 1e-12 (a dead gradient is a bug too)
};

/// x: n parameters (modified and restored); g: analytic dL/dx; loss(): evaluates L
/// at the current x. When max_checks < n, a seeded random subset is checked.
template <class S, class LossFn>
GradCheckResult check_gradient(S* x, const S* g, std::size_t n, LossFn&& loss, double eps = 1e-6,
                               std::size_t max_checks = 400, std::uint64_t seed = 1, double floor = 1e-8) {
  GradCheckResult r;
  std::vector<std::size_t> idx(n);
  for (std::size_t i = 0; i < n; ++i) idx[i] = i;
  if (max_checks < n) {
    pig::Rng rng(seed);
    for (std::size_t i = 0; i < max_checks; ++i) std::swap(idx[i], idx[i + rng.below(n - i)]);
    idx.resize(max_checks);
  }
  for (std::size_t i : idx) {
    const S keep = x[i];
    x[i] = keep + static_cast<S>(eps);
    const double lp = static_cast<double>(loss());
    x[i] = keep - static_cast<S>(eps);
    const double lm = static_cast<double>(loss());
    x[i] = keep;
    const double num = (lp - lm) / (2 * eps);
    const double ana = static_cast<double>(g[i]);
    const double err = std::abs(ana - num) / std::max(floor, std::abs(ana) + std::abs(num));
    ++r.checked;
    if (std::abs(ana) > 1e-12) ++r.nonzero;
    if (err > r.max_rel_error || r.checked == 1) {
      r.max_rel_error = std::max(err, r.max_rel_error);
      if (err >= r.max_rel_error) {
        r.worst_index = i;
        r.worst_analytic = ana;
        r.worst_numeric = num;
      }
    }
  }
  return r;
}

}  // namespace pig::test
