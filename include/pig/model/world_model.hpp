// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// WorldModel: encoder, RSSM, decoder and the reward, cost and continue heads of
/// SafeDreamer, with the world-model loss and its hand-written backward pass
/// (algo.md §1-2, gradients.md §1).
///
/// Per (b, t) of a batch of B sequences of T steps (time-major columns j = t·B + b):
///
///     e_t        = Enc(o_t)
///     h_t, prior = img_step(h_{t−1}, z_{t−1}, a_{t−1})    (reset to the learned
///                                                         initial state and a = 0 on is_first)
///     post       = posterior(h_t, e_t);   z_t ~ post (straight-through)
///     f_t        = [h_t; z_t]
///     L_t = 0.5·max(1, KL[sg post‖prior]) + 0.1·max(1, KL[post‖sg prior])
///         + Σ(Dec(f_t) − o_t)²  − ln p_R(r_t|f_t) − w_c·ln p_C(c_t|f_t) − ln p_cont(1 − term_t|f_t)
///     L = mean_{b,t} L_t,     w_c = cost_weight (10) if c_t ≥ 1 else 1   (SafeDreamer)
///
/// Backward is the forward reversed: the heads and decoder send dL/df_t for all
/// t at once; then a reverse sweep over t (BPTT through h) adds the KL and
/// straight-through sampling gradients and carries dL/dh_{t−1}, dL/dz_{t−1}
/// back; the encoder's backward runs last over all B·T embeddings.
///
/// Everything lives in a Work tensor set built once (make_work()); loss() and
/// backward() allocate nothing. For finite-difference tests the categorical
/// draws can be frozen: with `work.frozen = true`, loss() reuses the stored
/// one-hot samples s and probabilities p₀ and uses z = s + p(θ) − p₀, and
/// evaluates each KL term against the stored logits of its stop-gradient side
/// (dyn: KL[post₀‖prior(θ)], rep: KL[post(θ)‖prior₀]). That surrogate has the
/// same value as the real loss at the stored point and exactly the gradient
/// backward() computes (gradients.md §4), so central differences can check it.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <memory>

#include "pig/core/error.hpp"
#include "pig/kernels/gemm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/dist/bernoulli.hpp"
#include "pig/dist/onehot_categorical.hpp"
#include "pig/dist/two_hot.hpp"
#include "pig/model/config.hpp"
#include "pig/model/heads.hpp"
#include "pig/model/imagine.hpp"
#include "pig/model/rssm.hpp"
#include "pig/model/rssm_sequence.hpp"

namespace pig::model {

/// Runtime knobs of the world-model loss (algo.md §1-2; defaults = SafeDreamer).
template <class S>
struct WorldModelLossConfig {
  BalancedKlConfig<S> kl{};  ///< dyn 0.5, rep 0.1, free bits 1
  S cost_weight = S(10);     ///< cost NLL × 10 where c ≥ 1 (SafeDreamer `cost_weight`)
  S decoder_scale = S(1);
  S reward_scale = S(1);
  S cost_scale = S(1);
  S cont_scale = S(1);
};

/// Loss terms of one update, each a mean over the B·T columns.
struct WorldModelMetrics {
  double loss = 0;
  double kl = 0;       ///< raw KL[post‖prior] (before free bits)
  double kl_loss = 0;  ///< the balanced, free-bit-clipped KL term
  double decoder = 0;
  double reward = 0;
  double cost = 0;     ///< weighted cost NLL
  double cont = 0;
  double post_entropy = 0;  ///< mean posterior entropy (nats, summed over groups)
  // Privileged world models only (model/privileged_world_model.hpp); 0 where a method has no such term.
  double align = 0;               ///< the balanced, free-bit-clipped align term
  double align_kl = 0;            ///< raw KL[oracle‖post^-]
  double priv_kl = 0;             ///< raw KL[post^+‖prior^+]
  double priv_kl_loss = 0;        ///< the privileged model's balanced KL term
  double priv_decoder = 0;        ///< Dec^+(f^+) → i, symlog MSE
  double naive_priv_decoder = 0;  ///< Dec^-_vec → i, symlog MSE
  double embed_pred = 0;          ///< NLI's embed head: Σ(ê − sg e^-)²
  double full_decoder = 0;        ///< Scaffolder's full image decoder on f^+: Σ(ô − o)²
};

template <class Cfg, template <class, int> class CodecT>
struct WorldModel {
  using S = typename Cfg::Scalar;
  using Scalar = S;
  static constexpr int D = Cfg::deter;
  static constexpr int SK = Cfg::stoch * Cfg::classes;
  static constexpr int F = D + SK;
  static constexpr int A = Cfg::action;
  static constexpr int B = Cfg::batch;
  static constexpr int T = Cfg::seq;
  static constexpr int BT = B * T;
  static constexpr int Bins = Cfg::bins;
  using Codec = CodecT<Cfg, F>;
  static constexpr int E = Codec::embed;
  static constexpr int Obs = Codec::obs_size;
  using R = Rssm<Cfg, E>;
  using Dist = typename R::Dist;
  using RewardHead = Head<S, F, Bins, Cfg::units, Cfg::head_layers>;
  using ContHead = Head<S, F, 1, Cfg::units, Cfg::head_layers>;
  using Two = TwoHot<S, Bins>;
  using LossConfig = WorldModelLossConfig<S>;

