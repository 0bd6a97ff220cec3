// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// PrivilegedWorldModel: the world models that read the simulator's
/// privileged vector i during training: PIGDreamer (algo.md §7), its
/// "−No Rep" ablation and Informed-Dreamer (algo.md §6). A variant struct
/// switches the parts at compile time:
///
///   privileged   a privileged RSSM^+ on e^+ = Enc^+(symlog i) with its own
///                learned initial state and decoder Dec^+(f^+) → i; the
///                reward, cost and continue heads read f^± = [f^-; f^+].
///   oracle       the oracle posterior logit* = Linear(LinNormSilu([h^-; e^-; e^+]))
///                (algo.md §7 A4), z* ~ oracle (straight-through), f* = [h^-; z*];
///                the naive decoders read f* and the align loss
///                L_align = 0.5·max(1, KL[sg oracle‖post^-]) + 0.1·max(1, KL[oracle‖sg post^-])
///                (algo.md §7 A2/A3) pulls the naive posterior toward it.
///   decode_priv  the naive side also reconstructs i (Dec^-_vec on f* or f^-).
///   full_obs     Scaffolder's "full" model: e^+ = [Enc^+_img(o); Enc^+(i)] with a
///                second image encoder, and a second image decoder on f^+ that
///                reconstructs o beside Dec^+(f^+) → i (algo.md §6).
///   heads_priv   the reward, cost and continue heads read f^+ alone (Scaffolder's
///                full heads); the critics still read f^±.
///
/// Per (b, t), with the naive RSSM on e^- = Enc^-(o) exactly as SafeDreamer's:
///
///     L_t = L_kl^- + [L_kl^+] + [L_align] + Σ(Dec^-(f)−o)² + [symlog-MSE(Dec^-_vec(f), i)]
///         + [symlog-MSE(Dec^+(f^+), i)] − ln p_R(r|f^h) − w_c·ln p_C(c|f^h) − ln p_cont(1 − term|f^h)
///
/// where f is f* (oracle) or f^- and f^h is f^± (privileged) or f^-. The naive
/// recurrence always carries z^- (deployable); z* is never fed back. At
/// deployment only Enc^-, RSSM^- (posterior) and the actor run: the parameter
/// sets keep the naive parts under the same names as WorldModel (codec, rssm),
/// so the acting policy and the exported controller do not depend on the variant.
///
/// Imagination (agent/actor_critic.hpp) is PIGDreamer's Twisted Imagination
/// when `privileged`: the naive and the privileged RSSM each roll their own
/// prior with the same action; heads and critics read f^±; the actor reads f^-.
/// `nli` switches it to Nested Latent Imagination (PigNliVariant).
/// Frozen mode (finite-difference tests) freezes every draw (z^-, z^+, z*) and
/// holds the stop-gradient side of every KL, align included, at its stored
/// logits, as WorldModel documents.

#include <Eigen/Core>
#include <algorithm>
#include <memory>
#include <type_traits>

#include "pig/core/error.hpp"
#include "pig/kernels/gemm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/dist/mse.hpp"
#include "pig/dist/onehot_categorical.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/model/world_model.hpp"

