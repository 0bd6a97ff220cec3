// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// TwoHot: the symlog two-hot discretised distribution of DreamerV3 (SD
/// `symlog_disc`, `jaxutils.DiscDist`; algo.md §2). Reward, cost and both
/// critics predict with it.
///
/// Bins are `linspace(-Limit, Limit, Bins)` in symlog space. A scalar target x
/// becomes y = symlog(x) and a two-hot vector that puts weight on the two bins
/// around y, linearly interpolated, so sum_i t_i b_i = y inside the range.
///
///     loss(l, x)  = -sum_i t_i(x) log_softmax(l)_i     dloss/dl = softmax(l) - t
///     mean(l)     = symexp(sum_i softmax(l)_i b_i)
///     dmean/dl_j  = exp(|m|) softmax_j (b_j - m),  m = sum_i softmax_i b_i
///
/// The mean gradient is what the actor needs when it backpropagates through
/// reward, cost and critic means (gradients.md §2).
///
/// logits: (Bins x B), one distribution per column; targets, losses, means:
/// (1 x B). Backward functions accumulate (+=). Nothing allocates.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <type_traits>

#include "pig/core/math.hpp"
#include "pig/core/tensor.hpp"
#include "pig/dist/softmax.hpp"

namespace pig {

/// Symlog two-hot distribution over `Bins` bins spanning [-Limit, Limit].
template <class S, int Bins = 255, int Limit = 20>
struct TwoHot {
  static_assert(Bins >= 2, "TwoHot needs at least two bins.");
  static_assert(Limit > 0, "TwoHot bins span [-Limit, Limit], so Limit must be positive.");
  using Scalar = S;
  static constexpr int bins_count = Bins;
  using Vec = Eigen::Matrix<S, Bins, 1>;

  /// The two bins a target falls between and their weights (w_below + w_above = 1).
  struct Encoding {
    int below = 0;
    int above = 0;
    S w_below = 1;
    S w_above = 0;
  };

  /// Bin centres b_0 < ... < b_{Bins-1}. Built exactly antisymmetric
  /// (b_i = -b_{Bins-1-i}, middle bin exactly 0 for odd Bins) so that a
  /// symmetric distribution has expectation exactly 0 (algo.md §11: zero-init
  /// heads predict exactly 0).
  static const Vec& bins() {
    static const Vec table = make_bins();
    return table;
  }

  /// Two-hot encoding of symlog(x) by the DreamerV3 rule (algo.md §2):
  /// below = #(bins <= y) - 1, above = Bins - #(bins > y), clipped to the range;
  /// equal indices (outside the range) give weight 1 on that bin, otherwise
  /// w_below = |b_above - y| / (|b_below - y| + |b_above - y|).
  /// A NaN x gives NaN weights (bins 0 and 0), so the NaN reaches the loss.
  static Encoding encode_one(S x) {
    const Vec& b = bins();
    const S y = symlog(x);
    Encoding e;
    if (std::isnan(y)) {
      // Propagate NaN into the loss (and so into the gradients, where the
      // optimizer rejects the step) rather than silently encoding an edge bin.
      e.w_below = e.w_above = y;
      return e;
    }
    // #(bins <= y) is the upper bound of y in the sorted bins.
    const int ub = static_cast<int>(std::upper_bound(b.data(), b.data() + Bins, y) - b.data());
    e.below = std::clamp(ub - 1, 0, Bins - 1);
    e.above = std::clamp(ub, 0, Bins - 1);
    if (e.below == e.above) {
      e.w_below = S(1);
      e.w_above = S(0);
      return e;
    }
    const S d_below = std::abs(b(e.below) - y);
    const S d_above = std::abs(b(e.above) - y);
    e.w_below = d_above / (d_below + d_above);
    e.w_above = d_below / (d_below + d_above);
    return e;
  }

  /// Writes the dense two-hot targets t (Bins x B) of the values x (1 x B).
  template <class X, class T>
  static void encode(const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<T>& t) {
    check_row<X>();
    check_logits<T>();
    static_assert(int(X::ColsAtCompileTime) == int(T::ColsAtCompileTime), "Targets and two-hot matrix need the same batch.");
    out(t).setZero();
    for (int c = 0; c < x.cols(); ++c) {
      const Encoding e = encode_one(x(0, c));
      out(t)(e.below, c) += e.w_below;
      out(t)(e.above, c) += e.w_above;
    }
  }