  template <bool Grad>
  struct SetT {
    using Scalar = S;
    template <class L>
    using Of = std::conditional_t<Grad, typename L::Grads, typename L::Params>;
    Of<Codec> codec;
    Of<R> rssm;
    Of<RewardHead> reward;
    Of<RewardHead> cost;
    Of<ContHead> cont;
    template <class Fn>
    void each(Fn&& f) {
      f("codec", codec);
      f("rssm", rssm);
      f("reward", reward);
      f("cost", cost);
      f("cont", cont);
    }
  };
  using Params = SetT<false>;
  using Grads = SetT<true>;

  using Seq = RssmSequence<R, B, T>;
  static constexpr int HF = F;  ///< feature read by heads and critics: f = [h; z]
  static constexpr int HR = HF, HR0 = 0;  ///< the heads read all of it

  /// The training batch in model layout plus every activation of forward.
  struct Work {
    using Scalar = S;
    // Inputs (time-major columns j = t·B + b).
    Tensor<S, Obs, BT> obs;       // observation (preprocessed by the codec's load)
    Tensor<S, A, BT> act_prev;    // a_{t−1}; 0 where is_first
    Tensor<S, 1, BT> reward;      // r_t
    Tensor<S, 1, BT> cost;        // c_t
    Tensor<S, 1, BT> cont;        // 1 − is_terminal_t
    Tensor<S, 1, BT> first;       // is_first_t as 0/1
    // Forward.
    typename Codec::template EncWork<BT> enc;
    Tensor<S, E, BT> embed;
    typename Seq::Work seq;       // the unrolled RSSM; seq.feat holds f_t
    typename RewardHead::template Cache<BT> rew_c, cost_c;
    typename ContHead::template Cache<BT> cont_c;
    Tensor<S, Bins, BT> rew_logits, cost_logits;
    Tensor<S, 1, BT> cont_logit;
    typename Codec::template DecWork<BT> dec;
    Tensor<S, 1, BT> l_dec, l_rew, l_cost, l_cont, w_cost;
    // Backward.
    Tensor<S, E, BT> dembed;
    Tensor<S, Bins, BT> dlogits;
    Tensor<S, 1, BT> dcont;
    typename RewardHead::template Workspace<BT> head_w;
    typename ContHead::template Workspace<BT> cont_w;

    bool frozen = false;  ///< reuse stored draws (finite-difference tests)

    template <class Fn>
    void each(Fn&& f) {
      f("obs", obs);
      f("act_prev", act_prev);
      f("reward", reward);
      f("cost", cost);
      f("cont", cont);
      f("first", first);
      f("enc", enc);
      f("embed", embed);
      f("seq", seq);
      f("rew_c", rew_c);
      f("cost_c", cost_c);
      f("cont_c", cont_c);
      f("rew_logits", rew_logits);
      f("cost_logits", cost_logits);
      f("cont_logit", cont_logit);
      f("dec", dec);
      f("l_dec", l_dec);
      f("l_rew", l_rew);
      f("l_cost", l_cost);
      f("l_cont", l_cont);
      f("w_cost", w_cost);
      f("dembed", dembed);
      f("dlogits", dlogits);
      f("dcont", dcont);
      f("head_w", head_w);
      f("cont_w", cont_w);
    }
  };

  /// Work lives on the heap (it is large) and is bound once.
  static std::unique_ptr<Bound<Work>> make_work() {
    warm_up_gemm<S>();
    return std::make_unique<Bound<Work>>();
  }