namespace pig::model {

/// PIGDreamer (algo.md §7): privileged model, oracle alignment, heads on f^±, Twisted Imagination.
struct PigDreamerVariant {
  static constexpr bool privileged = true, oracle = true, decode_priv = true, nli = false;
  static constexpr bool full_obs = false, heads_priv = false;
};
/// PIG with Nested Latent Imagination instead of Twisted (algo.md §6-7, the
/// paper's "Comparison with NLI"): an embed head ê = MLP(sg f^+) learns
/// sg(e^-) in the world-model loss, and in imagination the naive state is the
/// posterior driven by ê of the next privileged prior state:
///     s^+_{k+1} = img_step^+(s^+_k, a_k);  ê_{k+1} = embed_head(f^+_{k+1})
///     s^-_{k+1} = posterior^-(img_step^-(s^-_k, a_k), ê_{k+1})
/// Heads and critics stay on f^± (as PIGDreamer); one actor (no exploration actor).
struct PigNliVariant {
  static constexpr bool privileged = true, oracle = true, decode_priv = true, nli = true;
  static constexpr bool full_obs = false, heads_priv = false;
};
/// PIG −No Rep (algo.md §7 ablations): no oracle and no align loss; the naive
/// decoders read f^- and reconstruct o and i (proposal where the paper is silent).
struct PigNoRepVariant {
  static constexpr bool privileged = true, oracle = false, decode_priv = true, nli = false;
  static constexpr bool full_obs = false, heads_priv = false;
};
/// Informed-Dreamer (algo.md §6): SafeDreamer whose decoder on f^- also
/// reconstructs i; no privileged model; heads, critics and actor on f^-.
struct InformedDreamerVariant {
  static constexpr bool privileged = false, oracle = false, decode_priv = true, nli = false;
  static constexpr bool full_obs = false, heads_priv = false;
};
/// Scaffolder (algo.md §6, §9): a "full" RSSM^+ on e^+ = [Enc^+_img(o); Enc^+(i)]
/// with its own decoders (o and i from f^+) and the reward, cost and continue
/// heads on f^+; the target model's decoders on f^- reconstruct o and i
/// (Informed-Dreamer's component); the embed head ê^- = MLP(sg f^+) learns
/// sg(e^-) and drives Nested Latent Imagination for the target actor, whose
/// critics read f^±. The exploration actor that imagines in RSSM^+ alone is
/// agent::Scaffolder's (agent/scaffolder.hpp).
struct ScaffolderVariant {
  static constexpr bool privileged = true, oracle = false, decode_priv = true, nli = true;
  static constexpr bool full_obs = true, heads_priv = true;
};
/// Distill (algo.md §6 leaves the scheme open; agent/distill.hpp documents the
/// one chosen): the teacher's model is PIGDreamer's privileged RSSM^+ on
/// e^+ = Enc^+(i) with Dec^+(f^+) → i and the reward, cost and continue heads
/// on f^+; the student's model is SafeDreamer's naive RSSM^- with Dec^-(f^-) → o
/// and no heads (its actor is distilled, not trained on returns).
struct DistillVariant {
  static constexpr bool privileged = true, oracle = false, decode_priv = false, nli = false;
  static constexpr bool full_obs = false, heads_priv = true;
};

/// Runtime knobs beyond WorldModelLossConfig (algo.md §7 A3, A5).
template <class S>
struct PrivilegedLossConfig : WorldModelLossConfig<S> {
  BalancedKlConfig<S> align{};  ///< 0.5 on KL[sg oracle‖post^-], 0.1 on KL[oracle‖sg post^-], free 1
  S align_scale = S(1);
  S priv_decoder_scale = S(1);  ///< both reconstructions of i
  S embed_scale = S(1);         ///< NLI's embed head (Scaffolder's scale 1)
};

namespace detail {
/// A component a variant does not have: an empty tensor set.
struct Absent {
  template <class Fn>
  void each(Fn&&) {}
};
}  // namespace detail

template <class Cfg, template <class, int> class CodecT, int PrivN, class Variant>
struct PrivilegedWorldModel {
  static_assert(!Variant::oracle || Variant::privileged, "the oracle posterior reads e^+: it needs the privileged model");
  static_assert(!Variant::nli || Variant::privileged, "nested imagination predicts e^- from f^+");
  static_assert(!(Variant::full_obs || Variant::heads_priv) || Variant::privileged,
                "the full model and heads on f^+ need the privileged model");
  using V = Variant;
  using S = typename Cfg::Scalar;
  using Scalar = S;
  using Base = WorldModel<Cfg, CodecT>;  // the SafeDreamer parts and shared helpers
  static constexpr int D = Cfg::deter;
  static constexpr int Hd = Cfg::hidden;
  static constexpr int SK = Cfg::stoch * Cfg::classes;
  static constexpr int F = D + SK;
  static constexpr int A = Cfg::action;
  static constexpr int B = Cfg::batch;
  static constexpr int T = Cfg::seq;
  static constexpr int BT = B * T;
  static constexpr int Bins = Cfg::bins;
  static constexpr int PrivSize = PrivN;
  using Codec = CodecT<Cfg, F>;
  static constexpr int E = Codec::embed;
  static constexpr int Obs = Codec::obs_size;
  using R = Rssm<Cfg, E>;
  using PCodec = VectorCodec<Cfg, PrivN, F>;  // Enc^+ and Dec^+
  static constexpr int EP = PCodec::embed;
  static constexpr int EPF = EP + (V::full_obs ? E : 0);  ///< e^+ (with the full model's image embedding)
  using RP = Rssm<Cfg, EPF>;
  using Dist = typename R::Dist;
  static constexpr int HF = V::privileged ? 2 * F : F;  ///< the critics' input (the imagined feature)
  static constexpr int HR = V::heads_priv ? F : HF;    ///< the reward/cost/continue heads' input rows of it
  static constexpr int HR0 = V::heads_priv ? F : 0;    ///< ... starting at this row
  using RewardHead = Head<S, HR, Bins, Cfg::units, Cfg::head_layers>;
  using ContHead = Head<S, HR, 1, Cfg::units, Cfg::head_layers>;
  using PrivDec = Head<S, F, PrivN, Cfg::vec_units, Cfg::vec_layers>;  // Dec^-_vec
  static constexpr int OIn = D + E + EPF;
  using OracleOut = nn::LinearNormSilu<S, OIn, Hd>;
  using OracleStats = nn::Dense<S, Hd, SK, true>;
  using EmbedHead = Head<S, F, E, Cfg::units, Cfg::head_layers>;  // NLI: ê^- from f^+
  using Two = TwoHot<S, Bins>;
  using LossConfig = PrivilegedLossConfig<S>;
  using Seq = RssmSequence<R, B, T>;
  using PSeq = RssmSequence<RP, B, T>;

