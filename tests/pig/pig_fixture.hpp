// SPDX-License-Identifier: MIT
#pragma once
// What the tests of the privileged methods share: a random replay batch with a
// privileged vector, a perturbed world model loaded with it, a perturbed
// actor-critic whose every path carries gradient, and a whole-buffer
// finite-difference check.

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "gradcheck.hpp"
#include "pig/agent/actor_critic.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/model/config.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/train/replay.hpp"

namespace pig::test {

/// The tests' observation: a 5-value sensor vector; the privileged vector has 4.
template <class Cfg, int F>
using Vec5 = model::VectorCodec<Cfg, 5, F>;
inline constexpr int kPriv = 4;
using PrivSpec = train::ReplaySpec<0, 5, kPriv, 2>;
using CfgD = model::WithScalar<model::Tiny, double>;

/// Normal sensors and actions, privileged values of scale 2, costs in {0, 1};
/// every sequence starts an episode, none terminates.
template <class Batch>
void fill_batch(Batch& b, Rng& rng) {
  for (auto& v : b.vec) v = float(rng.normal());
  for (auto& v : b.priv) v = float(rng.normal() * 2.0);
  for (auto& a : b.action) a = float(rng.uniform(-1, 1));
  for (std::size_t j = 0; j < b.reward.size(); ++j) {
    b.reward[j] = float(rng.normal());
    b.cost[j] = float(rng.below(2));
    b.is_first[j] = j < std::size_t(model::Tiny::batch);
    b.is_terminal[j] = 0;
  }
}

/// A world model off its initialisation (the zero-initialised reward head
/// would block paths), one forward on a random batch already run.
template <class WM>
struct WorldModelSetup {
  Bound<typename WM::Params> wp;
  Bound<typename WM::Grads> wg;
  std::unique_ptr<Bound<typename WM::Work>> ww = WM::make_work();
  train::ReplayBatch<PrivSpec, WM::B, WM::T> batch;
  typename WM::LossConfig wcfg;
  Rng rng;
  explicit WorldModelSetup(std::uint64_t seed) : rng(seed) {
    WM::init(wp.set, rng);
    for (std::size_t i = 0; i < wp.buffer.size(); ++i) wp.buffer.data()[i] += 0.1 * rng.normal();
    fill_batch(batch, rng);
    WM::load(batch, ww->set);
    WM::loss(wp.set, wcfg, rng, ww->set);
  }
};

/// An actor-critic with a penalty that is active (λ, μ > 0 against a zero
/// limit), a visible entropy term and a short horizon, its weights perturbed
/// off the zero-initialised critics.
template <class AC>
std::unique_ptr<AC> perturbed_actor_critic(Rng& rng) {
  agent::ActorCriticConfig cfg;
  cfg.lagrangian.cost_limit = 0.0;
  cfg.lagrangian.lambda0 = 0.5;
  cfg.lagrangian.mu0 = 0.2;
  cfg.lagrangian.estimator = agent::CostEstimator::Mean;
  cfg.actent = 0.05;
  cfg.gamma = 0.9;
  auto ac = std::make_unique<AC>(cfg, rng);
  for (auto* b : {&ac->actor.buffer, &ac->critic.buffer, &ac->cost_critic.buffer})
    for (std::size_t i = 0; i < b->size(); ++i) b->data()[i] += 0.1 * rng.normal();
  ac->critic_slow.update(ac->critic.buffer);
  ac->cost_critic_slow.update(ac->cost_critic.buffer);
  return ac;
}

inline std::vector<double> as_vector(const TensorBuffer<double>& b) { return {b.data(), b.data() + b.size()}; }

/// Σ|g| over the tensors whose name starts with `prefix`.
inline double abs_sum(const TensorBuffer<double>& b, const std::string& prefix) {
  double s = 0;
  for (const auto& t : b.tensors())
    if (t.name.rfind(prefix, 0) == 0)
      for (int i = 0; i < t.rows * t.cols; ++i) s += std::abs(b.data()[t.offset + i]);
  return s;
}

/// Central differences on `samples` random entries of every tensor of `params`
/// against `grads` (same layout); seeds seed0, seed0 + 1, ... per tensor.
/// `live`: every tensor must also have a non-zero gradient among them.
template <class Buf, class LossFn>
void check_tensors(Buf& params, const std::vector<double>& grads, LossFn&& loss, const char* what, double eps,
                   double floor, std::uint64_t seed0, std::size_t samples = 6, bool live = false) {
  std::uint64_t seed = seed0;
  for (const auto& t : params.tensors()) {
    const std::size_t n = static_cast<std::size_t>(t.rows * t.cols);
    auto r = check_gradient(params.data() + t.offset, grads.data() + t.offset, n, loss, eps, samples, seed++, floor);
    INFO(what, " ", t.name, " analytic ", r.worst_analytic, " numeric ", r.worst_numeric);
    CHECK(r.max_rel_error < 1e-4);
    if (live) CHECK(r.nonzero > 0);
  }
}

}  // namespace pig::test