  /// The posterior features f_t of the last loss() (imagination starts).
  static const Tensor<S, HF, BT>& features(const Work& w) { return w.seq.feat; }
  template <class FF>
  static auto heads_in(FF&& feat) {
    return feat.template middleRows<HR>(HR0);
  }

  /// algo.md §2: reward head output zero-initialised (outscale 0, predicts 0),
  /// cost and continue heads outscale 1.
  static void init(Params& p, Rng& rng) {
    Codec::init(p.codec, rng);
    R::init(p.rssm, rng);
    RewardHead::init(p.reward, rng, 0.0);
    RewardHead::init(p.cost, rng, 1.0);
    ContHead::init(p.cont, rng, 1.0);
  }

  /// Copies a replay batch into the model layout. Actions are shifted: step t
  /// uses a_{t−1} (the previous record's action), zero where is_first.
  template <class RB>
  static void load(const RB& rb, Work& w) {
    Codec::load(rb, w.obs);
    load_common(rb, w);
  }

  /// Forward pass and loss over the batch already in w (see load()).
  static WorldModelMetrics loss(const Params& p, const LossConfig& cfg, Rng& rng, Work& w) {
    Codec::encode(p.codec, w.obs.map(), w.embed.map(), w.enc);
    const double entropy_sum =
        Seq::forward(p.rssm, cfg.kl, w.embed.map(), w.act_prev.map(), w.first.map(), rng, w.frozen, w.seq);
    const auto feat = w.seq.feat.map();
    heads_loss<RewardHead, ContHead>(p, cfg, feat, w);
    Codec::decode_loss(p.codec, feat, w.obs.map(), w.l_dec.map(), w.dec);

    return base_metrics(cfg, w, entropy_sum);
  }

  /// Gradients of loss() (same w, unchanged since) into g (+=).
  static void backward(const Params& p, const LossConfig& cfg, Work& w, Grads& g) {
    const S inv = S(1) / S(BT);
    using RowBT = Eigen::Matrix<S, 1, BT>;
    const auto feat = w.seq.feat.map();
    w.seq.dfeat.map().setZero();
    heads_backward<RewardHead, ContHead>(p, cfg, feat, w, w.seq.dfeat.map(), g);
    Codec::decode_backward(p.codec, feat, w.obs.map(), w.dec, RowBT::Constant(inv * cfg.decoder_scale),
                           w.seq.dfeat.map(), g.codec);
    w.seq.dpost_extra.map().setZero();
    w.dembed.map().setZero();
    Seq::backward(p.rssm, cfg.kl, inv, w.first.map(), w.seq, w.dembed.map(), g.rssm);
    Codec::encode_backward(p.codec, w.obs.map(), w.enc, w.embed.map(), w.dembed.map(), g.codec);
  }

  // Imagination interface (agent/actor_critic.hpp): one RSSM rolls its prior.
  template <int N>
  using ImagCache = typename Imagine<R, N>::Cache;
  template <int N>
  using ImagWork = typename Imagine<R, N>::Work;
  template <int N, class FK, class AK, class FN>
  static void imag_step(const Params& p, const Eigen::MatrixBase<FK>& fk, const Eigen::MatrixBase<AK>& a,
                        ImagCache<N>& c, const Eigen::MatrixBase<FN>& fn, Rng& rng, bool frozen, ImagWork<N>& w) {
    Imagine<R, N>::step(p.rssm, fk, a, c, fn, rng, frozen, w);
  }
  /// fn (the step's output block) is unused here; nested imagination reads it.
  template <int N, class FK, class FN, class DFN, class DFK, class DA>
  static void imag_step_backward(const Params& p, const ImagCache<N>& c, ImagWork<N>& w,
                                 const Eigen::MatrixBase<FK>& fk, const Eigen::MatrixBase<FN>&,
                                 const Eigen::MatrixBase<DFN>& dfn,
                                 const Eigen::MatrixBase<DFK>& dfk, const Eigen::MatrixBase<DA>& da) {
    Imagine<R, N>::step_backward(p.rssm, c, w, fk, dfn, dfk, da);
  }

  // Shared with the privileged world models (model/privileged_world_model.hpp).