  template <bool C, class X>
  using If = std::conditional_t<C, X, detail::Absent>;

  template <bool Grad>
  struct SetT {
    using Scalar = S;
    template <class L>
    using Of = std::conditional_t<Grad, typename L::Grads, typename L::Params>;
    Of<Codec> codec;  // Enc^- and Dec^- (image or sensor vector)
    Of<R> rssm;       // RSSM^- (naive, deployed)
    If<V::privileged, Of<PCodec>> pcodec;
    If<V::full_obs, Of<Codec>> fcodec;  // the full model's image encoder and decoder
    If<V::privileged, Of<RP>> prssm;
    If<V::oracle, Of<OracleOut>> oracle_out;
    If<V::oracle, Of<OracleStats>> oracle_stats;
    If<V::decode_priv, Of<PrivDec>> pdec;
    If<V::nli, Of<EmbedHead>> embed_head;
    Of<RewardHead> reward;
    Of<RewardHead> cost;
    Of<ContHead> cont;
    template <class Fn>
    void each(Fn&& f) {
      f("codec", codec);
      f("rssm", rssm);
      if constexpr (V::privileged) {
        f("pcodec", pcodec);
        f("prssm", prssm);
      }
      if constexpr (V::full_obs) f("fcodec", fcodec);
      if constexpr (V::oracle) {
        f("oracle_out", oracle_out);
        f("oracle_stats", oracle_stats);
      }
      if constexpr (V::decode_priv) f("pdec", pdec);
      if constexpr (V::nli) f("embed_head", embed_head);
      f("reward", reward);
      f("cost", cost);
      f("cont", cont);
    }
  };
  using Params = SetT<false>;
  using Grads = SetT<true>;

  struct PrivWork {  // the privileged model's activations
    using Scalar = S;
    typename PCodec::template EncWork<BT> enc;
    Tensor<S, EPF, BT> embed, dembed;  // [Enc^+(i); Enc^+_img(o) when full_obs]
    typename PSeq::Work seq;
    typename PCodec::template DecWork<BT> dec;
    Tensor<S, 1, BT> l_dec;
    If<V::full_obs, typename Codec::template EncWork<BT>> fenc;
    If<V::full_obs, typename Codec::template DecWork<BT>> fdec;
    If<V::full_obs, Tensor<S, 1, BT>> l_fdec;
    template <class Fn>
    void each(Fn&& f) {
      f("enc", enc);
      f("embed", embed);
      f("dembed", dembed);
      f("seq", seq);
      f("dec", dec);
      f("l_dec", l_dec);
      if constexpr (V::full_obs) {
        f("fenc", fenc);
        f("fdec", fdec);
        f("l_fdec", l_fdec);
      }
    }
  };
  struct OracleWork {  // the oracle posterior and the align loss
    using Scalar = S;
    Tensor<S, OIn, BT> in, din;
    typename OracleOut::template Cache<BT> out_c;
    typename OracleOut::template Workspace<BT> out_w;
    Tensor<S, Hd, BT> y, dy;
    Tensor<S, SK, BT> logits, logits0, sample, p0, pcur, dlogits;
    Tensor<S, F, BT> fstar, dfstar;  // f* = [h^-; z*]
    Tensor<S, 1, BT> l_align, l_align_kl, kl_a, kl_b;
    template <class Fn>
    void each(Fn&& f) {
      f("in", in);
      f("din", din);
      f("out_c", out_c);
      f("out_w", out_w);
      f("y", y);
      f("dy", dy);
      f("logits", logits);
      f("logits0", logits0);
      f("sample", sample);
      f("p0", p0);
      f("pcur", pcur);
      f("dlogits", dlogits);
      f("fstar", fstar);
      f("dfstar", dfstar);
      f("l_align", l_align);
      f("l_align_kl", l_align_kl);
      f("kl_a", kl_a);
      f("kl_b", kl_b);
    }
  };
  struct PrivDecWork {  // Dec^-_vec
    using Scalar = S;
    typename PrivDec::template Cache<BT> c;
    typename PrivDec::template Workspace<BT> w;
    Tensor<S, PrivN, BT> pred, dpred;
    Tensor<S, 1, BT> loss;
    template <class Fn>
    void each(Fn&& f) {
      f("c", c);
      f("w", w);
      f("pred", pred);
      f("dpred", dpred);
      f("loss", loss);
    }
  };

