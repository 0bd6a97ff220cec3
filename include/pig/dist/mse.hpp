// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Sum-of-squares losses of the decoders (algo.md §2):
///
///     Mse:        loss_c = sum_r (yhat_rc - x_rc)^2            (SD `MSEDist(..., 'sum')`, images, `mse` vectors)
///     SymlogMse:  loss_c = sum_r (yhat_rc - symlog(x_rc))^2    (DreamerV3 `symlog_mse`, prediction symexp(yhat))
///
/// pred and target: (N x B); losses: (1 x B), one per column. Both gradients are
/// 2 (yhat - target'), scaled per column by dloss and accumulated (+=) into
/// dpred. Targets are constants (replay data). Nothing allocates.

#include <Eigen/Core>
#include <type_traits>

#include "pig/core/math.hpp"
#include "pig/core/tensor.hpp"

namespace pig {

namespace detail {
template <class P, class T, class O>
constexpr void check_mse() {
  static_assert(int(P::RowsAtCompileTime) == int(T::RowsAtCompileTime) && int(P::ColsAtCompileTime) == int(T::ColsAtCompileTime),
                "Prediction and target need the same shape.");
  static_assert(P::RowsAtCompileTime != Eigen::Dynamic && P::ColsAtCompileTime != Eigen::Dynamic,
                "MSE inputs need compile-time sizes.");
  static_assert(O::RowsAtCompileTime == 1 && int(O::ColsAtCompileTime) == int(P::ColsAtCompileTime),
                "Per-column losses (and their gradients) are a (1 x B) row.");
  static_assert(std::is_same_v<typename P::Scalar, typename T::Scalar>, "Prediction and target need the same scalar.");
}
}  // namespace detail

/// Plain sum-of-squares loss.
struct Mse {
  /// loss_c = sum_r (pred_rc - target_rc)^2.
  template <class P, class T, class O>
  static void loss(const Eigen::MatrixBase<P>& pred, const Eigen::MatrixBase<T>& target,
                   const Eigen::MatrixBase<O>& loss_out) {
    detail::check_mse<P, T, O>();
    // Column by column, so no (N x B) temporary of the difference is ever formed.
    for (int c = 0; c < pred.cols(); ++c) out(loss_out)(0, c) = (pred.col(c) - target.col(c)).squaredNorm();
  }

  /// dpred_rc += dloss_c * 2 (pred_rc - target_rc).
  template <class P, class T, class D, class DP>
  static void backward(const Eigen::MatrixBase<P>& pred, const Eigen::MatrixBase<T>& target,
                       const Eigen::MatrixBase<D>& dloss, const Eigen::MatrixBase<DP>& dpred) {
    detail::check_mse<P, T, D>();
    detail::check_mse<P, DP, D>();
    using S = typename P::Scalar;
    for (int c = 0; c < pred.cols(); ++c)
      out(dpred).col(c) += (S(2) * dloss(0, c)) * (pred.col(c) - target.col(c));
  }
};

/// Sum of squares against symlog'd targets; the prediction in target units is symexp(pred).
struct SymlogMse {
  /// loss_c = sum_r (pred_rc - symlog(target_rc))^2.
  template <class P, class T, class O>
  static void loss(const Eigen::MatrixBase<P>& pred, const Eigen::MatrixBase<T>& target,
                   const Eigen::MatrixBase<O>& loss_out) {
    detail::check_mse<P, T, O>();
    using S = typename P::Scalar;
    for (int c = 0; c < pred.cols(); ++c) {
      S acc = 0;
      for (int r = 0; r < pred.rows(); ++r) {
        const S d = pred(r, c) - symlog(target(r, c));
        acc += d * d;
      }
      out(loss_out)(0, c) = acc;
    }
  }

  /// dpred_rc += dloss_c * 2 (pred_rc - symlog(target_rc)).
  template <class P, class T, class D, class DP>
  static void backward(const Eigen::MatrixBase<P>& pred, const Eigen::MatrixBase<T>& target,
                       const Eigen::MatrixBase<D>& dloss, const Eigen::MatrixBase<DP>& dpred) {
    detail::check_mse<P, T, D>();
    detail::check_mse<P, DP, D>();
    using S = typename P::Scalar;
    for (int c = 0; c < pred.cols(); ++c)
      for (int r = 0; r < pred.rows(); ++r)
        out(dpred)(r, c) += S(2) * dloss(0, c) * (pred(r, c) - symlog(target(r, c)));
  }

  /// Prediction in target units: symexp(pred), elementwise.
  template <class P, class Y>
  static void mean(const Eigen::MatrixBase<P>& pred, const Eigen::MatrixBase<Y>& y) {
    static_assert(int(P::RowsAtCompileTime) == int(Y::RowsAtCompileTime) && int(P::ColsAtCompileTime) == int(Y::ColsAtCompileTime),
                  "The prediction has the shape of the decoder output.");
    for (int c = 0; c < pred.cols(); ++c)
      for (int r = 0; r < pred.rows(); ++r) out(y)(r, c) = symexp(pred(r, c));
  }
};

}  // namespace pig