  template <class RB, class W>
  static void load_common(const RB& rb, W& w) {
    static_assert(RB::batch == B && RB::length == T, "WorldModel::load: the replay batch must be B x T.");
    for (int t = 0; t < T; ++t)
      for (int b = 0; b < B; ++b) {
        const int j = t * B + b;
        const bool first = rb.is_first[static_cast<std::size_t>(j)] != 0;
        for (int k = 0; k < A; ++k)
          w.act_prev(k, j) = (t == 0 || first) ? S(0) : S(rb.action[static_cast<std::size_t>((j - B) * A + k)]);
        w.reward(0, j) = S(rb.reward[static_cast<std::size_t>(j)]);
        w.cost(0, j) = S(rb.cost[static_cast<std::size_t>(j)]);
        w.cont(0, j) = rb.is_terminal[static_cast<std::size_t>(j)] ? S(0) : S(1);
        w.first(0, j) = (t == 0 || first) ? S(1) : S(0);
      }
  }

  /// Mean over the B·T columns of SafeDreamer's loss terms (naive KL, decoder,
  /// heads) and their weighted sum; the privileged models add their own terms.
  template <class W>
  static WorldModelMetrics base_metrics(const LossConfig& cfg, const W& w, double entropy_sum) {
    WorldModelMetrics m;
    const double n = BT;
    auto mean = [n](const auto& t) { return t.map().template cast<double>().sum() / n; };
    m.kl = mean(w.seq.l_kl);
    m.kl_loss = mean(w.seq.l_klloss);
    m.decoder = mean(w.l_dec);
    m.reward = mean(w.l_rew);
    m.cost = mean(w.l_cost);
    m.cont = mean(w.l_cont);
    m.post_entropy = entropy_sum / n;  // 0 in frozen mode (not recomputed there)
    m.loss = m.kl_loss + cfg.decoder_scale * m.decoder + cfg.reward_scale * m.reward + cfg.cost_scale * m.cost +
             cfg.cont_scale * m.cont;
    return m;
  }

  /// Reward, cost and continue losses on features `feat` (In x BT) (heads of
  /// any input width: SafeDreamer's f, PIGDreamer's f^±).
  template <class RH, class CH, class P, class FF, class W>
  static void heads_loss(const P& p, const LossConfig& cfg, const Eigen::MatrixBase<FF>& feat, W& w) {
    RH::forward(p.reward, feat, w.rew_logits.map(), w.rew_c);
    Two::loss(w.rew_logits.map(), w.reward.map(), w.l_rew.map());
    RH::forward(p.cost, feat, w.cost_logits.map(), w.cost_c);
    Two::loss(w.cost_logits.map(), w.cost.map(), w.l_cost.map());
    for (int j = 0; j < BT; ++j) w.w_cost(0, j) = w.cost(0, j) >= S(1) ? cfg.cost_weight : S(1);
    w.l_cost.map().array() *= w.w_cost.map().array();
    CH::forward(p.cont, feat, w.cont_logit.map(), w.cont_c);
    Bernoulli<S>::loss(w.cont_logit.map(), w.cont.map(), w.l_cont.map());
  }
  template <class RH, class CH, class P, class FF, class W, class DF, class G>
  static void heads_backward(const P& p, const LossConfig& cfg, const Eigen::MatrixBase<FF>& feat, W& w,
                             const Eigen::MatrixBase<DF>& dfeat, G& g) {
    const S inv = S(1) / S(BT);
    using RowBT = Eigen::Matrix<S, 1, BT>;
    w.dlogits.map().setZero();
    Two::loss_backward(w.rew_logits.map(), w.reward.map(), RowBT::Constant(inv * cfg.reward_scale),
                       w.dlogits.map());
    RH::backward(p.reward, w.rew_c, w.head_w, feat, w.rew_logits.map(), w.dlogits.map(), dfeat, g.reward);
    w.dlogits.map().setZero();
    Two::loss_backward(w.cost_logits.map(), w.cost.map(), (w.w_cost.map() * (inv * cfg.cost_scale)).eval(),
                       w.dlogits.map());
    RH::backward(p.cost, w.cost_c, w.head_w, feat, w.cost_logits.map(), w.dlogits.map(), dfeat, g.cost);
    w.dcont.map().setZero();
    Bernoulli<S>::loss_backward(w.cont_logit.map(), w.cont.map(), RowBT::Constant(inv * cfg.cont_scale),
                                w.dcont.map());
    CH::backward(p.cont, w.cont_c, w.cont_w, feat, w.cont_logit.map(), w.dcont.map(), dfeat, g.cont);
  }
};

}  // namespace pig::model
