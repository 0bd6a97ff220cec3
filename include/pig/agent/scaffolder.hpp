// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Scaffolder(Lag) as an agent (algo.md §6, §9; SC `agent.py`, `behaviors.py`):
/// the target agent of agent/safe_dreamer.hpp around a model::PrivilegedWorldModel
/// with model::ScaffolderVariant, plus an exploration actor π^+(a|f^+) that
/// imagines in the full model alone.
///
/// One update: world-model step → target actor π^-(a|sg f^-) in Nested Latent
/// Imagination (reward, cost and continue from the full heads on f^+, critics
/// on f^±, the augmented Lagrangian) → its critics → the exploration
/// actor-critic from the same posteriors:
///
///     s^+_{k+1} = img_step^+(s^+_k, a_k),  a_k ~ π^+(sg f^+_k)
///     r, c, cont from the full heads on f^+;  critics v^+(f^+), v_c^+(f^+)
///
/// with its own return normaliser, optimizers and multiplier (the "safe
/// exploration" proposal of algo.md §6: the paper gives π^+ no cost term).
///
/// Data collection alternates episodes: one with π^+ acting on the full
/// posterior (Enc^+_img(o), Enc^+(i), RSSM^+), one with π^- on the naive
/// posterior (SC `full_policy_rollout_every: 1`). Evaluation, export and the
/// deployed controller use π^- only; the privileged vector reaches π^+ (a
/// training-time helper) and never the deployed actor.

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>

#include "pig/agent/policy.hpp"
#include "pig/agent/safe_dreamer.hpp"
#include "pig/core/math.hpp"
#include "pig/model/imagine.hpp"
#include "pig/model/privileged_world_model.hpp"

namespace pig::agent {

/// The full model seen as a world model of its own, for an ActorCritic whose
/// feature is f^+ (rows of the privileged RSSM): imagination rolls RSSM^+'s
/// prior; the heads and the critics read f^+.
template <class WM>
struct ExploreView {
  using S = typename WM::S;
  using Scalar = S;
  static constexpr int F = WM::F, HF = WM::F, HR = WM::F, HR0 = 0, A = WM::A, Bins = WM::Bins, BT = WM::BT;
  static_assert(WM::V::heads_priv, "ExploreView: the heads must read f^+ alone");
  using Two = typename WM::Two;
  using RewardHead = typename WM::RewardHead;
  using ContHead = typename WM::ContHead;
  using Params = typename WM::Params;
  using Work = typename WM::Work;
  using RP = typename WM::RP;
  template <int N>
  using ImagCache = typename model::Imagine<RP, N>::Cache;
  template <int N>
  using ImagWork = typename model::Imagine<RP, N>::Work;

  static const Tensor<S, F, BT>& features(const Work& w) { return w.pw.seq.feat; }
  template <class FF>
  static auto heads_in(FF&& feat) {
    return feat.template middleRows<HR>(HR0);
  }
  template <int N, class FK, class AK, class FN>
  static void imag_step(const Params& p, const Eigen::MatrixBase<FK>& fk, const Eigen::MatrixBase<AK>& a,
                        ImagCache<N>& c, const Eigen::MatrixBase<FN>& fn, Rng& rng, bool frozen, ImagWork<N>& w) {
    model::Imagine<RP, N>::step(p.prssm, fk, a, c, fn, rng, frozen, w);
  }
  template <int N, class FK, class FN, class DFN, class DFK, class DA>
  static void imag_step_backward(const Params& p, ImagCache<N>& c, ImagWork<N>& w, const Eigen::MatrixBase<FK>& fk,
                                 const Eigen::MatrixBase<FN>&, const Eigen::MatrixBase<DFN>& dfn,
                                 const Eigen::MatrixBase<DFK>& dfk, const Eigen::MatrixBase<DA>& da) {
    model::Imagine<RP, N>::step_backward(p.prssm, c, w, fk, dfn, dfk, da);
  }
};

/// Acting with π^+ on the privileged posterior, one environment: as Policy
/// (agent/policy.hpp) but the embedding is e^+ = [Enc^+(i); Enc^+_img(o)]
/// (Enc^+(i) alone without the full model) and the state is RSSM^+'s.
template <class WM, class Actor>
class ExplorePolicy {
 public:
  using S = typename WM::S;
  static constexpr int D = WM::D, SK = WM::SK, F = WM::F, A = WM::A, E = WM::E, EP = WM::EP, EPF = WM::EPF;
  static constexpr int Obs = WM::Obs, PrivN = WM::PrivSize;
  using RP = typename WM::RP;
  using Codec = typename WM::Codec;
  using PCodec = typename WM::PCodec;
  using Normal = NormalHead<S, A, 1>;

