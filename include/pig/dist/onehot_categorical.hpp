// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// OneHotCategorical: the RSSM's stochastic state, G independent categoricals of
/// K classes each, with 1% unimix and straight-through sampling (algo.md §1,
/// gradients.md §1).
///
/// The distribution is given by the *raw* logits l (G*K x B), the output of the
/// stats Linear, with group g in rows [g*K, (g+1)*K) and one sample per column.
/// The distribution itself is always the mixed one,
///
///     p = 0.99 * softmax(l) + 0.01 / K          (per group; algo.md §1 "unimix")
///
/// and all gradients land in l, so a world model chains them straight into the
/// stats Linear. KL, entropy and log-prob are summed over the G groups
/// (Independent over groups), giving one value per column.
///
/// Every function exists in two forms with the same maths:
///  - on raw logits (a MatrixBase): softmax and log p are recomputed per call;
///  - on a Cache filled once by prepare(l, cache): it holds softmax(l) and
///    log p (DreamerV3's "stored logits"), so sampling, KL, entropy and all
///    backwards do no exp/log at all. A world model prepares each posterior
///    and prior once per time step and reuses the cache in forward and backward.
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

/// softmax(l) and log p of one logits matrix (G*K x B), filled by
/// OneHotCategorical<S, G, K>::prepare(). A tensor set: bind with Bound<> or
/// nest it in a workspace.
template <class S, int G, int K, int B>
struct CategoricalCache {
  using Scalar = S;
  static constexpr int batch = B;
  Tensor<S, G * K, B> soft;  // (G*K, B) softmax(l) per group
  Tensor<S, G * K, B> logp;  // (G*K, B) log(0.99 soft + 0.01/K), the mixed log-probs
  template <class F>
  void each(F&& f) {
    f("soft", soft);
    f("logp", logp);
  }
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
  /// Prepared softmax and log-probs of a batch of B columns.
  template <int B>
  using Cache = CategoricalCache<S, G, K, B>;

  using Vec = Eigen::Matrix<S, K, 1>;

  /// Fills the cache from raw logits (G*K x B): one softmax and one log per entry.
  template <class L, int B>
  static void prepare(const Eigen::MatrixBase<L>& logits, Cache<B>& cache) {
    check_shape<L>();
    static_assert(L::ColsAtCompileTime == B, "The cache batch must match the logits' columns.");
    Vec s, lp;
    typename Tensor<S, G * K, B>::Map soft = cache.soft.map();
    typename Tensor<S, G * K, B>::Map logp = cache.logp.map();
    for (int b = 0; b < B; ++b)
      for (int g = 0; g < G; ++g) {
        load<true>(logits, g, b, s, lp);
        soft.template block<K, 1>(g * K, b) = s;
        logp.template block<K, 1>(g * K, b) = lp;
      }
  }

