// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// OneHotCategorical: the RSSM's stochastic state, G independent categoricals of
/// K classes each, with 1% unimix and straight-through sampling (algo.md §1,
/// gradients.md §1).
///
/// Every function takes the *raw* logits l (G*K x B), the output of the stats
/// Linear, with group g in rows [g*K, (g+1)*K) and one sample per column. The
/// distribution itself is always the mixed one,
///
///     p = 0.99 * softmax(l) + 0.01 / K          (per group; algo.md §1 "unimix")
///
/// and all gradients land in l, so a world model chains them straight into the
/// stats Linear. DreamerV3 stores log p as "the logits"; log_probs() gives that
/// tensor when it is wanted (logging, checkpoints of states), but nothing here
/// needs it as input. KL, entropy and log-prob are summed over the G groups
/// (Independent over groups), giving one value per column.
///
/// Conventions: outputs are written through pig::out(); every *_backward
/// accumulates (+=) into its gradient arguments, callers zero them once per step.
/// Nothing allocates: temporaries are (K x 1) fixed-size vectors.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <type_traits>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/dist/softmax.hpp"

namespace pig {

/// Scales and free bits of one balanced KL term pair (algo.md §1; reused for the
/// PIGDreamer align loss, algo.md §7 A2/A3).
///
///     loss = dyn_scale * max(free, KL[sg(post) || prior])
///          + rep_scale * max(free, KL[post || sg(prior)])
///
/// Both KLs have the same value (sg changes only gradients); free bits are
/// compared with the KL summed over groups, per column.
template <class S>
struct BalancedKlConfig {
  S dyn_scale = S(0.5);  ///< weight of the term that trains the prior (SD loss_scales.dyn)
  S rep_scale = S(0.1);  ///< weight of the term that trains the posterior (SD loss_scales.rep)
  S free = S(1.0);       ///< free nats per column (SD dyn_loss.free / rep_loss.free)
};

/// G groups of K-way one-hot categoricals with 1% unimix (algo.md §1).
template <class S, int G, int K>
struct OneHotCategorical {
  static_assert(G > 0 && K > 1, "OneHotCategorical needs at least one group of at least two classes.");
  using Scalar = S;
  static constexpr int groups = G;
  static constexpr int classes = K;
  /// Rows of the logits / sample matrices.
  static constexpr int size = G * K;
  /// Weight of the uniform component (DreamerV3 `unimix: 0.01`).
  static constexpr double unimix = 0.01;

  using Vec = Eigen::Matrix<S, K, 1>;

  /// p = 0.99 softmax(l) + 0.01/K per group. logits, p: (G*K x B).
  template <class L, class P>
  static void probs(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<P>& p) {
    check_shape<L>();
    check_shape<P>();
    Vec s, m;
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        group(logits, g, b, s, m);
        out(p).template block<K, 1>(g * K, b) = m;
      }
  }