  struct Work {
    using Scalar = S;
    Tensor<S, Obs, 1> obs;
    Tensor<S, PrivN, 1> priv;
    typename Codec::template EncWork<1> enc;
    typename PCodec::template EncWork<1> penc;
    Tensor<S, EPF, 1> embed;
    typename RP::InitCache init;
    Tensor<S, D, 1> h;
    Tensor<S, SK, 1> z;
    Tensor<S, A, 1> a_prev;
    typename RP::template ImgCache<1> img;
    typename RP::template ObsCache<1> post;
    Tensor<S, F, 1> feat;
    typename Actor::template Cache<1> actor_c;
    Tensor<S, 2 * A, 1> actor_out;
    typename Normal::Cache normal;
    Tensor<S, A, 1> action;
    template <class Fn>
    void each(Fn&& f) {
      f("obs", obs);
      f("priv", priv);
      f("enc", enc);
      f("penc", penc);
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

  ExplorePolicy() : work_(std::make_unique<Bound<Work>>()) {}

  /// One control step of π^+: `obs` is the preprocessed observation (Obs
  /// floats), `priv` the privileged vector as stored in replay (PrivN floats).
  void act(const typename WM::Params& wm, const typename Actor::Params& actor, const S* obs, const float* priv,
           bool is_first, Rng& rng, bool sample, float* action) {
    Work& w = work_->set;
    for (int i = 0; i < Obs; ++i) w.obs(i, 0) = obs[i];
    for (int i = 0; i < PrivN; ++i) w.priv(i, 0) = S(priv[i]);
    PIG_CHECK(all_finite(w.obs.map()) && all_finite(w.priv.map()),
              "ExplorePolicy::act: the observation or the privileged vector holds NaN or Inf");
    const bool first[1] = {is_first};
    detail::prior_step<RP>(wm.prssm, first, w);
    PCodec::encode_enc(wm.pcodec.enc, w.priv.map(), w.embed.map().template topRows<EP>(), w.penc);
    if constexpr (WM::V::full_obs)
      Codec::encode_enc(wm.fcodec.enc, w.obs.map(), w.embed.map().template bottomRows<EPF - EP>(), w.enc);
    RP::posterior(wm.prssm, w.img.h.map(), w.embed.map(), w.post);
    detail::act_from_posterior<typename RP::Dist, Actor, Normal>(actor, w, rng, sample);
    for (int i = 0; i < A; ++i) action[i] = static_cast<float>(w.a_prev.data[i]);
  }

  Work& work() { return work_->set; }

  /// Registers the recurrent state carried between calls (a checkpoint taken
  /// mid-episode resumes the episode exactly).
  void add_to(Checkpoint& ck, const std::string& name) {
    Work& w = work_->set;
    ck.add_bytes(name + ".h", w.h.data, sizeof(S) * decltype(w.h)::size);
    ck.add_bytes(name + ".z", w.z.data, sizeof(S) * decltype(w.z)::size);
    ck.add_bytes(name + ".a_prev", w.a_prev.data, sizeof(S) * decltype(w.a_prev)::size);
  }

 private:
  std::unique_ptr<Bound<Work>> work_;
};

template <class Cfg, template <class, int> class CodecT, int PrivN>
class Scaffolder {
 public:
  using S = typename Cfg::Scalar;
  using WM = model::PrivilegedWorldModel<Cfg, CodecT, PrivN, model::ScaffolderVariant>;
  using Target = Dreamer<Cfg, WM>;
  using AC = typename Target::AC;
  using Pol = typename Target::Pol;
  using LossConfig = typename WM::LossConfig;
  using XView = ExploreView<WM>;
  using XAC = ActorCritic<Cfg, XView>;
  using XPol = ExplorePolicy<WM, typename XAC::Actor>;

  Scaffolder(const SafeDreamerConfig& cfg, std::uint64_t seed, LossConfig loss = {})
      : target_(cfg, seed, loss), xac_(std::make_unique<XAC>(cfg.ac, target_.rng())) {}

  /// One update: the target agent's (world model, π^-, its critics), then the
  /// exploration actor-critic from the same posteriors with the updated model.
  template <class RB>
  TrainMetrics train(const RB& batch) {
    TrainMetrics m = target_.train(batch);
    m.explore = xac_->update(target_.world_model().set, target_.world_model_work(), target_.rng());
    return m;
  }

  /// π^- (evaluation, deployment).
  void act(const S* obs, bool is_first, bool sample, float* action) { target_.act(obs, is_first, sample, action); }

  /// Data collection: each episode start hands the episode to the other actor,
  /// π^+ first. Each actor keeps its own recurrent state.
  void act_collect(const S* obs, const float* priv, bool is_first, bool sample, float* action) {
    if (is_first) explore_turn_ = explore_turn_ != 0 ? 0 : 1;
    if (explore_turn_ != 0)
      xpol_.act(target_.world_model().set, xac_->actor.set, obs, priv, is_first, target_.rng(), sample, action);
    else
      target_.act(obs, is_first, sample, action);
  }
  /// True while the exploration actor collects the current episode.
  bool exploring() const { return explore_turn_ != 0; }

  Pol& policy() { return target_.policy(); }

  void add_to(Checkpoint& ck) {
    target_.add_to(ck);
    xac_->add_to(ck, "explore_");
    ck.add_value("explore_turn", explore_turn_);
    xpol_.add_to(ck, "explore_policy");
  }
  void sync_to_checkpoint() {
    target_.sync_to_checkpoint();
    xac_->sync_to_checkpoint();
  }
  void sync_from_checkpoint() {
    target_.sync_from_checkpoint();
    xac_->sync_from_checkpoint();
  }

  Bound<typename WM::Params>& world_model() { return target_.world_model(); }
  const typename WM::Work& world_model_work() const { return target_.world_model_work(); }
  AC& actor_critic() { return target_.actor_critic(); }
  using Actor = typename Target::Actor;
  Bound<typename Actor::Params>& deployed_actor() { return target_.deployed_actor(); }
  double lambda() const { return target_.lambda(); }
  /// The cost of a finished training episode: both actors' PID controllers
  /// read the real episodes, whichever actor collected them.
  void end_episode(double episode_cost) {
    target_.end_episode(episode_cost);
    xac_->end_episode(episode_cost);
  }
  XAC& explore_actor_critic() { return *xac_; }
  XPol& explore_policy() { return xpol_; }
  Rng& rng() { return target_.rng(); }
  const SafeDreamerConfig& config() const { return target_.config(); }

 private:
  Target target_;
  std::unique_ptr<XAC> xac_;
  XPol xpol_;
  std::int32_t explore_turn_ = 0;
};

}  // namespace pig::agent
