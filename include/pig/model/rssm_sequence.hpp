// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// RssmSequence: one RSSM unrolled over a training batch of B sequences of T
/// steps (time-major columns j = t·B + b), with its KL loss and the reverse
/// sweep of its backward (algo.md §1-2, gradients.md §1). SafeDreamer's world
/// model runs one; PIGDreamer's runs two (naive on e^-, privileged on e^+,
/// algo.md §7), each with its own parameters and learned initial state.
///
///     h_t, prior_t = img_step(h_{t−1}, z_{t−1}, a_{t−1})   (reset to the learned initial
///                                                         state and a = 0 on is_first)
///     post_t = posterior(h_t, e_t);   z_t ~ post_t (straight-through)
///     f_t = [h_t; z_t]
///     L_kl,t = 0.5·max(1, KL[sg post‖prior]) + 0.1·max(1, KL[post‖sg prior])
///
/// The caller fills `dfeat` (dL/df_t from heads and decoders) and, when another
/// loss reads the posterior logits (PIGDreamer's align term), `dpost_extra`,
/// then calls backward(), which adds dL/de_t into the caller's embedding
/// gradient. Frozen mode (finite-difference tests) reuses the stored draws and
/// holds each KL's stop-gradient side at its stored logits, as WorldModel
/// documents.

#include <Eigen/Core>
#include <algorithm>
#include <array>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/dist/onehot_categorical.hpp"

namespace pig::model {

template <class R, int B, int T>
struct RssmSequence {
  using S = typename R::S;
  static constexpr int D = R::D, SK = R::SK, F = R::F, E = R::E, A = R::A;
  static constexpr int BT = B * T;
  using Dist = typename R::Dist;

  struct Work {
    using Scalar = S;
    typename R::InitCache init;
    std::array<Tensor<S, D, B>, T> hprev;  // h fed to step t (after resets)
    Tensor<S, SK, B> zprev;                // scratch: z fed to the current step
    std::array<typename R::template ImgCache<B>, T> img;
    std::array<typename R::template ObsCache<B>, T> post;
    Tensor<S, SK, BT> sample;  // one-hot draws
    Tensor<S, SK, BT> p0;      // mixed probabilities at the draw (frozen mode)
    Tensor<S, SK, B> pcur;     // scratch
    Tensor<S, SK, BT> post0;   // posterior logits at the draw (frozen: the rep term's constant side)
    Tensor<S, SK, BT> prior0;  // prior logits at the draw (frozen: the dyn term's constant side)
    Tensor<S, SK, BT> post_logits;  // posterior logits of every column (read by align terms)
    Tensor<S, 1, B> kl_a, kl_b;
    Tensor<S, F, BT> feat;     // f_t = [h_t; z_t]
    Tensor<S, 1, BT> l_kl, l_klloss;
    // Backward.
    Tensor<S, F, BT> dfeat;         // filled by the caller
    Tensor<S, SK, BT> dpost_extra;  // filled by the caller (zero when unused)
    typename R::template Work<B> rw;
    Tensor<S, D, B> dh, carry_h;
    Tensor<S, SK, B> dz, carry_z, dpost, dprior;
    Tensor<S, D, 1> dh0;
    template <class Fn>
    void each(Fn&& f) {
      f("init", init);
      f("hprev", hprev);
      f("zprev", zprev);
      f("img", img);
      f("post", post);
      f("sample", sample);
      f("p0", p0);
      f("pcur", pcur);
      f("post0", post0);
      f("prior0", prior0);
      f("post_logits", post_logits);
      f("kl_a", kl_a);
      f("kl_b", kl_b);
      f("feat", feat);
      f("l_kl", l_kl);
      f("l_klloss", l_klloss);
      f("dfeat", dfeat);
      f("dpost_extra", dpost_extra);
      f("rw", rw);
      f("dh", dh);
      f("carry_h", carry_h);
      f("dz", dz);
      f("carry_z", carry_z);
      f("dpost", dpost);
      f("dprior", dprior);
      f("dh0", dh0);
    }
  };

