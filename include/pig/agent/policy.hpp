// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Policy: acting with a trained world model and actor, W environments at a
/// time (W = 1 for a controller). Per call, for each environment column:
///
///     if is_first: (h, z) = initial state, a_prev = 0
///     e  = Enc(o)
///     h' = img_step(h, z, a_prev);  z' ~ posterior(h', e)   (the naive posterior;
///                                                          no prior logits)
///     a  ~ π(·|[h'; z'])   (sampled, as SafeDreamer does in training and eval;
///                           mode() for a deterministic controller)
///     a_env = clip(a, −1, 1);  a_prev ← a_env
///
/// Only the encoder, the RSSM and the actor run; nothing else of the training
/// graph is touched. All state and scratch are members built at construction:
/// act() allocates nothing.
///
/// Wt = nn::Weights::Bf16 runs the dense layers of the step (img_in, GRU,
/// posterior, actor) on bf16 copies of their weights made by freeze()
/// (nn/bf16_layers.hpp): half the bytes a batch-1 step streams from memory;
/// activations and sums stay float, and the encoder keeps its float kernels.
/// The actions then differ from the float policy's by the weights' rounding
/// (tests/model/test_image_controller.cpp bounds how much), and a bf16
/// controller (deploy/controller.hpp) gives a bf16 policy's actions bit for bit.
/// Wt = nn::Weights::Bf16Conv also runs the image encoder's convolutions as
/// bf16 dot products (nn/bf16_encoder.hpp), their image side rounded to bf16
/// as well: the encoder is most of a step and bound by arithmetic, which
/// VDPBF16PS doubles; freeze() packs its bf16 kernels instead of the float ones.

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <memory>
#include <type_traits>

#include "pig/core/error.hpp"
#include "pig/kernels/gemm.hpp"
#include "pig/core/math.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/dist/normal_head.hpp"
#include "pig/nn/bf16_encoder.hpp"
#include "pig/nn/bf16_layers.hpp"