  struct EmbedWork {  // NLI's embed head on sg(f^+), target sg(e^-)
    using Scalar = S;
    typename EmbedHead::template Cache<BT> c;
    typename EmbedHead::template Workspace<BT> w;
    Tensor<S, F, BT> in;      // sg(f^+): a constant copy (frozen mode keeps the stored one)
    Tensor<S, E, BT> target;  // sg(e^-), likewise
    Tensor<S, E, BT> pred, dpred;
    Tensor<S, 1, BT> loss;
    template <class Fn>
    void each(Fn&& f) {
      f("c", c);
      f("w", w);
      f("in", in);
      f("target", target);
      f("pred", pred);
      f("dpred", dpred);
      f("loss", loss);
    }
  };

  struct Work {
    using Scalar = S;
    Tensor<S, Obs, BT> obs;
    Tensor<S, PrivN, BT> priv;    // i_t as stored (the vector codecs symlog it)
    Tensor<S, A, BT> act_prev;
    Tensor<S, 1, BT> reward, cost, cont, first;
    typename Codec::template EncWork<BT> enc;
    Tensor<S, E, BT> embed, dembed;
    typename Seq::Work seq;
    If<V::privileged, PrivWork> pw;
    If<V::oracle, OracleWork> ow;
    If<V::decode_priv, PrivDecWork> pdw;
    If<V::nli, EmbedWork> ew;
    Tensor<S, HF, BT> feat, dfeat;  // the heads' input [f^-; f^+] (or f^-)
    typename RewardHead::template Cache<BT> rew_c, cost_c;
    typename ContHead::template Cache<BT> cont_c;
    Tensor<S, Bins, BT> rew_logits, cost_logits;
    Tensor<S, 1, BT> cont_logit;
    typename Codec::template DecWork<BT> dec;
    Tensor<S, 1, BT> l_dec, l_rew, l_cost, l_cont, w_cost;
    Tensor<S, Bins, BT> dlogits;
    Tensor<S, 1, BT> dcont;
    typename RewardHead::template Workspace<BT> head_w;
    typename ContHead::template Workspace<BT> cont_w;
    bool frozen = false;
    template <class Fn>
    void each(Fn&& f) {
      f("obs", obs);
      f("priv", priv);
      f("act_prev", act_prev);
      f("reward", reward);
      f("cost", cost);
      f("cont", cont);
      f("first", first);
      f("enc", enc);
      f("embed", embed);
      f("dembed", dembed);
      f("seq", seq);
      if constexpr (V::privileged) f("pw", pw);
      if constexpr (V::oracle) f("ow", ow);
      if constexpr (V::decode_priv) f("pdw", pdw);
      if constexpr (V::nli) f("ew", ew);
      f("feat", feat);
      f("dfeat", dfeat);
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
      f("dlogits", dlogits);
      f("dcont", dcont);
      f("head_w", head_w);
      f("cont_w", cont_w);
    }
  };

  static std::unique_ptr<Bound<Work>> make_work() {
    warm_up_gemm<S>();
    return std::make_unique<Bound<Work>>();
  }
  static const Tensor<S, HF, BT>& features(const Work& w) { return w.feat; }
  /// The rows of the feature the reward, cost and continue heads read.
  template <class FF>
  static auto heads_in(FF&& feat) {
    return feat.template middleRows<HR>(HR0);
  }