  /// log p, the "stored logits" of DreamerV3 (p >= 0.01/K, so never -inf).
  template <class L, class P>
  static void log_probs(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<P>& logp) {
    check_shape<L>();
    check_shape<P>();
    Vec s, m;
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        group(logits, g, b, s, m);
        out(logp).template block<K, 1>(g * K, b) = m.array().log().matrix();
      }
  }

  /// Draws one class per group from p and writes the one-hot sample z (G*K x B).
  /// This is the forward value of the straight-through sample
  /// z = sg(onehot) + p - sg(p) (jaxutils.OneHotDist.sample), written as the
  /// exact one-hot (p - sg(p) is 0 in value). Draws G*B categoricals from rng,
  /// column by column, group by group, so the same seed gives the same z.
  template <class L, class Z>
  static void sample(const Eigen::MatrixBase<L>& logits, Rng& rng, const Eigen::MatrixBase<Z>& z) {
    check_shape<L>();
    check_shape<Z>();
    Vec s, m;
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        group(logits, g, b, s, m);
        const int k = rng.categorical(m.data(), K);
        out(z).template block<K, 1>(g * K, b).setZero();
        out(z)(g * K + k, b) = S(1);
      }
  }

  /// Straight-through backward of sample(): dL/dl += J_p^T dL/dz, with
  /// J_p = d p / d l = 0.99 * J_softmax (gradients.md §1). dz, dlogits: (G*K x B).
  template <class L, class DZ, class DL>
  static void sample_backward(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<DZ>& dz,
                              const Eigen::MatrixBase<DL>& dlogits) {
    check_shape<L>();
    check_shape<DZ>();
    check_shape<DL>();
    Vec s, m, gz, dl;
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        group(logits, g, b, s, m);
        gz = dz.template block<K, 1>(g * K, b);
        detail::softmax_vjp(s, gz, dl);
        out(dlogits).template block<K, 1>(g * K, b) += S(1 - unimix) * dl;
      }
  }

  /// One-hot of the most likely class per group (unimix does not change the
  /// argmax). Used for the learned initial state z0 = mode(prior(h0)) (algo.md §1).
  /// Ties go to the lowest index.
  template <class L, class Z>
  static void mode(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<Z>& z) {
    check_shape<L>();
    check_shape<Z>();
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        int best = 0;
        for (int k = 1; k < K; ++k)
          if (logits(g * K + k, b) > logits(g * K + best, b)) best = k;
        out(z).template block<K, 1>(g * K, b).setZero();
        out(z)(g * K + best, b) = S(1);
      }
  }

  /// H = -sum_g sum_k p log p per column. h: (1 x B).
  template <class L, class H>
  static void entropy(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<H>& h) {
    check_shape<L>();
    check_row<H, L>();
    Vec s, m;
    for (int b = 0; b < logits.cols(); ++b) {
      S acc = 0;
      for (int g = 0; g < G; ++g) {
        group(logits, g, b, s, m);
        acc -= (m.array() * m.array().log()).sum();
      }
      out(h)(0, b) = acc;
    }
  }

  /// dH/dp_k = -(log p_k + 1); the +1 vanishes under the softmax Jacobian.
  template <class L, class DH, class DL>
  static void entropy_backward(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<DH>& dh,
                               const Eigen::MatrixBase<DL>& dlogits) {
    check_shape<L>();
    check_row<DH, L>();
    check_shape<DL>();
    Vec s, m, gp, dl;
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        group(logits, g, b, s, m);
        gp = -m.array().log().matrix();
        detail::softmax_vjp(s, gp, dl);
        out(dlogits).template block<K, 1>(g * K, b) += (S(1 - unimix) * dh(0, b)) * dl;
      }
  }

  /// log p(z) = sum_g sum_k z_k log p_k for (one-hot or soft) z. lp: (1 x B).
  template <class L, class Z, class LP>
  static void log_prob(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<Z>& z,
                       const Eigen::MatrixBase<LP>& lp) {
    check_shape<L>();
    check_shape<Z>();
    check_row<LP, L>();
    Vec s, m;
    for (int b = 0; b < logits.cols(); ++b) {
      S acc = 0;
      for (int g = 0; g < G; ++g) {
        group(logits, g, b, s, m);
        acc += z.template block<K, 1>(g * K, b).dot(m.array().log().matrix());
      }
      out(lp)(0, b) = acc;
    }
  }

  /// Gradient of log_prob w.r.t. the logits, z held constant.
  template <class L, class Z, class DLP, class DL>
  static void log_prob_backward(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<Z>& z,
                                const Eigen::MatrixBase<DLP>& dlp, const Eigen::MatrixBase<DL>& dlogits) {
    check_shape<L>();
    check_shape<Z>();
    check_row<DLP, L>();
    check_shape<DL>();
    Vec s, m, gp, dl;
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        group(logits, g, b, s, m);
        gp = (z.template block<K, 1>(g * K, b).array() / m.array()).matrix();
        detail::softmax_vjp(s, gp, dl);
        out(dlogits).template block<K, 1>(g * K, b) += (S(1 - unimix) * dlp(0, b)) * dl;
      }
  }

  /// KL(p || q) = sum_g sum_k p_k (log p_k - log q_k), both mixed (algo.md §11).
  /// p_logits, q_logits: (G*K x B); kl: (1 x B).
  template <class LP, class LQ, class O>
  static void kl(const Eigen::MatrixBase<LP>& p_logits, const Eigen::MatrixBase<LQ>& q_logits,
                 const Eigen::MatrixBase<O>& kl_out) {
    check_shape<LP>();
    check_shape<LQ>();
    check_row<O, LP>();
    static_assert(int(LP::ColsAtCompileTime) == int(LQ::ColsAtCompileTime), "Both KL arguments need the same batch size.");
    Vec s, mp, mq;
    for (int b = 0; b < p_logits.cols(); ++b) {
      S acc = 0;
      for (int g = 0; g < G; ++g) {
        group(p_logits, g, b, s, mp);
        group(q_logits, g, b, s, mq);
        acc += (mp.array() * (mp.array().log() - mq.array().log())).sum();
      }
      out(kl_out)(0, b) = acc;
    }
  }

  /// Gradients of KL(p || q) w.r.t. both logits, scaled per column by dkl (1 x B):
  ///   dKL/dp_k = log p_k - log q_k (+1, dropped: it vanishes under J_softmax)
  ///   dKL/dq_k = -p_k / q_k
  /// then chained through p = 0.99 softmax + 0.01/K. Accumulates into dp and dq.
  template <class LP, class LQ, class D, class DP, class DQ>
  static void kl_backward(const Eigen::MatrixBase<LP>& p_logits, const Eigen::MatrixBase<LQ>& q_logits,
                          const Eigen::MatrixBase<D>& dkl, const Eigen::MatrixBase<DP>& dp,
                          const Eigen::MatrixBase<DQ>& dq) {
    check_shape<LP>();
    check_shape<LQ>();
    check_row<D, LP>();
    check_shape<DP>();
    check_shape<DQ>();
    for (int b = 0; b < p_logits.cols(); ++b) kl_grad_column(p_logits, q_logits, b, dkl(0, b), dkl(0, b), dp, dq);
  }

  /// Balanced KL with free bits (algo.md §1), per column:
  ///   loss = dyn_scale * max(free, KL) + rep_scale * max(free, KL)
  /// kl_out gets the raw KL (before free bits), for logging. loss, kl_out: (1 x B).
  template <class LP, class LQ, class O1, class O2>
  static void balanced_kl(const BalancedKlConfig<S>& cfg, const Eigen::MatrixBase<LP>& post,
                          const Eigen::MatrixBase<LQ>& prior, const Eigen::MatrixBase<O1>& loss,
                          const Eigen::MatrixBase<O2>& kl_out) {
    check_row<O1, LP>();
    kl(post, prior, kl_out);
    for (int b = 0; b < post.cols(); ++b) {
      const S v = std::max(cfg.free, kl_out(0, b));
      out(loss)(0, b) = cfg.dyn_scale * v + cfg.rep_scale * v;
    }
  }

  /// Backward of balanced_kl with the stop-gradients honoured (gradients.md §1):
  /// the dyn term sends gradient only into the prior logits, the rep term only
  /// into the posterior logits, and a column whose KL (summed over groups) is
  /// not above `free` gets no gradient at all (max(free, KL) is flat there; at
  /// KL == free the zero one-sided derivative is taken).
  /// dloss: (1 x B) upstream gradient, e.g. 1/(B*T) for a mean.
  template <class LP, class LQ, class D, class DP, class DQ>
  static void balanced_kl_backward(const BalancedKlConfig<S>& cfg, const Eigen::MatrixBase<LP>& post,
                                   const Eigen::MatrixBase<LQ>& prior, const Eigen::MatrixBase<D>& dloss,
                                   const Eigen::MatrixBase<DP>& dpost, const Eigen::MatrixBase<DQ>& dprior) {
    check_shape<LP>();
    check_shape<LQ>();
    check_row<D, LP>();
    check_shape<DP>();
    check_shape<DQ>();
    Eigen::Matrix<S, 1, LP::ColsAtCompileTime> k = Eigen::Matrix<S, 1, LP::ColsAtCompileTime>::Zero();
    kl(post, prior, k);
    for (int b = 0; b < post.cols(); ++b) {
      if (!(k(0, b) > cfg.free)) continue;
      kl_grad_column(post, prior, b, cfg.rep_scale * dloss(0, b), cfg.dyn_scale * dloss(0, b), dpost, dprior);
    }
  }

 private:
  template <class X>
  static constexpr void check_shape() {
    static_assert(X::RowsAtCompileTime == G * K, "Categorical logits and samples need G*K rows (one block of K per group).");
    static_assert(X::ColsAtCompileTime != Eigen::Dynamic, "The batch size must be a compile-time constant.");
    static_assert(std::is_same_v<typename X::Scalar, S>, "Argument scalar type must match the distribution's Scalar.");
  }
  template <class R, class L>
  static constexpr void check_row() {
    static_assert(R::RowsAtCompileTime == 1 && int(R::ColsAtCompileTime) == int(L::ColsAtCompileTime),
                  "Per-column values (loss, KL, entropy, log-prob) are a (1 x B) row.");
  }

  /// s = softmax of group g of column b, m = 0.99 s + 0.01/K.
  template <class L>
  static void group(const Eigen::MatrixBase<L>& logits, int g, int b, Vec& s, Vec& m) {
    const Vec l = logits.template block<K, 1>(g * K, b);
    detail::softmax(l, s);
    m = (S(1 - unimix) * s.array() + S(unimix / K)).matrix();
  }

  /// Adds wp * dKL/dl_p into dp (if wp != 0) and wq * dKL/dl_q into dq (if wq != 0) for column b.
  template <class LP, class LQ, class DP, class DQ>
  static void kl_grad_column(const Eigen::MatrixBase<LP>& p_logits, const Eigen::MatrixBase<LQ>& q_logits, int b,
                             S wp, S wq, const Eigen::MatrixBase<DP>& dp, const Eigen::MatrixBase<DQ>& dq) {
    Vec sp, mp, sq, mq, gr, dl;
    for (int g = 0; g < G; ++g) {
      group(p_logits, g, b, sp, mp);
      group(q_logits, g, b, sq, mq);
      if (wp != S(0)) {
        gr = (mp.array().log() - mq.array().log()).matrix();
        detail::softmax_vjp(sp, gr, dl);
        out(dp).template block<K, 1>(g * K, b) += (S(1 - unimix) * wp) * dl;
      }
      if (wq != S(0)) {
        gr = -(mp.array() / mq.array()).matrix();
        detail::softmax_vjp(sq, gr, dl);
        out(dq).template block<K, 1>(g * K, b) += (S(1 - unimix) * wq) * dl;
      }
    }
  }
};

}  // namespace pig
