// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// WorldModelLearner: a world model's parameters, gradients, Adam group and
/// activations, and its training step, as the agents hold them (Dreamer in
/// agent/safe_dreamer.hpp, Distill in agent/distill.hpp).
///
/// One step on a replay batch (algo.md §2): load the batch, forward the whole
/// world-model loss, backward into zeroed gradients, one Adam step over the
/// single parameter group. The activations of that forward stay in work():
/// its posteriors are where imagination starts (SafeDreamer passes the
/// pre-update `post` to the behaviour update).

#include <memory>

#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/io/checkpoint.hpp"
#include "pig/model/world_model.hpp"
#include "pig/optim/adam.hpp"

namespace pig::agent {

template <class WM>
class WorldModelLearner {
 public:
  using LossConfig = typename WM::LossConfig;

  /// Initialises the parameters from `rng` (the agent's RNG: the draw order is
  /// part of a seeded run).
  WorldModelLearner(const AdamConfig& opt, const LossConfig& loss, Rng& rng)
      : loss_(loss), opt_("world_model", opt), work_(WM::make_work()) {
    WM::init(params_.set, rng);
  }

  /// One update from a replay batch; `grad_norm` receives the pre-clip global norm.
  template <class RB>
  model::WorldModelMetrics step(const RB& batch, Rng& rng, double& grad_norm) {
    typename WM::Work& w = work_->set;
    WM::load(batch, w);
    model::WorldModelMetrics m = WM::loss(params_.set, loss_, rng, w);
    grads_.buffer.set_zero();
    WM::backward(params_.set, loss_, w, grads_.set);
    grad_norm = opt_.step(params_.buffer, grads_.buffer).grad_norm;
    return m;
  }

  /// Registers the parameters and the optimizer moments under the names every
  /// agent's checkpoint uses ("wm", "wm_opt").
  void add_to(Checkpoint& ck) { ck.add("wm", params_).add("wm_opt", opt_); }

  Bound<typename WM::Params>& params() { return params_; }
  const Bound<typename WM::Params>& params() const { return params_; }
  /// The activations of the last step's forward.
  const typename WM::Work& work() const { return work_->set; }
  typename WM::Work& work() { return work_->set; }

 private:
  LossConfig loss_;
  Bound<typename WM::Params> params_;
  Bound<typename WM::Grads> grads_;
  AdamGroup<typename WM::Params> opt_;
  std::unique_ptr<Bound<typename WM::Work>> work_;
};

}  // namespace pig::agent