  /// As WorldModel::init; the privileged parts like their naive counterparts,
  /// the oracle like the posterior layers (algo.md §7 A4), Dec^-_vec like a
  /// vector decoder.
  static void init(Params& p, Rng& rng) {
    Codec::init(p.codec, rng);
    R::init(p.rssm, rng);
    if constexpr (V::privileged) {
      PCodec::init(p.pcodec, rng);
      RP::init(p.prssm, rng);
    }
    if constexpr (V::full_obs) Codec::init(p.fcodec, rng);
    if constexpr (V::oracle) {
      OracleOut::init(p.oracle_out, rng);
      OracleStats::init_output(p.oracle_stats, rng, 1.0);
    }
    if constexpr (V::decode_priv) PrivDec::init(p.pdec, rng, 1.0);
    if constexpr (V::nli) EmbedHead::init(p.embed_head, rng, 1.0);
    RewardHead::init(p.reward, rng, 0.0);
    RewardHead::init(p.cost, rng, 1.0);
    ContHead::init(p.cont, rng, 1.0);
  }

  template <class RB>
  static void load(const RB& rb, Work& w) {
    static_assert(RB::spec::priv_size == PrivN, "PrivilegedWorldModel::load: the replay's privileged size differs.");
    Codec::load(rb, w.obs);
    for (int j = 0; j < BT; ++j)
      for (int r = 0; r < PrivN; ++r)
        w.priv(r, j) = S(rb.priv[static_cast<std::size_t>(j) * PrivN + static_cast<std::size_t>(r)]);
    Base::load_common(rb, w);
  }

  /// The naive decoders' input: f* with the oracle, else f^-.
  static auto dec_in(Work& w) {
    if constexpr (V::oracle)
      return w.ow.fstar.map();
    else
      return w.seq.feat.map();
  }

  static WorldModelMetrics loss(const Params& p, const LossConfig& cfg, Rng& rng, Work& w) {
    Codec::encode(p.codec, w.obs.map(), w.embed.map(), w.enc);
    const double entropy_sum =
        Seq::forward(p.rssm, cfg.kl, w.embed.map(), w.act_prev.map(), w.first.map(), rng, w.frozen, w.seq);
    w.feat.map().template topRows<F>() = w.seq.feat.map();
    if constexpr (V::privileged) {
      PCodec::encode(p.pcodec, w.priv.map(), w.pw.embed.map().template topRows<EP>(), w.pw.enc);
      if constexpr (V::full_obs)
        Codec::encode(p.fcodec, w.obs.map(), w.pw.embed.map().template bottomRows<E>(), w.pw.fenc);
      PSeq::forward(p.prssm, cfg.kl, w.pw.embed.map(), w.act_prev.map(), w.first.map(), rng, w.frozen, w.pw.seq);
      w.feat.map().template bottomRows<F>() = w.pw.seq.feat.map();
    }
    if constexpr (V::oracle) oracle_forward(p, cfg, rng, w);
    Base::template heads_loss<RewardHead, ContHead>(p, cfg, heads_in(w.feat.map()), w);
    Codec::decode_loss(p.codec, dec_in(w), w.obs.map(), w.l_dec.map(), w.dec);
    if constexpr (V::decode_priv) {
      PrivDec::forward(p.pdec, dec_in(w), w.pdw.pred.map(), w.pdw.c);
      SymlogMse::loss(w.pdw.pred.map(), w.priv.map(), w.pdw.loss.map());
    }
    if constexpr (V::privileged) PCodec::decode_loss(p.pcodec, w.pw.seq.feat.map(), w.priv.map(), w.pw.l_dec.map(), w.pw.dec);
    if constexpr (V::full_obs)
      Codec::decode_loss(p.fcodec, w.pw.seq.feat.map(), w.obs.map(), w.pw.l_fdec.map(), w.pw.fdec);
    if constexpr (V::nli) {
      // Both sides are stop-gradient: the head learns to predict e^- from f^+
      // and trains nothing else (Scaffolder's embed head, algo.md §6).
      if (!w.frozen) {
        w.ew.in.map() = w.pw.seq.feat.map();
        w.ew.target.map() = w.embed.map();
      }
      EmbedHead::forward(p.embed_head, w.ew.in.map(), w.ew.pred.map(), w.ew.c);
      Mse::loss(w.ew.pred.map(), w.ew.target.map(), w.ew.loss.map());
    }

    WorldModelMetrics m = Base::base_metrics(cfg, w, entropy_sum);
    const double n = BT;
    auto mean = [n](const auto& t) { return t.map().template cast<double>().sum() / n; };
    if constexpr (V::decode_priv) {
      m.naive_priv_decoder = mean(w.pdw.loss);
      m.loss += cfg.priv_decoder_scale * m.naive_priv_decoder;
    }
    if constexpr (V::privileged) {
      m.priv_kl = mean(w.pw.seq.l_kl);
      m.priv_kl_loss = mean(w.pw.seq.l_klloss);
      m.priv_decoder = mean(w.pw.l_dec);
      m.loss += m.priv_kl_loss + cfg.priv_decoder_scale * m.priv_decoder;
    }
    if constexpr (V::full_obs) {
      m.full_decoder = mean(w.pw.l_fdec);
      m.loss += cfg.decoder_scale * m.full_decoder;
    }
    if constexpr (V::nli) {
      m.embed_pred = mean(w.ew.loss);
      m.loss += cfg.embed_scale * m.embed_pred;
    }
    if constexpr (V::oracle) {
      m.align_kl = mean(w.ow.l_align_kl);
      m.align = mean(w.ow.l_align);
      m.loss += cfg.align_scale * m.align;
    }
    return m;
  }

