// SPDX-License-Identifier: MIT
// SafeDreamer agent on Tiny: updates stay finite; a checkpoint taken mid-run
// and loaded into a fresh agent continues with bit-identical updates and
// actions; the policy resets on is_first and allocates nothing per step.

#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "alloc_counter.hpp"
#include "pig/agent/safe_dreamer.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/train/replay.hpp"

namespace test_agent {

namespace {
template <class Cfg, int F>
using Vec6 = pig::model::VectorCodec<Cfg, 6, F>;
using Agent = pig::agent::SafeDreamer<pig::model::Tiny, Vec6>;
using Spec = pig::train::ReplaySpec<0, 6, 0, 2>;
using Batch = pig::train::ReplayBatch<Spec, Agent::WM::B, Agent::WM::T>;

void fill(Batch& b, pig::Rng& rng) {
  for (auto& v : b.vec) v = float(rng.normal());
  for (auto& a : b.action) a = float(rng.uniform(-1, 1));
  for (std::size_t j = 0; j < b.reward.size(); ++j) {
    b.reward[j] = float(rng.uniform());
    b.cost[j] = float(rng.below(2));
    b.is_first[j] = j < std::size_t(Agent::WM::B);
  }
}

bool same(const pig::agent::TrainMetrics& a, const pig::agent::TrainMetrics& b) {
  return a.wm.loss == b.wm.loss && a.ac.actor_loss == b.ac.actor_loss && a.ac.critic_loss == b.ac.critic_loss &&
         a.ac.lambda == b.ac.lambda && a.wm_grad_norm == b.wm_grad_norm;
}
}  // namespace

TEST_CASE("agent: updates stay finite with every loss term") {
  Agent agent({}, 3);
  Batch b;
  pig::Rng rng(1);
  for (int i = 0; i < 10; ++i) {
    fill(b, rng);
    const auto m = agent.train(b);
    for (double v : {m.wm.loss, m.wm.kl, m.wm.decoder, m.wm.reward, m.wm.cost, m.wm.cont, m.ac.actor_loss,
                     m.ac.critic_loss, m.ac.cost_critic_loss, m.ac.entropy, m.ac.return_scale, m.ac.penalty})
      REQUIRE(std::isfinite(v));
  }
}

TEST_CASE("agent: checkpoint and resume continue bit-identically") {
  const std::string path = std::string(PIG_TEST_DATA_DIR) + "/agent.ckpt";
  Batch b;
  pig::Rng data(7);
  Agent a({}, 5);
  for (int i = 0; i < 3; ++i) {
    fill(b, data);
    a.train(b);
  }
  {
    pig::Checkpoint ck;
    a.sync_to_checkpoint();
    a.add_to(ck);
    ck.save(path);
  }
  const auto data_state = data.state();
  fill(b, data);
  const auto ma = a.train(b);
  float act_a[2];
  const float obs[6] = {0.1f, -0.2f, 0.3f, 0.0f, 1.0f, -1.0f};
  a.act(obs, true, true, act_a);

  Agent c({}, 999);  // different seed: everything must come from the file
  {
    pig::Checkpoint ck;
    c.add_to(ck);
    ck.load(path);
    c.sync_from_checkpoint();
  }
  data.set_state(data_state);
  fill(b, data);
  const auto mc = c.train(b);
  CHECK(same(ma, mc));
  float act_c[2];
  c.act(obs, true, true, act_c);
  CHECK(act_a[0] == act_c[0]);
  CHECK(act_a[1] == act_c[1]);
  std::remove(path.c_str());
}

TEST_CASE("policy: is_first resets the state, steps allocate nothing, actions are clipped") {
  Agent agent({}, 11);
  const float obs[6] = {0.5f, 0.5f, -0.5f, 2.0f, 0.0f, 1.0f};
  float a1[2], a2[2], a3[2];
  agent.act(obs, true, false, a1);
  agent.act(obs, false, false, a2);  // continues from the first step's state
  agent.act(obs, true, false, a3);   // reset: the same as the first call (mode actions)
  CHECK(a1[0] == a3[0]);
  CHECK(a1[1] == a3[1]);
  const auto& w = agent.policy().work();
  for (int i = 0; i < Agent::WM::D; ++i) CHECK(std::isfinite(w.h(i, 0)));
  pig::test::AllocScope scope;
  for (int i = 0; i < 100; ++i) {
    agent.act(obs, i % 25 == 0, true, a2);
    REQUIRE(std::abs(a2[0]) <= 1.0f);
    REQUIRE(std::abs(a2[1]) <= 1.0f);
  }
  CHECK(scope.count() == 0);
  const float bad[6] = {std::nanf(""), 0, 0, 0, 0, 0};
  CHECK_THROWS_WITH_AS(agent.act(bad, false, true, a2), doctest::Contains("NaN or Inf"), pig::Error);
}

}  // namespace test_agent