namespace pig::agent {

namespace detail {

/// The first half of a control step, shared by Policy and ExplorePolicy
/// (agent/scaffolder.hpp): the learned initial state for the columns that
/// start an episode (a_prev = 0), then h' = img_step(h, z, a_prev) into w.img
/// (its deterministic part, Rssm::deter_step: z' comes from the posterior, so
/// the prior logits are not computed). It needs no observation and draws
/// nothing from the RNG.
/// K: void for the float weights, R::Bf16 for the copies in *k.
template <class R, class K, class Work>
void prior_step_with(const typename R::Params& rssm, const K* k, const bool* is_first, Work& w) {
  constexpr int W = std::remove_reference_t<decltype(w.h)>::cols;
  bool any_first = false;
  for (int c = 0; c < W; ++c) any_first = any_first || is_first[c];
  if (any_first) {
    R::initial(rssm, w.init);
    for (int c = 0; c < W; ++c)
      if (is_first[c]) {
        w.h.map().col(c) = w.init.h0.map().col(0);
        w.z.map().col(c) = w.init.z0.map().col(0);
        w.a_prev.map().col(c).setZero();
      }
  }
  if constexpr (std::is_void_v<K>)
    R::deter_step(rssm, w.h.map(), w.z.map(), w.a_prev.map(), w.img);
  else
    R::deter_step(rssm, *k, w.h.map(), w.z.map(), w.a_prev.map(), w.img);
}
template <class R, class Work>
void prior_step(const typename R::Params& rssm, const bool* is_first, Work& w) {
  prior_step_with<R, void>(rssm, nullptr, is_first, w);
}

/// The second half of a control step, shared by Policy and ExplorePolicy
/// (agent/scaffolder.hpp) once img_step and the posterior have filled w.img and
/// w.post: draw z' (or take its mode), carry h', form the actor's input [h'; z'],
/// draw the action (or take its mode) and keep its clipped value as a_prev, which
/// is also what the environment executes. ka: the actor's bf16 copies
/// (nn/bf16_layers.hpp), or none for its float weights.
template <class Dist, class Actor, class Normal, class Work, class KA = void>
void act_from_posterior(const typename Actor::Params& actor, Work& w, Rng& rng, bool sample,
                        const KA* ka = nullptr) {
  using S = typename Work::Scalar;
  constexpr int D = std::remove_reference_t<decltype(w.h)>::rows;
  constexpr int SK = std::remove_reference_t<decltype(w.z)>::rows;
  if (sample)
    Dist::sample(w.post.post.map(), rng, w.z.map());
  else
    Dist::mode(w.post.post.map(), w.z.map());
  w.h.map() = w.img.h.map();
  w.feat.map().template topRows<D>() = w.h.map();
  w.feat.map().template bottomRows<SK>() = w.z.map();
  if constexpr (std::is_void_v<KA>)
    Actor::forward(actor, w.feat.map(), w.actor_out.map(), w.actor_c);
  else
    nn::Bf16Packed<Actor>::forward(actor, *ka, w.feat.map(), w.actor_out.map(), w.actor_c);
  if (sample)
    Normal::forward(w.actor_out.map(), rng, w.normal, w.action.map());
  else
    Normal::mode(w.actor_out.map(), w.action.map());
  w.a_prev.map() = w.action.map().cwiseMax(S(-1)).cwiseMin(S(1));
}

}  // namespace detail

template <class WM, class Actor, int W = 1, nn::Weights Wt = nn::Weights::Float>
class Policy {
 public:
  static constexpr bool bf16 = Wt != nn::Weights::Float;  ///< the dense layers on bf16 copies
  static constexpr bool conv_bf16 = Wt == nn::Weights::Bf16Conv;  ///< and the encoder's convolutions
  using S = typename WM::S;
  static constexpr int D = WM::D, SK = WM::SK, F = WM::F, A = WM::A, E = WM::E, Obs = WM::Obs;
  using R = typename WM::R;
  using Codec = typename WM::Codec;
  using ConvBf16 = nn::Bf16ConvEncoder<typename Codec::Enc>;
  static_assert(!conv_bf16 || ConvBf16::applies,
                "Policy: Weights::Bf16Conv needs a float image encoder; a vector observation's policy takes Bf16.");
  using Normal = NormalHead<S, A, W>;

  struct Work {
    using Scalar = S;
    Tensor<S, Obs, W> obs;  // (Obs, W) preprocessed observation
    typename Codec::template EncWork<W> enc;
    Tensor<S, E, W> embed;
    typename R::InitCache init;
    Tensor<S, D, W> h;        // recurrent state carried between calls
    Tensor<S, SK, W> z;
    Tensor<S, A, W> a_prev;   // last executed (clipped) action
    typename R::template ImgCache<W> img;
    typename R::template ObsCache<W> post;
    Tensor<S, F, W> feat;
    typename Actor::template Cache<W> actor_c;
    Tensor<S, 2 * A, W> actor_out;
    typename Normal::Cache normal;
    Tensor<S, A, W> action;
    template <class Fn>
    void each(Fn&& f) {
      f("obs", obs);
      f("enc", enc);
      f("embed", embed);
      f("init", init);
      f("h", h);
      f("z", z);
      f("a_prev", a_prev);
      f("img", img);
      f("post", post);
      f("feat", feat);
      f("actor_c", actor_c);
      f("actor_out", actor_out);
      f("normal", normal);
      f("action", action);
    }
  };

  /// A Bf16 policy's copies of the RSSM's and the actor's weight matrices.
  struct Bf16Kernels {
    typename R::Bf16 rssm;
    typename nn::Bf16Packed<Actor>::Data actor;
    // The encoder's bf16 kernels: Bf16Conv only (an empty struct for Bf16).
    typename std::conditional_t<conv_bf16, ConvBf16, nn::Bf16ConvEncoder<void>>::Data conv;
  };

  Policy() : work_(std::make_unique<Bound<Work>>()) {
    if constexpr (bf16) kernels_ = std::make_unique<Bf16Kernels>();
    warm_up_gemm<S>();
  }

