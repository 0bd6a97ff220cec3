// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Bernoulli on logits: the continue head (SD `binary`, algo.md §2-3).
///
/// logits l: (N x B), N independent Bernoullis per column (the continue head
/// has N = 1). Losses are summed over the N rows (Independent), one per column:
///
///     -log p(t | l) = softplus(l) - t l          (t in [0, 1])
///     d/dl          = sigmoid(l) - t
///
/// softplus form avoids log(sigmoid) underflow for large |l|. Backward
/// functions accumulate (+=). Nothing allocates.

#include <Eigen/Core>
#include <type_traits>

#include "pig/core/math.hpp"
#include "pig/core/tensor.hpp"

namespace pig {

/// Independent Bernoullis parameterised by logits.
template <class S>
struct Bernoulli {
  using Scalar = S;

  /// loss_c = sum_r softplus(l_rc) - t_rc l_rc. logits, target: (N x B); loss: (1 x B).
  template <class L, class T, class O>
  static void loss(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<T>& target,
                   const Eigen::MatrixBase<O>& loss_out) {
    check<L, T, O>();
    for (int c = 0; c < logits.cols(); ++c) {
      S acc = 0;
      for (int r = 0; r < logits.rows(); ++r) acc += softplus(logits(r, c)) - target(r, c) * logits(r, c);
      out(loss_out)(0, c) = acc;
    }
  }

  /// log p(t | l) = -loss, per column.
  template <class L, class T, class O>
  static void log_prob(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<T>& target,
                       const Eigen::MatrixBase<O>& lp) {
    loss(logits, target, lp);
    out(lp) = -lp;
  }

  /// dl_rc += dloss_c * (sigmoid(l_rc) - t_rc).
  template <class L, class T, class D, class DL>
  static void loss_backward(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<T>& target,
                            const Eigen::MatrixBase<D>& dloss, const Eigen::MatrixBase<DL>& dlogits) {
    check<L, T, D>();
    static_assert(int(DL::RowsAtCompileTime) == int(L::RowsAtCompileTime) && int(DL::ColsAtCompileTime) == int(L::ColsAtCompileTime),
                  "The logit gradient has the shape of the logits.");
    for (int c = 0; c < logits.cols(); ++c)
      for (int r = 0; r < logits.rows(); ++r)
        out(dlogits)(r, c) += dloss(0, c) * (sigmoid(logits(r, c)) - target(r, c));
  }

  /// Mode: 1 where p > 0.5 (l > 0), else 0. Imagination uses it for cont_k (algo.md §3).
  template <class L, class M>
  static void mode(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<M>& m) {
    same_shape<L, M>();
    for (int c = 0; c < logits.cols(); ++c)
      for (int r = 0; r < logits.rows(); ++r) out(m)(r, c) = logits(r, c) > S(0) ? S(1) : S(0);
  }

  /// Mean p = sigmoid(l).
  template <class L, class M>
  static void mean(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<M>& m) {
    same_shape<L, M>();
    for (int c = 0; c < logits.cols(); ++c)
      for (int r = 0; r < logits.rows(); ++r) out(m)(r, c) = sigmoid(logits(r, c));
  }

 private:
  template <class L, class M>
  static constexpr void same_shape() {
    static_assert(int(L::RowsAtCompileTime) == int(M::RowsAtCompileTime) && int(L::ColsAtCompileTime) == int(M::ColsAtCompileTime),
                  "Bernoulli outputs have the shape of the logits.");
    static_assert(L::RowsAtCompileTime != Eigen::Dynamic && L::ColsAtCompileTime != Eigen::Dynamic,
                  "Bernoulli logits need compile-time sizes.");
    static_assert(std::is_same_v<typename L::Scalar, S>, "Argument scalar type must match the distribution's Scalar.");
  }
  template <class L, class T, class O>
  static constexpr void check() {
    same_shape<L, T>();
    static_assert(O::RowsAtCompileTime == 1 && int(O::ColsAtCompileTime) == int(L::ColsAtCompileTime),
                  "Per-column losses are a (1 x B) row.");
  }
};

}  // namespace pig
