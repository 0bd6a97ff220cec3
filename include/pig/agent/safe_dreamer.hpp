// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// SafeDreamer: the baseline agent of the paper (DreamerV3 + augmented
/// Lagrangian, algo.md §1-5), as one object: world model and its optimizer,
/// the safe actor-critic, the acting policy, and one seeded RNG.
///
/// One training update (SafeDreamer `Agent.train` order, algo.md §3):
///   world-model step on a replay batch → actor step in imagination from its
///   posteriors (Lagrange multipliers advance) → reward-critic and
///   cost-critic steps with slow-copy updates.
///
/// The observation kind is a template choice: ImageCodec for pixels,
/// VectorCodec<Cfg, N> (via a one-argument alias) for lidar / IMU vectors.

#include <memory>
#include <string>

#include "pig/agent/actor_critic.hpp"
#include "pig/agent/policy.hpp"
#include "pig/agent/world_model_learner.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/io/checkpoint.hpp"
#include "pig/model/world_model.hpp"
#include "pig/optim/adam.hpp"

namespace pig::agent {

struct SafeDreamerConfig {
  AdamConfig wm_opt{1e-4, 0.9, 0.999, 1e-8, 1000.0};  ///< algo.md §5
  ActorCriticConfig ac{};
};

/// Everything one update measured.
struct TrainMetrics {
  model::WorldModelMetrics wm;
  ActorCriticMetrics ac;
  ActorCriticMetrics explore;  ///< Scaffolder's exploration actor-critic (zeros for the other methods)
  double wm_grad_norm = 0;
};

/// One Dreamer-style safe agent around a world model type: SafeDreamer with
/// model::WorldModel, PIGDreamer and the privileged baselines with
/// model::PrivilegedWorldModel (agent/pig_dreamer.hpp).
template <class Cfg, class WorldModelT>
class Dreamer {
 public:
  using S = typename Cfg::Scalar;
  using WM = WorldModelT;
  using AC = ActorCritic<Cfg, WM>;
  using Pol = Policy<WM, typename AC::Actor, 1>;
  using LossConfig = typename WM::LossConfig;

  Dreamer(const SafeDreamerConfig& cfg, std::uint64_t seed, LossConfig loss = {})
      : cfg_(cfg), rng_(seed), wm_(cfg.wm_opt, loss, rng_) {
    ac_ = std::make_unique<AC>(cfg.ac, rng_);
  }

  /// One update from a replay batch of B sequences of T steps.
  template <class RB>
  TrainMetrics train(const RB& batch) {
    TrainMetrics m;
    m.wm = wm_.step(batch, rng_, m.wm_grad_norm);
    // The actor-critic starts from the posteriors of the pre-update forward
    // (SafeDreamer passes the world model's `post` to the behaviour update).
    m.ac = ac_->update(wm_.params().set, wm_.work(), rng_);
    policy_.parameters_changed();
    return m;
  }

  /// One control step for one environment (see Policy::act); `obs` is the
  /// preprocessed observation of Pol::Obs floats. The encoder's kernels are
  /// packed on the first step after the parameters may have changed (an
  /// update, a checkpoint load, a mutable accessor), not on every step: the
  /// same actions as Policy::act, the packing once per update instead of once
  /// per step.
  void act(const S* obs, bool is_first, bool sample, float* action) {
    for (int i = 0; i < Pol::Obs; ++i) policy_.obs()(i, 0) = obs[i];
    const bool first[1] = {is_first};
    policy_.act_packed_once(wm_.params().set, ac_->actor.set, first, rng_, sample, action);
  }
  /// The acting policy; its workspace holds the packed encoder, which a caller
  /// may overwrite (Policy::act), so the next act() packs again.
  Pol& policy() {
    policy_.parameters_changed();
    return policy_;
  }

  /// Registers every trained parameter, optimizer moment, slow copy, the
  /// normaliser, the Lagrangian and the RNG, so that a resumed run continues
  /// bit-for-bit.
  void add_to(Checkpoint& ck) {
    policy_.parameters_changed();  // a load writes the parameters through these references
    wm_.add_to(ck);
    ac_->add_to(ck, "");
    ck.add("rng", rng_);
  }
  /// Call before saving / after loading: the normaliser's state is not a plain field.
  void sync_to_checkpoint() { ac_->sync_to_checkpoint(); }
  void sync_from_checkpoint() {
    policy_.parameters_changed();
    ac_->sync_from_checkpoint();
  }

  /// The world model's parameters; writable, so the next act() packs the encoder again.
  Bound<typename WM::Params>& world_model() {
    policy_.parameters_changed();
    return wm_.params();
  }
  /// The activations of the last world-model forward (its posteriors start imagination).
  const typename WM::Work& world_model_work() const { return wm_.work(); }
  AC& actor_critic() { return *ac_; }
  /// What runs at deployment beside the naive encoder and RSSM (export, evaluation).
  using Actor = typename AC::Actor;
  Bound<typename Actor::Params>& deployed_actor() { return ac_->actor; }
  /// The constraint multiplier of the deployed actor (progress displays).
  double lambda() const { return ac_->multiplier(); }
  /// The cost of a finished training episode (the PID Lagrangian's input).
  void end_episode(double episode_cost) { ac_->end_episode(episode_cost); }
  Rng& rng() { return rng_; }
  const SafeDreamerConfig& config() const { return cfg_; }

 private:
  SafeDreamerConfig cfg_;
  Rng rng_;
  WorldModelLearner<WM> wm_;  // after rng_: it draws its initial parameters from it
  std::unique_ptr<AC> ac_;
  Pol policy_;
};

template <class Cfg, template <class, int> class CodecT>
using SafeDreamer = Dreamer<Cfg, model::WorldModel<Cfg, CodecT>>;

}  // namespace pig::agent