  /// Preprocessed observations of the W environments, (Obs x W), to fill before act().
  auto obs() { return work_->set.obs.map(); }

  /// One control step. is_first[w] starts environment w from the initial
  /// state. Writes clipped actions (A x W, column-major) into `actions`.
  /// `sample`: draw from the Normal (training, SafeDreamer eval) or take its mode.
  void act(const typename WM::Params& wm, const typename Actor::Params& actor, const bool* is_first, Rng& rng,
           bool sample, float* actions) {
    act(wm.codec.enc, wm.rssm, actor, is_first, rng, sample, actions);
  }

  /// The same step from the deployed parts alone: the encoder's parameters,
  /// the (naive) RSSM and the actor (deploy/controller.hpp).
  void act(const typename Codec::Enc::Params& enc, const typename R::Params& rssm,
           const typename Actor::Params& actor, const bool* is_first, Rng& rng, bool sample, float* actions) {
    if constexpr (bf16) {
      freeze(enc, rssm, actor);  // the copies are made per call, like the encoder's packing
      prepare(rssm, is_first);
      act_frozen(enc, rssm, actor, rng, sample, actions);
    } else {
      prepare(rssm, is_first);
      act_prepared(enc, rssm, actor, rng, sample, actions);
    }
  }

  /// act() for an owner whose parameters change rarely (the agents: once per
  /// update): the encoder's kernels are packed on the first call after
  /// parameters_changed() (or after a call that packed other kernels into
  /// this workspace), and reused by every later call.
  void act_packed_once(const typename WM::Params& wm, const typename Actor::Params& actor, const bool* is_first,
                       Rng& rng, bool sample, float* actions) {
    if (!packed_) {
      freeze(wm.codec.enc, wm.rssm, actor);
      packed_ = true;
    }
    act_frozen(wm, actor, is_first, rng, sample, actions);
  }
  /// The parameters act_packed_once reads may have changed: its next call packs again.
  void parameters_changed() { packed_ = false; }

  /// The first half of act(), which needs no observation (detail::prior_step).
  /// It draws nothing from the RNG, so running it early (a controller does so
  /// between frames) changes no result.
  /// A Bf16 policy runs it on the copies of its last freeze().
  void prepare(const typename R::Params& rssm, const bool* is_first) {
    if constexpr (bf16) {
      PIG_CHECK(dense_packed_, "Policy::prepare: a bf16 policy steps on the copies freeze() makes; call freeze first");
      detail::prior_step_with<R>(rssm, &kernels_->rssm, is_first, work_->set);
    } else {
      detail::prior_step<R>(rssm, is_first, work_->set);
    }
  }

  /// The second half, after prepare() on the same state: encode obs(), the
  /// posterior on h', the actor. Each prepare() serves one act_prepared().
  void act_prepared(const typename Codec::Enc::Params& enc, const typename R::Params& rssm,
                    const typename Actor::Params& actor, Rng& rng, bool sample, float* actions) {
    static_assert(!bf16, "Policy::act_prepared: a bf16 policy steps on frozen copies: freeze, prepare, act_frozen");
    packed_ = false;  // packs enc's kernels into the workspace, over any frozen ones
    act_after_prior<false>(enc, rssm, actor, rng, sample, actions);
  }

  /// Packs the encoder's kernels into the workspace for act_frozen. Call again
  /// whenever enc changes: act_frozen reads the packed copy, not enc's kernels.
  /// A Bf16 policy's dense copies are left as they are: freeze() makes both.
  void freeze_encoder(const typename Codec::Enc::Params& enc) {
    if constexpr (conv_bf16)
      ConvBf16::pack(enc, kernels_->conv, work_->set.enc.ws);
    else
      Codec::prepare_enc(enc, work_->set.enc);
    packed_ = false;  // any encoder's kernels: act_packed_once packs its own
  }