  static void backward(const Params& p, const LossConfig& cfg, Work& w, Grads& g) {
    const S inv = S(1) / S(BT);
    using RowBT = Eigen::Matrix<S, 1, BT>;
    w.dfeat.map().setZero();
    Base::template heads_backward<RewardHead, ContHead>(p, cfg, heads_in(w.feat.map()), w,
                                                        heads_in(w.dfeat.map()), g);
    w.seq.dfeat.map() = w.dfeat.map().template topRows<F>();
    if constexpr (V::privileged) w.pw.seq.dfeat.map() = w.dfeat.map().template bottomRows<F>();
    // Naive decoders: into f* (then the oracle) or straight into f^-.
    auto ddec = [&]() {
      if constexpr (V::oracle) {
        w.ow.dfstar.map().setZero();
        return w.ow.dfstar.map();
      } else {
        return w.seq.dfeat.map();
      }
    }();
    Codec::decode_backward(p.codec, dec_in(w), w.obs.map(), w.dec, RowBT::Constant(inv * cfg.decoder_scale), ddec,
                           g.codec);
    if constexpr (V::decode_priv) {
      w.pdw.dpred.map().setZero();
      SymlogMse::backward(w.pdw.pred.map(), w.priv.map(), RowBT::Constant(inv * cfg.priv_decoder_scale),
                          w.pdw.dpred.map());
      PrivDec::backward(p.pdec, w.pdw.c, w.pdw.w, dec_in(w), w.pdw.pred.map(), w.pdw.dpred.map(), ddec, g.pdec);
    }
    w.seq.dpost_extra.map().setZero();
    w.dembed.map().setZero();
    if constexpr (V::privileged) {
      PCodec::decode_backward(p.pcodec, w.pw.seq.feat.map(), w.priv.map(), w.pw.dec,
                              RowBT::Constant(inv * cfg.priv_decoder_scale), w.pw.seq.dfeat.map(), g.pcodec);
      w.pw.dembed.map().setZero();
    }
    if constexpr (V::full_obs)
      Codec::decode_backward(p.fcodec, w.pw.seq.feat.map(), w.obs.map(), w.pw.fdec,
                             RowBT::Constant(inv * cfg.decoder_scale), w.pw.seq.dfeat.map(), g.fcodec);
    if constexpr (V::oracle) oracle_backward(p, cfg, w, g);
    if constexpr (V::nli) {
      w.ew.dpred.map().setZero();
      Mse::backward(w.ew.pred.map(), w.ew.target.map(), RowBT::Constant(inv * cfg.embed_scale), w.ew.dpred.map());
      EmbedHead::backward(p.embed_head, w.ew.c, w.ew.w, w.ew.in.map(), w.ew.pred.map(), w.ew.dpred.map(),
                          nn::skip, g.embed_head);
    }
    Seq::backward(p.rssm, cfg.kl, inv, w.first.map(), w.seq, w.dembed.map(), g.rssm);
    if constexpr (V::privileged) {
      w.pw.seq.dpost_extra.map().setZero();
      PSeq::backward(p.prssm, cfg.kl, inv, w.first.map(), w.pw.seq, w.pw.dembed.map(), g.prssm);
      PCodec::encode_backward(p.pcodec, w.priv.map(), w.pw.enc, w.pw.embed.map().template topRows<EP>(),
                              w.pw.dembed.map().template topRows<EP>(), g.pcodec);
    }
    if constexpr (V::full_obs)
      Codec::encode_backward(p.fcodec, w.obs.map(), w.pw.fenc, w.pw.embed.map().template bottomRows<E>(),
                             w.pw.dembed.map().template bottomRows<E>(), g.fcodec);
    Codec::encode_backward(p.codec, w.obs.map(), w.enc, w.embed.map(), w.dembed.map(), g.codec);
  }