  /// Unrolls the sequence; returns the summed posterior entropy (0 when frozen).
  /// act_prev (A x BT) and first (1 x BT, 0/1) are the loaded batch.
  template <class EM, class AP, class FI>
  static double forward(const typename R::Params& p, const BalancedKlConfig<S>& kl, const Eigen::MatrixBase<EM>& embed,
                        const Eigen::MatrixBase<AP>& act_prev, const Eigen::MatrixBase<FI>& first, Rng& rng,
                        bool frozen, Work& w) {
    R::initial(p, w.init);
    const auto h0 = w.init.h0.map();
    const auto z0 = w.init.z0.map();
    double entropy_sum = 0;
    for (int t = 0; t < T; ++t) {
      auto hp = w.hprev[t].map();
      auto zp = w.zprev.map();
      if (t == 0) {
        hp.colwise() = h0.col(0);
        zp.colwise() = z0.col(0);
      } else {
        hp = w.img[t - 1].h.map();
        zp = w.feat.map().template middleCols<B>((t - 1) * B).template bottomRows<SK>();
        for (int b = 0; b < B; ++b)
          if (first(0, t * B + b) != S(0)) {
            hp.col(b) = h0.col(0);
            zp.col(b) = z0.col(0);
          }
      }
      auto& ic = w.img[t];
      auto& oc = w.post[t];
      R::img_step(p, hp, zp, act_prev.template middleCols<B>(t * B), ic);
      R::posterior(p, ic.h.map(), embed.template middleCols<B>(t * B), oc);
      w.post_logits.map().template middleCols<B>(t * B) = oc.post.map();
      auto s = w.sample.map().template middleCols<B>(t * B);
      auto p0 = w.p0.map().template middleCols<B>(t * B);
      auto ft = w.feat.map().template middleCols<B>(t * B);
      ft.template topRows<D>() = ic.h.map();
      if (!frozen) {
        Dist::sample(oc.post.map(), rng, s);
        Dist::probs(oc.post.map(), p0);
        ft.template bottomRows<SK>() = s;
      } else {
        Dist::probs(oc.post.map(), w.pcur.map());
        ft.template bottomRows<SK>() = s + w.pcur.map() - p0;
      }
      auto post0 = w.post0.map().template middleCols<B>(t * B);
      auto prior0 = w.prior0.map().template middleCols<B>(t * B);
      auto loss_t = w.l_klloss.map().template middleCols<B>(t * B);
      if (!frozen) {
        post0 = oc.post.map();
        prior0 = ic.prior.map();
        Dist::balanced_kl(kl, oc.post.map(), ic.prior.map(), loss_t, w.l_kl.map().template middleCols<B>(t * B));
        Dist::entropy(oc.post.map(), w.kl_b.map());
        entropy_sum += w.kl_b.map().template cast<double>().sum();
      } else {
        Dist::kl(post0, ic.prior.map(), w.kl_a.map());
        Dist::kl(oc.post.map(), prior0, w.kl_b.map());
        for (int b = 0; b < B; ++b)
          loss_t(0, b) = kl.dyn_scale * std::max(kl.free, w.kl_a(0, b)) + kl.rep_scale * std::max(kl.free, w.kl_b(0, b));
        Dist::kl(oc.post.map(), ic.prior.map(), w.l_kl.map().template middleCols<B>(t * B));
      }
    }
    return entropy_sum;
  }

  /// Reverse sweep: reads w.dfeat and w.dpost_extra, adds the KL (scaled by
  /// kl_weight per column) and straight-through gradients, accumulates
  /// dembed (E x BT) and g (+=).
  template <class FI, class DE, class G>
  static void backward(const typename R::Params& p, const BalancedKlConfig<S>& kl, S kl_weight,
                       const Eigen::MatrixBase<FI>& first, Work& w, const Eigen::MatrixBase<DE>& dembed, G& g) {
    using RowB = Eigen::Matrix<S, 1, B>;
    w.carry_h.map().setZero();
    w.carry_z.map().setZero();
    w.dh0.map().setZero();
    for (int t = T - 1; t >= 0; --t) {
      auto& ic = w.img[t];
      auto& oc = w.post[t];
      const auto dft = w.dfeat.map().template middleCols<B>(t * B);
      w.dh.map() = dft.template topRows<D>() + w.carry_h.map();
      w.dz.map() = dft.template bottomRows<SK>() + w.carry_z.map();
      w.dpost.map() = w.dpost_extra.map().template middleCols<B>(t * B);
      Dist::sample_backward(oc.post.map(), w.dz.map(), w.dpost.map());
      w.dprior.map().setZero();
      Dist::balanced_kl_backward(kl, oc.post.map(), ic.prior.map(), RowB::Constant(kl_weight), w.dpost.map(),
                                 w.dprior.map());
      R::posterior_backward(p, oc, w.rw, w.dpost.map(), w.dh.map(), out(dembed).template middleCols<B>(t * B), g);
      w.carry_h.map().setZero();
      w.carry_z.map().setZero();
      R::img_step_backward(p, ic, w.rw, w.hprev[t].map(), w.dh.map(), w.dprior.map(), w.carry_h.map(),
                           w.carry_z.map(), nn::skip, g);
      // Columns that started from the initial state: h_{t−1} was h0 (gradient
      // into w), z_{t−1} was its mode (no gradient); nothing flows further back.
      for (int b = 0; b < B; ++b)
        if (first(0, t * B + b) != S(0)) {
          w.dh0.map().col(0) += w.carry_h.map().col(b);
          w.carry_h.map().col(b).setZero();
          w.carry_z.map().col(b).setZero();
        }
    }
    R::initial_backward(w.init, w.dh0.map(), g);
  }
};

}  // namespace pig::model
