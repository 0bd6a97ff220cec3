// SPDX-License-Identifier: MIT
// PIG with Nested Latent Imagination on Tiny in double: the world-model loss
// with the embed head against central differences; the NLI actor loss (the
// naive state a posterior driven by ê of the privileged prior state) and both
// critic losses against central differences on the frozen surrogate; the
// naive imagined states depend on the embed head, and nothing else trains it.

#include <doctest/doctest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "gradcheck.hpp"
#include "pig/agent/actor_critic.hpp"
#include "pig/model/privileged_world_model.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/train/replay.hpp"

namespace {

template <class Cfg, int F>
using Vec5 = pig::model::VectorCodec<Cfg, 5, F>;
constexpr int kPriv = 4;
using Cfg = pig::model::WithScalar<pig::model::Tiny, double>;
using WM = pig::model::PrivilegedWorldModel<Cfg, Vec5, kPriv, pig::model::PigNliVariant>;
using AC = pig::agent::ActorCritic<Cfg, WM>;
using Spec = pig::train::ReplaySpec<0, 5, kPriv, 2>;

struct Setup {
  pig::Bound<WM::Params> wp;
  pig::Bound<WM::Grads> wg;
  std::unique_ptr<pig::Bound<WM::Work>> ww = WM::make_work();
  pig::train::ReplayBatch<Spec, WM::B, WM::T> batch;
  WM::LossConfig wcfg;
  pig::agent::ActorCriticConfig cfg;
  std::unique_ptr<AC> ac;
  pig::Rng rng{31};
  Setup() {
    WM::init(wp.set, rng);
    for (std::size_t i = 0; i < wp.buffer.size(); ++i) wp.buffer.data()[i] += 0.1 * rng.normal();
    for (auto& v : batch.vec) v = float(rng.normal());
    for (auto& v : batch.priv) v = float(rng.normal() * 2.0);
    for (auto& a : batch.action) a = float(rng.uniform(-1, 1));
    for (std::size_t j = 0; j < batch.reward.size(); ++j) {
      batch.reward[j] = float(rng.normal());
      batch.cost[j] = float(rng.below(2));
      batch.is_first[j] = j < std::size_t(WM::B);
    }
    WM::load(batch, ww->set);
    WM::loss(wp.set, wcfg, rng, ww->set);
    cfg.lagrangian.cost_limit = 0.0;
    cfg.lagrangian.lambda0 = 0.5;
    cfg.lagrangian.mu0 = 0.2;
    cfg.lagrangian.estimator = pig::agent::CostEstimator::Mean;
    cfg.actent = 0.05;
    cfg.gamma = 0.9;
    ac = std::make_unique<AC>(cfg, rng);
    for (auto* b : {&ac->actor.buffer, &ac->critic.buffer, &ac->cost_critic.buffer})
      for (std::size_t i = 0; i < b->size(); ++i) b->data()[i] += 0.1 * rng.normal();
    ac->critic_slow.update(ac->critic.buffer);
    ac->cost_critic_slow.update(ac->cost_critic.buffer);
    ac->select_starts(ww->set, rng);
  }
};

template <class Buf, class LossFn>
void check_all(Buf& params, const std::vector<double>& grads, LossFn&& loss, const char* what, double eps,
               double floor) {
  std::size_t i = 0;
  for (const auto& t : params.tensors()) {
    const std::size_t n = static_cast<std::size_t>(t.rows * t.cols);
    auto r = pig::test::check_gradient(params.data() + t.offset, grads.data() + t.offset, n, loss, eps, 6, 3 + i++,
                                       floor);
    INFO(what, " ", t.name, " analytic ", r.worst_analytic, " numeric ", r.worst_numeric);
    CHECK(r.max_rel_error < 1e-4);
  }
}

std::vector<double> copy(const pig::TensorBuffer<double>& b) { return {b.data(), b.data() + b.size()}; }

}  // namespace

TEST_CASE("pig_nli world model: loss gradient matches central differences, embed head included") {
  Setup s;
  auto& w = s.ww->set;
  const auto m0 = WM::loss(s.wp.set, s.wcfg, s.rng, w);
  CHECK(m0.embed_pred > 0);
  w.frozen = true;
  s.wg.buffer.set_zero();
  WM::loss(s.wp.set, s.wcfg, s.rng, w);
  WM::backward(s.wp.set, s.wcfg, w, s.wg.set);
  check_all(s.wp.buffer, copy(s.wg.buffer), [&] { return WM::loss(s.wp.set, s.wcfg, s.rng, w).loss; }, "wm", 1e-5,
            1e-5);
  // The embed head learns from its own loss only: turning that loss off
  // leaves every other gradient unchanged (both of its inputs are sg).
  const auto with = copy(s.wg.buffer);
  s.wcfg.embed_scale = 0;
  s.wg.buffer.set_zero();
  WM::loss(s.wp.set, s.wcfg, s.rng, w);
  WM::backward(s.wp.set, s.wcfg, w, s.wg.set);
  for (const auto& t : s.wg.buffer.tensors()) {
    const bool head = t.name.rfind("embed_head.", 0) == 0;
    double d = 0, a = 0;
    for (int i = 0; i < t.rows * t.cols; ++i) {
      d += std::abs(with[t.offset + i] - s.wg.buffer.data()[t.offset + i]);
      a += std::abs(with[t.offset + i]);
    }
    INFO(t.name);
    if (head)
      CHECK(a > 0);
    else
      CHECK(d == 0);
  }
}

TEST_CASE("nested imagination: actor and critic gradients match central differences (frozen draws)") {
  Setup s;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  s.ac->work->set.frozen = true;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  const auto ga = copy(s.ac->actor_g.buffer), gc = copy(s.ac->critic_g.buffer),
             gcc = copy(s.ac->cost_critic_g.buffer);
  check_all(s.ac->actor.buffer, ga, [&] { return s.ac->evaluate(s.wp.set, s.rng).actor_loss; }, "actor", 1e-6, 1e-7);
  check_all(s.ac->critic.buffer, gc, [&] { return s.ac->evaluate(s.wp.set, s.rng).critic_loss; }, "critic", 1e-6,
            1e-7);
  check_all(s.ac->cost_critic.buffer, gcc, [&] { return s.ac->evaluate(s.wp.set, s.rng).cost_critic_loss; },
            "cost critic", 1e-6, 1e-7);
  double nz = 0;
  for (double v : ga) nz += std::abs(v);
  CHECK(nz > 0);
}

TEST_CASE("nested imagination: the naive states follow the embed head's prediction") {
  Setup s;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  auto& w = s.ac->work->set;
  w.frozen = true;
  const double l0 = s.ac->evaluate(s.wp.set, s.rng).actor_loss;
  std::vector<double> naive1(w.feat.data, w.feat.data + AC::HF * AC::NC);
  pig::for_each_tensor(s.wp.set.embed_head, [&](const std::string&, auto& t) {
    for (int i = 0; i < t.size; ++i) t.data[i] += 0.2;
  });
  const double l1 = s.ac->evaluate(s.wp.set, s.rng).actor_loss;
  CHECK(l1 != l0);
  // Block 1 (the first imagined state): the naive half moved, the privileged half did not.
  double dn = 0, dp = 0;
  for (int n = 0; n < AC::N; ++n)
    for (int r = 0; r < AC::HF; ++r) {
      const int j = AC::N + n;
      const double d = std::abs(w.feat(r, j) - naive1[static_cast<std::size_t>(j) * AC::HF + r]);
      (r < AC::F ? dn : dp) += d;
    }
  CHECK(dn > 0);
  CHECK(dp == 0);
}