  /// Negative log-likelihood of the values x (1 x B, raw, not symlog'd):
  /// loss_c = -sum_i t_i log_softmax(l)_i, with the two-hot t built on the fly.
  template <class L, class X, class O>
  static void loss(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<X>& x,
                   const Eigen::MatrixBase<O>& loss_out) {
    check_logits<L>();
    check_row<X>();
    check_row<O>();
    check_batch<L, X>();
    check_batch<L, O>();
    Vec l, logp;
    for (int c = 0; c < logits.cols(); ++c) {
      l = logits.col(c);
      detail::log_softmax(l, logp);
      const Encoding e = encode_one(x(0, c));
      out(loss_out)(0, c) = -(e.w_below * logp(e.below) + e.w_above * logp(e.above));
    }
  }

  /// dl += dloss_c * (softmax(l) - t(x_c)) per column.
  template <class L, class X, class D, class DL>
  static void loss_backward(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<X>& x,
                            const Eigen::MatrixBase<D>& dloss, const Eigen::MatrixBase<DL>& dlogits) {
    check_logits<L>();
    check_row<X>();
    check_row<D>();
    check_logits<DL>();
    check_batch<L, X>();
    check_batch<L, D>();
    Vec l, s;
    for (int c = 0; c < logits.cols(); ++c) {
      l = logits.col(c);
      detail::softmax(l, s);
      const Encoding e = encode_one(x(0, c));
      s(e.below) -= e.w_below;
      s(e.above) -= e.w_above;
      out(dlogits).col(c) += dloss(0, c) * s;
    }
  }

  /// Prediction symexp(E[b]) per column (algo.md §2). mean: (1 x B).
  template <class L, class O>
  static void mean(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<O>& mean_out) {
    check_logits<L>();
    check_row<O>();
    check_batch<L, O>();
    Vec l, s;
    for (int c = 0; c < logits.cols(); ++c) {
      l = logits.col(c);
      detail::softmax(l, s);
      out(mean_out)(0, c) = symexp(expectation(s));
    }
  }

  /// dl_j += dmean_c * exp(|m|) * s_j (b_j - m): symexp' = exp(|m|), and the
  /// softmax Jacobian applied to the bin values.
  template <class L, class D, class DL>
  static void mean_backward(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<D>& dmean,
                            const Eigen::MatrixBase<DL>& dlogits) {
    check_logits<L>();
    check_row<D>();
    check_logits<DL>();
    check_batch<L, D>();
    const Vec& b = bins();
    Vec l, s;
    for (int c = 0; c < logits.cols(); ++c) {
      l = logits.col(c);
      detail::softmax(l, s);
      const S m = expectation(s);
      const S scale = dmean(0, c) * std::exp(std::abs(m));
      out(dlogits).col(c) += scale * (s.array() * (b.array() - m)).matrix();
    }
  }

 private:
  template <class X>
  static constexpr void check_logits() {
    static_assert(X::RowsAtCompileTime == Bins, "Two-hot logits and targets have one row per bin.");
    static_assert(X::ColsAtCompileTime != Eigen::Dynamic, "The batch size must be a compile-time constant.");
    static_assert(std::is_same_v<typename X::Scalar, S>, "Argument scalar type must match the distribution's Scalar.");
  }
  template <class L, class X>
  static constexpr void check_batch() {
    static_assert(int(L::ColsAtCompileTime) == int(X::ColsAtCompileTime),
                  "Per-column values need one entry per column of the logits.");
  }
  template <class X>
  static constexpr void check_row() {
    static_assert(X::RowsAtCompileTime == 1 && X::ColsAtCompileTime != Eigen::Dynamic,
                  "Per-column values (targets, losses, means) are a (1 x B) row with compile-time B.");
    static_assert(std::is_same_v<typename X::Scalar, S>, "Argument scalar type must match the distribution's Scalar.");
  }

  static Vec make_bins() {
    Vec b;
    for (int i = 0; i < Bins; ++i) {
      const int j = std::min(i, Bins - 1 - i);
      // Lower half from linspace, upper half mirrored, so b_i = -b_{Bins-1-i} exactly.
      const double v = -double(Limit) + 2.0 * double(Limit) * double(j) / double(Bins - 1);
      b(i) = static_cast<S>(i == j ? v : -v);
    }
    if (Bins % 2 == 1) b(Bins / 2) = S(0);
    return b;
  }

  /// sum_i s_i b_i summed in mirrored pairs b_hi (s_hi - s_lo): exactly 0 when
  /// s is symmetric, and no cancellation between large opposite terms.
  static S expectation(const Vec& s) {
    const Vec& b = bins();
    S acc = 0;
    for (int i = 0; i < Bins / 2; ++i) acc += b(Bins - 1 - i) * (s(Bins - 1 - i) - s(i));
    return acc;
  }
};

}  // namespace pig