  // Twisted Imagination (algo.md §7): the feature is [f^-; f^+]; each RSSM
  // rolls its own prior with the same action. Without the privileged model
  // it is SafeDreamer's imagination on f^-.
  template <int N>
  struct NliCache {  // the naive posterior step of nested imagination
    using Scalar = S;
    typename EmbedHead::template Cache<N> ec;
    Tensor<S, E, N> ehat, dehat;
    typename R::template ImgCache<N> img;
    typename R::template ObsCache<N> post;
    Tensor<S, SK, N> zs, zp0;
    template <class Fn>
    void each(Fn&& f) {
      f("ec", ec);
      f("ehat", ehat);
      f("dehat", dehat);
      f("img", img);
      f("post", post);
      f("zs", zs);
      f("zp0", zp0);
    }
  };
  template <int N>
  struct ImagCache {
    using Scalar = S;
    std::conditional_t<V::nli, detail::Absent, typename Imagine<R, N>::Cache> naive;
    If<V::nli, NliCache<N>> nli;
    If<V::privileged, typename Imagine<RP, N>::Cache> priv;
    template <class Fn>
    void each(Fn&& f) {
      if constexpr (V::nli)
        f("nli", nli);
      else
        f("naive", naive);
      if constexpr (V::privileged) f("priv", priv);
    }
  };
  template <int N>
  struct ImagWork {
    using Scalar = S;
    typename Imagine<R, N>::Work naive;
    If<V::privileged, typename Imagine<RP, N>::Work> priv;
    If<V::nli, typename EmbedHead::template Workspace<N>> ew;
    template <class Fn>
    void each(Fn&& f) {
      f("naive", naive);
      if constexpr (V::privileged) f("priv", priv);
      if constexpr (V::nli) f("ew", ew);
    }
  };
  template <int N, class FK, class AK, class FN>
  static void imag_step(const Params& p, const Eigen::MatrixBase<FK>& fk, const Eigen::MatrixBase<AK>& a,
                        ImagCache<N>& c, const Eigen::MatrixBase<FN>& fn_, Rng& rng, bool frozen, ImagWork<N>& w) {
    auto fn = out(fn_);
    if constexpr (V::privileged)
      Imagine<RP, N>::step(p.prssm, fk.template bottomRows<F>(), a, c.priv, fn.template bottomRows<F>(), rng, frozen,
                           w.priv);
    if constexpr (V::nli) {
      auto& n = c.nli;
      EmbedHead::forward(p.embed_head, fn.template bottomRows<F>(), n.ehat.map(), n.ec);
      R::img_step(p.rssm, fk.template topRows<D>(), fk.template middleRows<SK>(D), a, n.img);
      R::posterior(p.rssm, n.img.h.map(), n.ehat.map(), n.post);
      fn.template topRows<D>() = n.img.h.map();
      if (!frozen) {
        Dist::sample(n.post.post.map(), rng, n.zs.map());
        Dist::probs(n.post.post.map(), n.zp0.map());
        fn.template middleRows<SK>(D) = n.zs.map();
      } else {
        Dist::probs(n.post.post.map(), w.naive.pcur.map());
        fn.template middleRows<SK>(D) = n.zs.map() + w.naive.pcur.map() - n.zp0.map();
      }
    } else {
      Imagine<R, N>::step(p.rssm, fk.template topRows<F>(), a, c.naive, fn.template topRows<F>(), rng, frozen,
                          w.naive);
    }
  }
  template <int N, class FK, class FN, class DFN, class DFK, class DA>
  static void imag_step_backward(const Params& p, ImagCache<N>& c, ImagWork<N>& w, const Eigen::MatrixBase<FK>& fk,
                                 const Eigen::MatrixBase<FN>& fn, const Eigen::MatrixBase<DFN>& dfn_,
                                 const Eigen::MatrixBase<DFK>& dfk_, const Eigen::MatrixBase<DA>& da) {
    auto dfk = out(dfk_);
    auto dfn = out(dfn_);
    if constexpr (V::nli) {
      // Naive posterior step first: its ê gradient reaches f^+_{k+1} through
      // the embed head and must be in dfn before the privileged step's backward.
      auto& n = c.nli;
      auto& ws = w.naive;
      ws.dprior.map().setZero();
      Dist::sample_backward(n.post.post.map(), dfn.template middleRows<SK>(D), ws.dprior.map());
      ws.dh.map() = dfn.template topRows<D>();
      n.dehat.map().setZero();
      R::posterior_backward(p.rssm, n.post, ws.rw, ws.dprior.map(), ws.dh.map(), n.dehat.map(), nn::skip);
      EmbedHead::backward(p.embed_head, n.ec, w.ew, fn.template bottomRows<F>(), n.ehat.map(), n.dehat.map(),
                          dfn.template bottomRows<F>(), nn::skip);
      ws.dprior.map().setZero();  // the naive prior is not used in nested imagination
      R::img_step_backward(p.rssm, n.img, ws.rw, fk.template topRows<D>(), ws.dh.map(), ws.dprior.map(),
                           dfk.template topRows<D>(), dfk.template middleRows<SK>(D), da, nn::skip);
    } else {
      Imagine<R, N>::step_backward(p.rssm, c.naive, w.naive, fk.template topRows<F>(), dfn.template topRows<F>(),
                                   dfk.template topRows<F>(), da);
    }
    if constexpr (V::privileged)
      Imagine<RP, N>::step_backward(p.prssm, c.priv, w.priv, fk.template bottomRows<F>(), dfn.template bottomRows<F>(),
                                    dfk.template bottomRows<F>(), da);
  }