  /// p = 0.99 softmax(l) + 0.01/K per group. logits, p: (G*K x B).
  template <class L, class P>
  static void probs(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<P>& p) {
    check_shape<L>();
    check_shape<P>();
    static_assert(int(L::ColsAtCompileTime) == int(P::ColsAtCompileTime), "Probabilities have the logits' shape.");
    Vec s, lp;
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        load<false>(logits, g, b, s, lp);
        out(p).template block<K, 1>(g * K, b) = mixed(s);
      }
  }

  /// log p, the "stored logits" of DreamerV3 (p >= 0.01/K, so never -inf).
  template <class L, class P>
  static void log_probs(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<P>& logp) {
    check_shape<L>();
    check_shape<P>();
    static_assert(int(L::ColsAtCompileTime) == int(P::ColsAtCompileTime), "Log-probabilities have the logits' shape.");
    Vec s, lp;
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        load<true>(logits, g, b, s, lp);
        out(logp).template block<K, 1>(g * K, b) = lp;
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
    sample_impl(logits, rng, z);
  }
  /// sample() from a prepared cache.
  template <int B, class Z>
  static void sample(const Cache<B>& cache, Rng& rng, const Eigen::MatrixBase<Z>& z) {
    sample_impl(cache, rng, z);
  }

  /// Straight-through backward of sample(): dL/dl += J_p^T dL/dz, with
  /// J_p = d p / d l = 0.99 * J_softmax (gradients.md §1). dz, dlogits: (G*K x B).
  template <class L, class DZ, class DL>
  static void sample_backward(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<DZ>& dz,
                              const Eigen::MatrixBase<DL>& dlogits) {
    check_shape<L>();
    sample_backward_impl(logits, dz, dlogits);
  }
  /// sample_backward() from a prepared cache.
  template <int B, class DZ, class DL>
  static void sample_backward(const Cache<B>& cache, const Eigen::MatrixBase<DZ>& dz,
                              const Eigen::MatrixBase<DL>& dlogits) {
    sample_backward_impl(cache, dz, dlogits);
  }

  /// One-hot of the most likely class per group (unimix does not change the
  /// argmax). Used for the learned initial state z0 = mode(prior(h0)) (algo.md §1).
  /// Ties go to the lowest index.
  template <class L, class Z>
  static void mode(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<Z>& z) {
    check_shape<L>();
    mode_impl(logits, z);
  }
  /// mode() from a prepared cache (argmax of log p).
  template <int B, class Z>
  static void mode(const Cache<B>& cache, const Eigen::MatrixBase<Z>& z) {
    mode_impl(cache.logp.map(), z);
  }

  /// H = -sum_g sum_k p log p per column. h: (1 x B).
  template <class L, class H>
  static void entropy(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<H>& h) {
    check_shape<L>();
    entropy_impl(logits, h);
  }
  /// entropy() from a prepared cache.
  template <int B, class H>
  static void entropy(const Cache<B>& cache, const Eigen::MatrixBase<H>& h) {
    entropy_impl(cache, h);
  }

  /// dH/dp_k = -(log p_k + 1); the +1 vanishes under the softmax Jacobian.
  template <class L, class DH, class DL>
  static void entropy_backward(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<DH>& dh,
                               const Eigen::MatrixBase<DL>& dlogits) {
    check_shape<L>();
    entropy_backward_impl(logits, dh, dlogits);
  }
  /// entropy_backward() from a prepared cache.
  template <int B, class DH, class DL>
  static void entropy_backward(const Cache<B>& cache, const Eigen::MatrixBase<DH>& dh,
                               const Eigen::MatrixBase<DL>& dlogits) {
    entropy_backward_impl(cache, dh, dlogits);
  }

  /// log p(z) = sum_g sum_k z_k log p_k for (one-hot or soft) z. lp: (1 x B).
  template <class L, class Z, class LP>
  static void log_prob(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<Z>& z,
                       const Eigen::MatrixBase<LP>& lp) {
    check_shape<L>();
    log_prob_impl(logits, z, lp);
  }
  /// log_prob() from a prepared cache.
  template <int B, class Z, class LP>
  static void log_prob(const Cache<B>& cache, const Eigen::MatrixBase<Z>& z, const Eigen::MatrixBase<LP>& lp) {
    log_prob_impl(cache, z, lp);
  }

  /// Gradient of log_prob w.r.t. the logits, z held constant.
  template <class L, class Z, class DLP, class DL>
  static void log_prob_backward(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<Z>& z,
                                const Eigen::MatrixBase<DLP>& dlp, const Eigen::MatrixBase<DL>& dlogits) {
    check_shape<L>();
    log_prob_backward_impl(logits, z, dlp, dlogits);
  }
  /// log_prob_backward() from a prepared cache.
  template <int B, class Z, class DLP, class DL>
  static void log_prob_backward(const Cache<B>& cache, const Eigen::MatrixBase<Z>& z,
                                const Eigen::MatrixBase<DLP>& dlp, const Eigen::MatrixBase<DL>& dlogits) {
    log_prob_backward_impl(cache, z, dlp, dlogits);
  }

  /// KL(p || q) = sum_g sum_k p_k (log p_k - log q_k), both mixed (algo.md §11).
  /// p_logits, q_logits: (G*K x B); kl: (1 x B).
  template <class LP, class LQ, class O>
  static void kl(const Eigen::MatrixBase<LP>& p_logits, const Eigen::MatrixBase<LQ>& q_logits,
                 const Eigen::MatrixBase<O>& kl_out) {
    check_shape<LP>();
    check_shape<LQ>();
    kl_impl(p_logits, q_logits, kl_out);
  }
  /// kl() from prepared caches.
  template <int B, class O>
  static void kl(const Cache<B>& p, const Cache<B>& q, const Eigen::MatrixBase<O>& kl_out) {
    kl_impl(p, q, kl_out);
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
    kl_backward_impl(p_logits, q_logits, dkl, dp, dq);
  }
  /// kl_backward() from prepared caches.
  template <int B, class D, class DP, class DQ>
  static void kl_backward(const Cache<B>& p, const Cache<B>& q, const Eigen::MatrixBase<D>& dkl,
                          const Eigen::MatrixBase<DP>& dp, const Eigen::MatrixBase<DQ>& dq) {
    kl_backward_impl(p, q, dkl, dp, dq);
  }

  /// Balanced KL with free bits (algo.md §1), per column:
  ///   loss = dyn_scale * max(free, KL) + rep_scale * max(free, KL)
  /// kl_out gets the raw KL (before free bits), for logging. loss, kl_out: (1 x B).
  /// For the PIGDreamer align loss (algo.md §7 A2) pass post = oracle and
  /// prior = the naive posterior: dyn then trains the naive posterior.
  template <class LP, class LQ, class O1, class O2>
  static void balanced_kl(const BalancedKlConfig<S>& cfg, const Eigen::MatrixBase<LP>& post,
                          const Eigen::MatrixBase<LQ>& prior, const Eigen::MatrixBase<O1>& loss,
                          const Eigen::MatrixBase<O2>& kl_out) {
    check_shape<LP>();
    check_shape<LQ>();
    balanced_kl_impl(cfg, post, prior, loss, kl_out);
  }
  /// balanced_kl() from prepared caches.
  template <int B, class O1, class O2>
  static void balanced_kl(const BalancedKlConfig<S>& cfg, const Cache<B>& post, const Cache<B>& prior,
                          const Eigen::MatrixBase<O1>& loss, const Eigen::MatrixBase<O2>& kl_out) {
    balanced_kl_impl(cfg, post, prior, loss, kl_out);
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
    balanced_kl_backward_impl(cfg, post, prior, dloss, dpost, dprior);
  }
  /// balanced_kl_backward() from prepared caches.
  template <int B, class D, class DP, class DQ>
  static void balanced_kl_backward(const BalancedKlConfig<S>& cfg, const Cache<B>& post, const Cache<B>& prior,
                                   const Eigen::MatrixBase<D>& dloss, const Eigen::MatrixBase<DP>& dpost,
                                   const Eigen::MatrixBase<DQ>& dprior) {
    balanced_kl_backward_impl(cfg, post, prior, dloss, dpost, dprior);
  }

 private:
  // ---- sources: raw logits or a prepared cache, read one (group, column) at a time ----

  template <class T>
  struct is_cache : std::false_type {};
  template <int B>
  struct is_cache<Cache<B>> : std::true_type {};

  /// Compile-time batch of a source.
  template <class Src>
  static constexpr int batch_of() {
    if constexpr (is_cache<Src>::value)
      return Src::batch;
    else
      return Src::ColsAtCompileTime;
  }

  /// s = softmax of group g of column b; lp = log(0.99 s + 0.01/K) when NeedLog.
  template <bool NeedLog, class L>
  static void load(const Eigen::MatrixBase<L>& logits, int g, int b, Vec& s, Vec& lp) {
    const Vec l = logits.template block<K, 1>(g * K, b);
    detail::softmax(l, s);
    if constexpr (NeedLog) lp = mixed(s).array().log().matrix();
  }
  template <bool NeedLog, int B>
  static void load(const Cache<B>& c, int g, int b, Vec& s, Vec& lp) {
    s = c.soft.map().template block<K, 1>(g * K, b);
    if constexpr (NeedLog) lp = c.logp.map().template block<K, 1>(g * K, b);
  }

  static Vec mixed(const Vec& s) { return (S(1 - unimix) * s.array() + S(unimix / K)).matrix(); }

  // ---- shape checks ----

  template <class X>
  static constexpr void check_shape() {
    static_assert(X::RowsAtCompileTime == G * K, "Categorical logits and samples need G*K rows (one block of K per group).");
    static_assert(X::ColsAtCompileTime != Eigen::Dynamic, "The batch size must be a compile-time constant.");
    static_assert(std::is_same_v<typename X::Scalar, S>, "Argument scalar type must match the distribution's Scalar.");
  }
  /// A (G*K x B) argument (sample, gradient) of a source with batch B.
  template <class X, class Src>
  static constexpr void check_like() {
    check_shape<X>();
    static_assert(int(X::ColsAtCompileTime) == batch_of<Src>(), "Every argument needs the same batch size.");
  }
  /// A (1 x B) per-column row of a source with batch B.
  template <class R, class Src>
  static constexpr void check_row() {
    static_assert(R::RowsAtCompileTime == 1 && int(R::ColsAtCompileTime) == batch_of<Src>(),
                  "Per-column values (loss, KL, entropy, log-prob) are a (1 x B) row.");
  }
  template <class P, class Q>
  static constexpr void check_pair() {
    static_assert(batch_of<P>() == batch_of<Q>(), "Both KL arguments need the same batch size.");
  }

  // ---- one implementation per operation, for either source ----

  template <class Src, class Z>
  static void sample_impl(const Src& src, Rng& rng, const Eigen::MatrixBase<Z>& z) {
    check_like<Z, Src>();
    Vec s, lp, m;
    for (int b = 0; b < batch_of<Src>(); ++b)
      for (int g = 0; g < G; ++g) {
        load<false>(src, g, b, s, lp);
        m = mixed(s);
        const int k = rng.categorical(m.data(), K);
        out(z).template block<K, 1>(g * K, b).setZero();
        out(z)(g * K + k, b) = S(1);
      }
  }

  template <class Src, class DZ, class DL>
  static void sample_backward_impl(const Src& src, const Eigen::MatrixBase<DZ>& dz,
                                   const Eigen::MatrixBase<DL>& dlogits) {
    check_like<DZ, Src>();
    check_like<DL, Src>();
    Vec s, lp, gz, dl;
    for (int b = 0; b < batch_of<Src>(); ++b)
      for (int g = 0; g < G; ++g) {
        load<false>(src, g, b, s, lp);
        gz = dz.template block<K, 1>(g * K, b);
        detail::softmax_vjp(s, gz, dl);
        out(dlogits).template block<K, 1>(g * K, b) += S(1 - unimix) * dl;
      }
  }

  template <class L, class Z>
  static void mode_impl(const Eigen::MatrixBase<L>& logits, const Eigen::MatrixBase<Z>& z) {
    check_like<Z, L>();
    for (int b = 0; b < logits.cols(); ++b)
      for (int g = 0; g < G; ++g) {
        int best = 0;
        for (int k = 1; k < K; ++k)
          if (logits(g * K + k, b) > logits(g * K + best, b)) best = k;
        out(z).template block<K, 1>(g * K, b).setZero();
        out(z)(g * K + best, b) = S(1);
      }
  }

  template <class Src, class H>
  static void entropy_impl(const Src& src, const Eigen::MatrixBase<H>& h) {
    check_row<H, Src>();
    Vec s, lp;
    for (int b = 0; b < batch_of<Src>(); ++b) {
      S acc = 0;
      for (int g = 0; g < G; ++g) {
        load<true>(src, g, b, s, lp);
        acc -= mixed(s).dot(lp);
      }
      out(h)(0, b) = acc;
    }
  }

  template <class Src, class DH, class DL>
  static void entropy_backward_impl(const Src& src, const Eigen::MatrixBase<DH>& dh,
                                    const Eigen::MatrixBase<DL>& dlogits) {
    check_row<DH, Src>();
    check_like<DL, Src>();
    Vec s, lp, gp, dl;
    for (int b = 0; b < batch_of<Src>(); ++b)
      for (int g = 0; g < G; ++g) {
        load<true>(src, g, b, s, lp);
        gp = -lp;
        detail::softmax_vjp(s, gp, dl);
        out(dlogits).template block<K, 1>(g * K, b) += (S(1 - unimix) * dh(0, b)) * dl;
      }
  }

  template <class Src, class Z, class LP>
  static void log_prob_impl(const Src& src, const Eigen::MatrixBase<Z>& z, const Eigen::MatrixBase<LP>& lp_out) {
    check_like<Z, Src>();
    check_row<LP, Src>();
    Vec s, lp;
    for (int b = 0; b < batch_of<Src>(); ++b) {
      S acc = 0;
      for (int g = 0; g < G; ++g) {
        load<true>(src, g, b, s, lp);
        acc += z.template block<K, 1>(g * K, b).dot(lp);
      }
      out(lp_out)(0, b) = acc;
    }
  }

  template <class Src, class Z, class DLP, class DL>
  static void log_prob_backward_impl(const Src& src, const Eigen::MatrixBase<Z>& z, const Eigen::MatrixBase<DLP>& dlp,
                                     const Eigen::MatrixBase<DL>& dlogits) {
    check_like<Z, Src>();
    check_row<DLP, Src>();
    check_like<DL, Src>();
    Vec s, lp, gp, dl;
    for (int b = 0; b < batch_of<Src>(); ++b)
      for (int g = 0; g < G; ++g) {
        load<false>(src, g, b, s, lp);
        gp = (z.template block<K, 1>(g * K, b).array() / mixed(s).array()).matrix();
        detail::softmax_vjp(s, gp, dl);
        out(dlogits).template block<K, 1>(g * K, b) += (S(1 - unimix) * dlp(0, b)) * dl;
      }
  }

  template <class P, class Q, class O>
  static void kl_impl(const P& p, const Q& q, const Eigen::MatrixBase<O>& kl_out) {
    check_pair<P, Q>();
    check_row<O, P>();
    Vec sp, lp, sq, lq;
    for (int b = 0; b < batch_of<P>(); ++b) {
      S acc = 0;
      for (int g = 0; g < G; ++g) {
        load<true>(p, g, b, sp, lp);
        load<true>(q, g, b, sq, lq);
        acc += mixed(sp).dot(lp - lq);
      }
      out(kl_out)(0, b) = acc;
    }
  }

  template <class P, class Q, class D, class DP, class DQ>
  static void kl_backward_impl(const P& p, const Q& q, const Eigen::MatrixBase<D>& dkl,
                               const Eigen::MatrixBase<DP>& dp, const Eigen::MatrixBase<DQ>& dq) {
    check_pair<P, Q>();
    check_row<D, P>();
    check_like<DP, P>();
    check_like<DQ, P>();
    for (int b = 0; b < batch_of<P>(); ++b) kl_grad_column(p, q, b, dkl(0, b), dkl(0, b), dp, dq);
  }

  template <class P, class Q, class O1, class O2>
  static void balanced_kl_impl(const BalancedKlConfig<S>& cfg, const P& post, const Q& prior,
                               const Eigen::MatrixBase<O1>& loss, const Eigen::MatrixBase<O2>& kl_out) {
    check_row<O1, P>();
    kl_impl(post, prior, kl_out);
    for (int b = 0; b < batch_of<P>(); ++b) {
      const S v = std::max(cfg.free, kl_out(0, b));
      out(loss)(0, b) = cfg.dyn_scale * v + cfg.rep_scale * v;
    }
  }

  template <class P, class Q, class D, class DP, class DQ>
  static void balanced_kl_backward_impl(const BalancedKlConfig<S>& cfg, const P& post, const Q& prior,
                                        const Eigen::MatrixBase<D>& dloss, const Eigen::MatrixBase<DP>& dpost,
                                        const Eigen::MatrixBase<DQ>& dprior) {
    check_pair<P, Q>();
    check_row<D, P>();
    check_like<DP, P>();
    check_like<DQ, P>();
    using Row = Eigen::Matrix<S, 1, batch_of<P>()>;
    Row k = Row::Zero();
    kl_impl(post, prior, k);
    for (int b = 0; b < batch_of<P>(); ++b) {
      if (!(k(0, b) > cfg.free)) continue;
      kl_grad_column(post, prior, b, cfg.rep_scale * dloss(0, b), cfg.dyn_scale * dloss(0, b), dpost, dprior);
    }
  }

  /// Adds wp * dKL/dl_p into dp (if wp != 0) and wq * dKL/dl_q into dq (if wq != 0) for column b.
  template <class P, class Q, class DP, class DQ>
  static void kl_grad_column(const P& p, const Q& q, int b, S wp, S wq, const Eigen::MatrixBase<DP>& dp,
                             const Eigen::MatrixBase<DQ>& dq) {
    Vec sp, lp, sq, lq, gr, dl;
    for (int g = 0; g < G; ++g) {
      load<true>(p, g, b, sp, lp);
      load<true>(q, g, b, sq, lq);
      if (wp != S(0)) {
        gr = lp - lq;
        detail::softmax_vjp(sp, gr, dl);
        out(dp).template block<K, 1>(g * K, b) += (S(1 - unimix) * wp) * dl;
      }
      if (wq != S(0)) {
        gr = -(mixed(sp).array() / mixed(sq).array()).matrix();
        detail::softmax_vjp(sq, gr, dl);
        out(dq).template block<K, 1>(g * K, b) += (S(1 - unimix) * wq) * dl;
      }
    }
  }
};

}  // namespace pig
