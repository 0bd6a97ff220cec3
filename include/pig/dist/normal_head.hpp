// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// NormalHead: the continuous actor's output distribution (SD `Dist normal`,
/// algo.md §3), an Independent Normal over A action dimensions.
///
/// Input x (2A x B) is the raw output of the actor's last Linear: rows [0, A)
/// feed the mean, rows [A, 2A) the standard deviation:
///
///     mean = tanh(x_m)
///     std  = (max_std - min_std) * sigmoid(x_s + 2) + min_std     (min 0.1, max 1.0)
///     a    = mean + std * eps,  eps ~ N(0, 1)                       (reparameterised)
///
/// Samples are not squashed: the env wrapper clips to [-1, 1] and the RSSM
/// rescales |a| > 1 (algo.md §3). The actor gradient is dynamics backprop
/// through a (sample_backward), plus the entropy bonus through std
/// (entropy_backward); log_prob serves REINFORCE-style uses and diagnostics.
///
/// forward() fills a Cache holding exactly what the backward functions read.
/// Backward functions accumulate (+=) into dx. Nothing allocates.

#include <Eigen/Core>
#include <cmath>
#include <type_traits>

#include "pig/core/math.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"

namespace pig {

/// Normal actor head over A action dimensions, batch B.
template <class S, int A, int B>
struct NormalHead {
  static_assert(A > 0 && B > 0, "NormalHead needs positive action and batch sizes.");
  using Scalar = S;
  static constexpr int action = A;
  static constexpr int batch = B;
  static constexpr int in_size = 2 * A;
  static constexpr double min_std = 0.1;  ///< SD `actor.minstd`
  static constexpr double max_std = 1.0;  ///< SD `actor.maxstd`
  /// 0.5 * log(2 pi)
  static constexpr double half_log_2pi = 0.91893853320467274178;

  /// An (A x B) tensor of per-dimension values.
  using Act = Tensor<S, A, B>;

  /// What backward reads, written by forward(). Bind with Bound<Cache>.
  struct Cache {
    using Scalar = S;
    Tensor<S, A, B> mean;  // (A, B) tanh(x_m)
    Tensor<S, A, B> stddev;  // (A, B)
    Tensor<S, A, B> sig;   // (A, B) sigmoid(x_s + 2), kept for its derivative
    Tensor<S, A, B> eps;   // (A, B) the standard-normal noise of the sample
    template <class F>
    void each(F&& f) {
      f("mean", mean);
      f("stddev", stddev);
      f("sig", sig);
      f("eps", eps);
    }
  };

  /// Computes mean and std of x into the cache without sampling (eps set to 0).
  template <class X>
  static void params(const Eigen::MatrixBase<X>& x, Cache& cache) {
    check_in<X>();
    typename Act::Map mean = cache.mean.map();
    typename Act::Map sd = cache.stddev.map();
    typename Act::Map sig = cache.sig.map();
    for (int c = 0; c < B; ++c)
      for (int d = 0; d < A; ++d) {
        mean(d, c) = std::tanh(x(d, c));
        sig(d, c) = sigmoid(x(A + d, c) + S(2));
        sd(d, c) = S(max_std - min_std) * sig(d, c) + S(min_std);
      }
    cache.eps.map().setZero();
  }

  /// Reparameterised sample a = mean + std * eps with eps drawn from rng, column
  /// by column (same seed -> same actions). a: (A x B).
  template <class X, class Y>
  static void forward(const Eigen::MatrixBase<X>& x, Rng& rng, Cache& cache, const Eigen::MatrixBase<Y>& a) {
    check_out<Y>();
    params(x, cache);
    typename Act::Map eps = cache.eps.map();
    for (int c = 0; c < B; ++c)
      for (int d = 0; d < A; ++d) eps(d, c) = static_cast<S>(rng.normal());
    out(a) = (cache.mean.map().array() + cache.stddev.map().array() * eps.array()).matrix();
  }

  /// Mode (= mean) of the distribution, for deterministic evaluation. a: (A x B).
  template <class X, class Y>
  static void mode(const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& a) {
    check_in<X>();
    check_out<Y>();
    for (int c = 0; c < B; ++c)
      for (int d = 0; d < A; ++d) out(a)(d, c) = std::tanh(x(d, c));
  }

  /// dx += d a / d x ^T da: da/dmean = 1, da/dstd = eps.
  template <class DA, class DX>
  static void sample_backward(const Cache& cache, const Eigen::MatrixBase<DA>& da, const Eigen::MatrixBase<DX>& dx) {
    check_out<DA>();
    check_in<DX>();
    typename Act::ConstMap eps = cache.eps.map();
    for (int c = 0; c < B; ++c)
      for (int d = 0; d < A; ++d) chain(cache, d, c, da(d, c), da(d, c) * eps(d, c), dx);
  }