  /// Everything a frozen step reads that is packed: the encoder's kernels
  /// and, for a Bf16 policy, the bf16 copies of the RSSM's and the actor's
  /// matrices. Call again whenever the parameters change.
  void freeze(const typename Codec::Enc::Params& enc, const typename R::Params& rssm,
              const typename Actor::Params& actor) {
    freeze_encoder(enc);
    if constexpr (bf16) {
      R::pack_bf16(rssm, kernels_->rssm);
      nn::Bf16Packed<Actor>::pack(actor, kernels_->actor);
      dense_packed_ = true;
    }
  }

  /// freeze_encoder for the encoder of a whole world model; act_packed_once
  /// takes these kernels as its own until parameters_changed().
  void freeze_encoder(const typename WM::Params& wm) {
    static_assert(!bf16, "Policy::freeze_encoder(wm): a bf16 policy also packs its dense weights: freeze(enc, rssm, actor)");
    freeze_encoder(wm.codec.enc);
    packed_ = true;
  }

  /// act_prepared with the encoder kernels packed by the last freeze_encoder
  /// or freeze (enc must be the parameters frozen then): the same actions
  /// without the per-call packing, for a policy whose parameters are fixed.
  /// A Bf16 policy also reads the bf16 copies of its last freeze.
  void act_frozen(const typename Codec::Enc::Params& enc, const typename R::Params& rssm,
                  const typename Actor::Params& actor, Rng& rng, bool sample, float* actions) {
    act_after_prior<true>(enc, rssm, actor, rng, sample, actions);
  }

  /// act() with the encoder kernels packed by the last freeze_encoder(wm):
  /// act_packed_once's step once the kernels are packed.
  void act_frozen(const typename WM::Params& wm, const typename Actor::Params& actor, const bool* is_first,
                  Rng& rng, bool sample, float* actions) {
    prepare(wm.rssm, is_first);
    act_frozen(wm.codec.enc, wm.rssm, actor, rng, sample, actions);
  }

  /// The recurrent state (for inspection and checkpoints of a running controller).
  const Work& work() const { return work_->set; }
  Work& work() { return work_->set; }

 private:
  /// Encoder (its kernels packed now, or by the last freeze_encoder when
  /// Frozen), posterior on h', actor.
  template <bool Frozen>
  void act_after_prior(const typename Codec::Enc::Params& enc, const typename R::Params& rssm,
                       const typename Actor::Params& actor, Rng& rng, bool sample, float* actions) {
    Work& w = work_->set;
    PIG_CHECK(all_finite(w.obs.map()), "Policy::act: the observation holds NaN or Inf");
    if constexpr (conv_bf16) {
      static_assert(Frozen, "a Bf16Conv policy encodes with the kernels of its last freeze");
      // The bf16 dot-product kernel the dispatch table picks for this CPU.
      ConvBf16::forward(enc, kernels_->conv, w.obs.map(), w.embed.map(), w.enc.ws, dispatch::bf16_dot_kernel());
    } else if constexpr (Frozen)
      Codec::encode_enc_prepared(enc, w.obs.map(), w.embed.map(), w.enc);
    else
      Codec::encode_enc(enc, w.obs.map(), w.embed.map(), w.enc);
    if constexpr (bf16) {
      PIG_CHECK(dense_packed_, "Policy::act_frozen: a bf16 policy steps on the copies freeze() makes; call freeze first");
      R::posterior(rssm, kernels_->rssm, w.img.h.map(), w.embed.map(), w.post);
      detail::act_from_posterior<typename R::Dist, Actor, Normal>(actor, w, rng, sample, &kernels_->actor);
    } else {
      R::posterior(rssm, w.img.h.map(), w.embed.map(), w.post);
      detail::act_from_posterior<typename R::Dist, Actor, Normal>(actor, w, rng, sample);
    }
    for (int i = 0; i < A * W; ++i) actions[i] = static_cast<float>(w.a_prev.data[i]);
  }

  std::unique_ptr<Bound<Work>> work_;
  bool packed_ = false;  // the workspace holds the kernels of the last freeze_encoder(wm)
  std::unique_ptr<Bf16Kernels> kernels_;  // Bf16 only
  bool dense_packed_ = false;              // kernels_ holds the copies of some freeze()
};

}  // namespace pig::agent
