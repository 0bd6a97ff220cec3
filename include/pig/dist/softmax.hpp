// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Numerically stable softmax helpers on fixed-size column vectors, shared by
/// the categorical and two-hot distributions. Everything here works on one
/// (N x 1) column at a time so that temporaries stay fixed-size (no heap).

#include <Eigen/Core>
#include <cmath>

namespace pig::detail {

/// p = softmax(l). The max is subtracted first so exp never overflows; the
/// result sums to 1 up to rounding.
template <class S, int N>
void softmax(const Eigen::Matrix<S, N, 1>& l, Eigen::Matrix<S, N, 1>& p) {
  const S m = l.maxCoeff();
  p = (l.array() - m).exp().matrix();
  p /= p.sum();
}

/// logp = log_softmax(l) = l - max - log(sum exp(l - max)), without forming
/// exp(l) (keeps tiny probabilities accurate in the log domain).
template <class S, int N>
void log_softmax(const Eigen::Matrix<S, N, 1>& l, Eigen::Matrix<S, N, 1>& logp) {
  const S m = l.maxCoeff();
  const S lse = std::log((l.array() - m).exp().sum());
  logp = (l.array() - (m + lse)).matrix();
}

/// Vector-Jacobian product of softmax: given s = softmax(l) and g = dL/ds,
/// returns dL/dl_j = s_j (g_j - s.g)   (J_softmax = diag(s) - s s^T, symmetric).
template <class S, int N>
void softmax_vjp(const Eigen::Matrix<S, N, 1>& s, const Eigen::Matrix<S, N, 1>& g, Eigen::Matrix<S, N, 1>& dl) {
  const S sg = s.dot(g);
  dl = (s.array() * (g.array() - sg)).matrix();
}

}  // namespace pig::detail
