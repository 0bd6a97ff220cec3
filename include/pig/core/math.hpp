// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Scalar helpers shared by layers and losses: symlog/symexp (DreamerV3), stable
/// sigmoid and softplus, finiteness checks.

#include <Eigen/Core>
#include <cmath>
#include <type_traits>

namespace pig {

/// symlog(x) = sign(x) ln(1 + |x|)   (algo.md §2; compresses large magnitudes)
template <class S>
S symlog(S x) {
  return std::copysign(std::log1p(std::abs(x)), x);
}
/// symexp(x) = sign(x) (e^|x| - 1), the inverse of symlog.
template <class S>
S symexp(S x) {
  return std::copysign(std::expm1(std::abs(x)), x);
}
/// d symlog / dx = 1 / (1 + |x|)
template <class S>
S symlog_grad(S x) {
  return S(1) / (S(1) + std::abs(x));
}

template <class S>
S sigmoid(S x) {
  // Two branches so exp never overflows.
  if (x >= 0) {
    const S z = std::exp(-x);
    return S(1) / (S(1) + z);
  }
  const S z = std::exp(x);
  return z / (S(1) + z);
}

/// softplus(x) = ln(1 + e^x), overflow-free.
template <class S>
S softplus(S x) {
  return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x));
}

/// True when every coefficient is finite (no NaN, no Inf).
///
/// Why not Eigen's allFinite()? It compiles to a scalar compare-and-branch per
/// coefficient (it may stop at the first bad one), which over a 64x64x3 frame
/// was a visible part of a batch-1 control step (docs/perf-log.md, "kernels
/// packed once"). x * 0 is 0 for every
/// finite x and NaN for NaN and +-Inf, and a sum of zeros never overflows, so
/// the sum below is NaN exactly when some coefficient is not finite (and 0 for
/// no coefficient at all); it is a plain reduction, which Eigen vectorises.
/// (IEEE semantics: the library is never built with -ffast-math, under which
/// this test, like any NaN test, would be folded away.)
template <class Derived>
bool all_finite(const Eigen::DenseBase<Derived>& m) {
  using S = typename Derived::Scalar;
  if constexpr (std::is_floating_point_v<S>) {
    const S probe = (m.derived().array() * S(0)).sum();
    return probe == S(0);
  } else {
    return m.allFinite();
  }
}

}  // namespace pig
