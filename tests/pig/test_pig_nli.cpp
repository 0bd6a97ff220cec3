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

#include "pig/agent/actor_critic.hpp"
#include "pig/model/privileged_world_model.hpp"
#include "pig_fixture.hpp"

namespace test_pig_nli {

namespace {

using pig::test::as_vector;
using pig::test::CfgD;
using pig::test::kPriv;
using pig::test::Vec5;
using Cfg = CfgD;
using WM = pig::model::PrivilegedWorldModel<Cfg, Vec5, kPriv, pig::model::PigNliVariant>;
using AC = pig::agent::ActorCritic<Cfg, WM>;

struct Setup : pig::test::WorldModelSetup<WM> {
  std::unique_ptr<AC> ac;
  Setup() : WorldModelSetup(31) {
    ac = pig::test::perturbed_actor_critic<AC>(rng);
    ac->select_starts(ww->set, rng);
  }
};

template <class Buf, class LossFn>
void check_all(Buf& params, const std::vector<double>& grads, LossFn&& loss, const char* what, double eps,
               double floor) {
  pig::test::check_tensors(params, grads, loss, what, eps, floor, 3);
}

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
  check_all(s.wp.buffer, as_vector(s.wg.buffer), [&] { return WM::loss(s.wp.set, s.wcfg, s.rng, w).loss; }, "wm", 1e-5,
            1e-5);
  // The embed head learns from its own loss only: turning that loss off
  // leaves every other gradient unchanged (both of its inputs are sg).
  const auto with = as_vector(s.wg.buffer);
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
  const auto ga = as_vector(s.ac->actor_g.buffer), gc = as_vector(s.ac->critic_g.buffer),
             gcc = as_vector(s.ac->cost_critic_g.buffer);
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

}  // namespace test_pig_nli