 private:
  static void oracle_forward(const Params& p, const LossConfig& cfg, Rng& rng, Work& w) {
    auto& o = w.ow;
    // The oracle reads h^-_t of the naive recurrence and both embeddings; it
    // is not part of the recurrence, so it runs over all B·T columns at once.
    o.in.map().template topRows<D>() = w.seq.feat.map().template topRows<D>();
    o.in.map().template middleRows<E>(D) = w.embed.map();
    o.in.map().template bottomRows<EPF>() = w.pw.embed.map();
    OracleOut::forward(p.oracle_out, o.in.map(), o.y.map(), o.out_c);
    OracleStats::forward(p.oracle_stats, o.y.map(), o.logits.map());
    o.fstar.map().template topRows<D>() = w.seq.feat.map().template topRows<D>();
    if (!w.frozen) {
      Dist::sample(o.logits.map(), rng, o.sample.map());
      Dist::probs(o.logits.map(), o.p0.map());
      o.fstar.map().template bottomRows<SK>() = o.sample.map();
      o.logits0.map() = o.logits.map();
      // Eq. (L_align): the oracle is the target (post side), the naive posterior the predictor.
      Dist::balanced_kl(cfg.align, o.logits.map(), w.seq.post_logits.map(), o.l_align.map(), o.l_align_kl.map());
    } else {
      Dist::probs(o.logits.map(), o.pcur.map());
      o.fstar.map().template bottomRows<SK>() = o.sample.map() + o.pcur.map() - o.p0.map();
      Dist::kl(o.logits0.map(), w.seq.post_logits.map(), o.kl_a.map());  // sg oracle: trains post^-
      Dist::kl(o.logits.map(), w.seq.post0.map(), o.kl_b.map());         // sg post^-: trains the oracle
      for (int j = 0; j < BT; ++j)
        o.l_align(0, j) = cfg.align.dyn_scale * std::max(cfg.align.free, o.kl_a(0, j)) +
                          cfg.align.rep_scale * std::max(cfg.align.free, o.kl_b(0, j));
      Dist::kl(o.logits.map(), w.seq.post_logits.map(), o.l_align_kl.map());
    }
  }

  static void oracle_backward(const Params& p, const LossConfig& cfg, Work& w, Grads& g) {
    auto& o = w.ow;
    const S inv = S(1) / S(BT);
    using RowBT = Eigen::Matrix<S, 1, BT>;
    o.dlogits.map().setZero();
    Dist::sample_backward(o.logits.map(), o.dfstar.map().template bottomRows<SK>(), o.dlogits.map());
    w.seq.dfeat.map().template topRows<D>() += o.dfstar.map().template topRows<D>();
    Dist::balanced_kl_backward(cfg.align, o.logits.map(), w.seq.post_logits.map(),
                               RowBT::Constant(inv * cfg.align_scale), o.dlogits.map(), w.seq.dpost_extra.map());
    o.dy.map().setZero();
    OracleStats::backward(p.oracle_stats, o.y.map(), o.dlogits.map(), o.dy.map(), g.oracle_stats);
    o.din.map().setZero();
    OracleOut::backward(p.oracle_out, o.out_c, o.out_w, o.in.map(), o.y.map(), o.dy.map(), o.din.map(), g.oracle_out);
    w.seq.dfeat.map().template topRows<D>() += o.din.map().template topRows<D>();
    w.dembed.map() += o.din.map().template middleRows<E>(D);
    w.pw.dembed.map() += o.din.map().template bottomRows<EPF>();
  }
};

}  // namespace pig::model
