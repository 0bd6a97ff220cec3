// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// λ-returns over an imagined trajectory, and their backward pass.
///
/// algo.md §3 (SafeDreamer `VFunction.score`; the paper's Eq. (6) with its typo
/// fixed: the bootstrap is R^λ at k+1, not at k):
///
///     R_H = V_H
///     R_k = r_k + d_k · ((1 − λ) · V_{k+1} + λ · R_{k+1}),   d_k = γ · cont_{k+1},
///
/// for k = H−1 … 0. The same recursion gives the cost return C^λ from the cost
/// head and the cost critic. Layout: one column per imagination start, so a
/// batch of N starts is an (H x N) matrix for r, d and R and (H+1 x N) for V.
///
/// The continuation flags are the mode of the continue head, so d carries no
/// gradient; R is linear in r and V, and backward propagates dL/dR into dL/dr
/// and dL/dV (the actor backpropagates through both, gradients.md §2).

#include <Eigen/Core>

#include "pig/core/tensor.hpp"

namespace pig::agent {

/// R (H x N) from r (H x N), v (H+1 x N), disc (H x N; d_k = γ·cont_{k+1}).
template <class DR, class DV, class DD, class DOut>
void lambda_return(const Eigen::MatrixBase<DR>& r, const Eigen::MatrixBase<DV>& v, const Eigen::MatrixBase<DD>& disc,
                   typename DR::Scalar lambda, const Eigen::MatrixBase<DOut>& ret_) {
  constexpr int H = DR::RowsAtCompileTime;
  static_assert(DV::RowsAtCompileTime == H + 1, "lambda_return: values need H+1 rows (one per state s_0..s_H).");
  static_assert(DD::RowsAtCompileTime == H && DOut::RowsAtCompileTime == H,
                "lambda_return: rewards, discounts and returns need H rows.");
  auto& ret = out(ret_);
  using S = typename DR::Scalar;
  for (Eigen::Index n = 0; n < r.cols(); ++n) {
    S next = v(H, n);  // R_H = V_H
    for (int k = H - 1; k >= 0; --k) {
      next = r(k, n) + disc(k, n) * ((S(1) - lambda) * v(k + 1, n) + lambda * next);
      ret(k, n) = next;
    }
  }
}

/// Accumulates dL/dr (H x N) and dL/dv (H+1 x N) from dL/dR (H x N).
///
///     ∂R_k/∂r_k = 1,  ∂R_k/∂V_{k+1} = d_k (1 − λ),  ∂R_k/∂R_{k+1} = d_k λ,  ∂R_{H−1}/∂V_H via R_H = V_H.
template <class DG, class DD, class DGR, class DGV>
void lambda_return_backward(const Eigen::MatrixBase<DG>& dret, const Eigen::MatrixBase<DD>& disc,
                            typename DG::Scalar lambda, const Eigen::MatrixBase<DGR>& dr_,
                            const Eigen::MatrixBase<DGV>& dv_) {
  constexpr int H = DG::RowsAtCompileTime;
  static_assert(DGV::RowsAtCompileTime == H + 1, "lambda_return_backward: dv needs H+1 rows.");
  auto& dr = out(dr_);
  auto& dv = out(dv_);
  using S = typename DG::Scalar;
  for (Eigen::Index n = 0; n < dret.cols(); ++n) {
    S carry = 0;  // total dL/dR_k including the paths through R_{k-1}, R_{k-2}, ...
    for (int k = 0; k < H; ++k) {
      carry = dret(k, n) + carry;
      dr(k, n) += carry;
      dv(k + 1, n) += carry * disc(k, n) * (S(1) - lambda);
      carry *= disc(k, n) * lambda;  // flows into R_{k+1}
    }
    dv(H, n) += carry;  // R_H = V_H
  }
}

/// Cumulative discount weights of algo.md §3: w_0 = 1, w_k = Π_{j=1..k} γ·cont_j
/// = Π_{j<k} d_j. SafeDreamer's `Π_{j≤k}(γ cont_j)/γ` with cont_0 = 1 − terminal(start)
/// gives the same values when the start is not terminal; a terminal start gets
/// weight cont_0 on every step. weight: (H+1 x N), cont0: (1 x N).
template <class DD, class DC0, class DW>
void discount_weights(const Eigen::MatrixBase<DD>& disc, const Eigen::MatrixBase<DC0>& cont0,
                      const Eigen::MatrixBase<DW>& w_) {
  constexpr int H = DD::RowsAtCompileTime;
  static_assert(DW::RowsAtCompileTime == H + 1, "discount_weights: weights need H+1 rows.");
  auto& w = out(w_);
  for (Eigen::Index n = 0; n < disc.cols(); ++n) {
    w(0, n) = cont0(0, n);
    for (int k = 0; k < H; ++k) w(k + 1, n) = w(k, n) * disc(k, n);
  }
}

}  // namespace pig::agent