  /// log N(a; mean, std) summed over the A dims: sum -(a-mean)^2/(2 std^2) - log std - 0.5 log 2pi.
  /// a: (A x B) held constant; lp: (1 x B).
  template <class Y, class LP>
  static void log_prob(const Cache& cache, const Eigen::MatrixBase<Y>& a, const Eigen::MatrixBase<LP>& lp) {
    check_out<Y>();
    check_row<LP>();
    typename Act::ConstMap mean = cache.mean.map();
    typename Act::ConstMap sd = cache.stddev.map();
    for (int c = 0; c < B; ++c) {
      S acc = 0;
      for (int d = 0; d < A; ++d) {
        const S z = (a(d, c) - mean(d, c)) / sd(d, c);
        acc += -S(0.5) * z * z - std::log(sd(d, c)) - S(half_log_2pi);
      }
      out(lp)(0, c) = acc;
    }
  }

  /// dlogp/dmean = (a-mean)/std^2, dlogp/dstd = (a-mean)^2/std^3 - 1/std, a constant.
  template <class Y, class D, class DX>
  static void log_prob_backward(const Cache& cache, const Eigen::MatrixBase<Y>& a, const Eigen::MatrixBase<D>& dlp,
                                const Eigen::MatrixBase<DX>& dx) {
    check_out<Y>();
    check_row<D>();
    check_in<DX>();
    typename Act::ConstMap mean = cache.mean.map();
    typename Act::ConstMap sd = cache.stddev.map();
    for (int c = 0; c < B; ++c)
      for (int d = 0; d < A; ++d) {
        const S s = sd(d, c);
        const S diff = a(d, c) - mean(d, c);
        const S gm = diff / (s * s);
        const S gs = diff * diff / (s * s * s) - S(1) / s;
        chain(cache, d, c, dlp(0, c) * gm, dlp(0, c) * gs, dx);
      }
  }

  /// Entropy sum_d 0.5 log(2 pi e std_d^2) = sum_d (0.5 + 0.5 log 2pi + log std_d) (algo.md §11). h: (1 x B).
  template <class H>
  static void entropy(const Cache& cache, const Eigen::MatrixBase<H>& h) {
    check_row<H>();
    typename Act::ConstMap sd = cache.stddev.map();
    for (int c = 0; c < B; ++c) {
      S acc = 0;
      for (int d = 0; d < A; ++d) acc += S(0.5 + half_log_2pi) + std::log(sd(d, c));
      out(h)(0, c) = acc;
    }
  }

  /// dH/dstd = 1/std; the mean gets no entropy gradient.
  template <class D, class DX>
  static void entropy_backward(const Cache& cache, const Eigen::MatrixBase<D>& dh, const Eigen::MatrixBase<DX>& dx) {
    check_row<D>();
    check_in<DX>();
    typename Act::ConstMap sd = cache.stddev.map();
    for (int c = 0; c < B; ++c)
      for (int d = 0; d < A; ++d) chain(cache, d, c, S(0), dh(0, c) / sd(d, c), dx);
  }

 private:
  /// Chains dL/dmean, dL/dstd of entry (d, c) into the raw input gradient:
  /// dmean/dx_m = 1 - mean^2, dstd/dx_s = (max - min) sig (1 - sig).
  template <class DX>
  static void chain(const Cache& cache, int d, int c, S gmean, S gstd, const Eigen::MatrixBase<DX>& dx) {
    const S m = cache.mean(d, c);
    const S sg = cache.sig(d, c);
    out(dx)(d, c) += gmean * (S(1) - m * m);
    out(dx)(A + d, c) += gstd * S(max_std - min_std) * sg * (S(1) - sg);
  }

  template <class X>
  static constexpr void check_in() {
    static_assert(X::RowsAtCompileTime == 2 * A && X::ColsAtCompileTime == B,
                  "NormalHead input (and its gradient) is (2A x B): mean rows, then std rows.");
    static_assert(std::is_same_v<typename X::Scalar, S>, "Argument scalar type must match the head's Scalar.");
  }
  template <class X>
  static constexpr void check_out() {
    static_assert(X::RowsAtCompileTime == A && X::ColsAtCompileTime == B, "Actions (and their gradient) are (A x B).");
    static_assert(std::is_same_v<typename X::Scalar, S>, "Argument scalar type must match the head's Scalar.");
  }
  template <class X>
  static constexpr void check_row() {
    static_assert(X::RowsAtCompileTime == 1 && X::ColsAtCompileTime == B, "Per-column values are a (1 x B) row.");
  }
};

}  // namespace pig
