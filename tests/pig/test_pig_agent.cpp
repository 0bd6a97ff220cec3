// SPDX-License-Identifier: MIT
// PIGDreamer's actor-critic and agents on Tiny: the Twisted-Imagination actor
// loss (through both RSSMs, heads and critics on f^±, λ-returns and the
// augmented Lagrangian) and both critic losses against central differences on
// the frozen surrogate; every method trains a few updates with every loss term
// finite; the acting policy does not depend on any privileged part; the
// exported controller reproduces the training-time policy and refuses files it
// cannot use; controller steps allocate nothing.

#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "pig/agent/actor_critic.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "pig/deploy/controller.hpp"
#include "pig/model/privileged_world_model.hpp"
#include "pig_fixture.hpp"

namespace test_pig_agent {

namespace {

using pig::test::as_vector;
using pig::test::kPriv;
using pig::test::Vec5;
using Spec = pig::test::PrivSpec;

// --- Twisted Imagination: gradient checks in double ---------------------------------

using pig::test::CfgD;
using PWM = pig::model::PrivilegedWorldModel<CfgD, Vec5, kPriv, pig::model::PigDreamerVariant>;
using AC = pig::agent::ActorCritic<CfgD, PWM>;

struct TiSetup : pig::test::WorldModelSetup<PWM> {
  std::unique_ptr<AC> ac;
  TiSetup() : WorldModelSetup(21) {
    ac = pig::test::perturbed_actor_critic<AC>(rng);
    ac->select_starts(ww->set, rng);
  }
};

template <class Buf, class LossFn>
void check_all(Buf& params, const std::vector<double>& grads, LossFn&& loss, const char* what) {
  pig::test::check_tensors(params, grads, loss, what, 1e-6, 1e-7, 7, 8, true);
}

}  // namespace

TEST_CASE("twisted imagination: actor and critic gradients match central differences (frozen draws)") {
  static_assert(AC::HF == 2 * AC::F, "heads and critics read f^± = [f^-; f^+]");
  TiSetup s;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  s.ac->work->set.frozen = true;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  const auto ga = as_vector(s.ac->actor_g.buffer), gc = as_vector(s.ac->critic_g.buffer),
             gcc = as_vector(s.ac->cost_critic_g.buffer);
  check_all(s.ac->actor.buffer, ga, [&] { return s.ac->evaluate(s.wp.set, s.rng).actor_loss; }, "actor");
  check_all(s.ac->critic.buffer, gc, [&] { return s.ac->evaluate(s.wp.set, s.rng).critic_loss; }, "critic");
  check_all(s.ac->cost_critic.buffer, gcc, [&] { return s.ac->evaluate(s.wp.set, s.rng).cost_critic_loss; },
            "cost critic");
}

TEST_CASE("twisted imagination: both RSSMs roll with the shared action and carry the actor's gradient") {
  TiSetup s;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  auto& w = s.ac->work->set;
  w.frozen = true;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  const auto g0 = as_vector(s.ac->actor_g.buffer);
  const double l0 = s.ac->evaluate(s.wp.set, s.rng).actor_loss;
  // The privileged half of every imagined state moves with the privileged
  // RSSM's weights: changing them changes the actor loss and its gradient.
  for (int i = 0; i < PWM::D; ++i) s.wp.set.prssm.gru.w(i, 0) += 0.3;
  const double l1 = s.ac->evaluate(s.wp.set, s.rng).actor_loss;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  double diff = 0;
  for (std::size_t i = 0; i < g0.size(); ++i) diff += std::abs(g0[i] - s.ac->actor_g.buffer.data()[i]);
  CHECK(l1 != l0);
  CHECK(diff > 1e-9);
  // The actor reads f^- only: its input block is the naive half of the state.
  w.frozen = false;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  for (int k = 0; k <= AC::H; ++k)
    for (int n = 0; n < AC::N; ++n)
      for (int r = 0; r < AC::F; ++r) REQUIRE(w.actor_in(r, k * AC::N + n) == w.feat(r, k * AC::N + n));
}

// --- Agents of every privileged method -------------------------------------------

namespace {
using Pig = pig::agent::PigDreamer<pig::model::Tiny, Vec5, kPriv>;
using NoRep = pig::agent::PigNoRep<pig::model::Tiny, Vec5, kPriv>;
using Informed = pig::agent::InformedDreamer<pig::model::Tiny, Vec5, kPriv>;
using Batch = pig::train::ReplayBatch<Spec, pig::model::Tiny::batch, pig::model::Tiny::seq>;

template <class Agent>
void train_finite() {
  Agent agent({}, 3);
  Batch b;
  pig::Rng rng(1);
  for (int i = 0; i < 8; ++i) {
    pig::test::fill_batch(b, rng);
    const auto m = agent.train(b);
    for (double v : {m.wm.loss, m.wm.kl, m.wm.decoder, m.wm.reward, m.wm.cost, m.wm.cont, m.wm.align,
                     m.wm.align_kl, m.wm.priv_kl, m.wm.priv_decoder, m.wm.naive_priv_decoder, m.ac.actor_loss,
                     m.ac.critic_loss, m.ac.cost_critic_loss, m.ac.entropy, m.ac.return_scale, m.ac.penalty,
                     m.wm_grad_norm})
      REQUIRE(std::isfinite(v));
    REQUIRE(m.wm.naive_priv_decoder > 0);
  }
}
}  // namespace

TEST_CASE("pigdreamer agent: a few updates, every loss term finite") { train_finite<Pig>(); }
TEST_CASE("pig_norep agent: a few updates, every loss term finite") { train_finite<NoRep>(); }
TEST_CASE("informed_dreamer agent: a few updates, every loss term finite") { train_finite<Informed>(); }

TEST_CASE("pigdreamer agent: the acting policy ignores every privileged part") {
  Pig agent({}, 5);
  Batch b;
  pig::Rng rng(2);
  for (int i = 0; i < 3; ++i) {
    pig::test::fill_batch(b, rng);
    agent.train(b);
  }
  const float obs[3][5] = {{0.1f, -0.4f, 0.2f, 1.0f, 0.0f}, {0.3f, 0.3f, -0.2f, 0.5f, -1.0f}, {1.2f, 0.0f, 0, 0, 2}};
  auto run = [&] {
    std::vector<float> out;
    pig::agent::Policy<Pig::WM, Pig::AC::Actor, 1> pol;
    pig::Rng r(77);
    for (int t = 0; t < 3; ++t) {
      for (int i = 0; i < 5; ++i) pol.obs()(i, 0) = obs[t][i];
      const bool first[1] = {t == 0};
      float a[2];
      pol.act(agent.world_model().set, agent.actor_critic().actor.set, first, r, true, a);
      out.insert(out.end(), a, a + 2);
    }
    return out;
  };
  const auto before = run();
  // Scramble every parameter that reads or models privileged information.
  auto& p = agent.world_model().set;
  pig::Rng noise(9);
  auto scramble = [&](auto& set) {
    pig::for_each_tensor(set, [&](const std::string&, auto& t) {
      for (int i = 0; i < t.size; ++i) t.data[i] = float(noise.normal());
    });
  };
  scramble(p.pcodec);
  scramble(p.prssm);
  scramble(p.oracle_out);
  scramble(p.oracle_stats);
  scramble(p.pdec);
  scramble(p.reward);
  scramble(p.cost);
  scramble(p.cont);
  scramble(agent.actor_critic().critic.set);
  CHECK(run() == before);
}

TEST_CASE("controller: export and reload give the training-time policy's actions, bad files are refused") {
  const std::string dir = PIG_TEST_DATA_DIR;
  const std::string path = dir + "/policy.bin";
  Pig agent({}, 8);
  Batch b;
  pig::Rng rng(4);
  for (int i = 0; i < 2; ++i) {
    pig::test::fill_batch(b, rng);
    agent.train(b);
  }
  using Ctl = pig::deploy::Controller<pig::model::Tiny, Vec5>;
  Ctl::save(path, agent.world_model().set.codec.enc, agent.world_model().set.rssm, agent.actor_critic().actor.set);
  // The file holds only the deployed parts: its size is theirs plus the format's overhead.
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  const auto file_bytes = static_cast<std::size_t>(f.tellg());
  pig::Bound<Ctl::Params> probe;
  CHECK(file_bytes < probe.buffer.size() * sizeof(float) + 8192);
  CHECK(file_bytes < agent.world_model().buffer.size() * sizeof(float) / 2);

  for (bool sample : {false, true}) {
    CAPTURE(sample);
    Ctl ctl(path, {sample, 123});
    pig::agent::Policy<Pig::WM, Pig::AC::Actor, 1> pol;
    pig::Rng r(123);
    for (int t = 0; t < 20; ++t) {
      float obs[5];
      for (int i = 0; i < 5; ++i) obs[i] = float(std::sin(0.3 * t + i));
      for (int i = 0; i < 5; ++i) pol.obs()(i, 0) = obs[i];
      const bool first[1] = {t == 0};
      float a[2];
      pol.act(agent.world_model().set, agent.actor_critic().actor.set, first, r, sample, a);
      const float* c = ctl.step(obs);
      REQUIRE(c[0] == a[0]);
      REQUIRE(c[1] == a[1]);
    }
  }

  Ctl ctl(path);
  float obs[5] = {0.1f, 0.2f, 0.3f, 0.4f, 0.5f};
  const float a0 = ctl.step(obs)[0];
  {  // a flipped byte: checksum error, the controller keeps its parameters
    std::vector<char> bytes;
    {
      std::ifstream in(path, std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    bytes[bytes.size() / 2] ^= 0x10;
    std::ofstream(dir + "/corrupt.bin", std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
    CHECK_THROWS_WITH_AS(ctl.load(dir + "/corrupt.bin"), doctest::Contains("checksum"), pig::Error);
  }
  {  // a training checkpoint is not a controller file
    pig::Checkpoint ck;
    agent.sync_to_checkpoint();
    agent.add_to(ck);
    ck.save(dir + "/agent.ckpt");
    CHECK_THROWS_AS(ctl.load(dir + "/agent.ckpt"), pig::Error);
  }
  {  // a controller of another observation size
    using Other = pig::deploy::Controller<pig::model::Tiny, pig::model::ImageCodec>;
    CHECK_THROWS_WITH_AS(Other ctl2(path), doctest::Contains(path.c_str()), pig::Error);
  }
  ctl.reset();
  CHECK(ctl.step(obs)[0] == a0);
  pig::test::AllocScope scope;
  for (int t = 0; t < 50; ++t) {
    const float* a = ctl.step(obs);
    REQUIRE(std::abs(a[0]) <= 1.0f);
  }
  CHECK(scope.count() == 0);
  const float bad[5] = {0, std::nanf(""), 0, 0, 0};
  CHECK_THROWS_WITH_AS(ctl.step(bad), doctest::Contains("NaN or Inf"), pig::Error);
  Ctl empty;
  CHECK_THROWS_WITH_AS(empty.step(obs), doctest::Contains("no controller file"), pig::Error);
  for (const char* n : {"/policy.bin", "/corrupt.bin", "/agent.ckpt"}) std::remove((dir + n).c_str());
}

TEST_CASE("controller: prepare() between frames changes no action, a refused frame changes no state") {
  const std::string path = std::string(PIG_TEST_DATA_DIR) + "/policy_prepare.bin";
  Pig agent({}, 9);
  Batch b;
  pig::Rng rng(5);
  pig::test::fill_batch(b, rng);
  agent.train(b);
  using Ctl = pig::deploy::Controller<pig::model::Tiny, Vec5>;
  Ctl::save(path, agent.world_model().set.codec.enc, agent.world_model().set.rssm, agent.actor_critic().actor.set);
  for (bool sample : {false, true}) {
    CAPTURE(sample);
    Ctl plain(path, {sample, 77}), early(path, {sample, 77});
    CHECK_THROWS_WITH_AS(Ctl().prepare(), doctest::Contains("no controller file"), pig::Error);
    const float bad[5] = {0, 0, std::numeric_limits<float>::infinity(), 0, 0};
    std::size_t allocs = 0;
    for (int t = 0; t < 40; ++t) {
      CAPTURE(t);
      float obs[5];
      for (int i = 0; i < 5; ++i) obs[i] = float(std::cos(0.7 * t + 2 * i));
      if (t == 25) {  // a reset after prepare() must drop the prepared step
        early.prepare();
        plain.reset();
        early.reset();
      }
      if (t == 12) {  // refused after its prepare(); the next frame finds the state as it was
        early.prepare();
        CHECK_THROWS_WITH_AS(early.step(bad), doctest::Contains("NaN or Inf"), pig::Error);
      }
      pig::test::AllocScope scope;
      early.prepare();
      if (t % 3 == 0) early.prepare();  // a second call does nothing
      const float* e = early.step(obs);
      allocs += scope.count();
      const float* p = plain.step(obs);
      REQUIRE(e[0] == p[0]);
      REQUIRE(e[1] == p[1]);
    }
    CHECK(allocs == 0);
  }
  std::remove(path.c_str());
}

}  // namespace test_pig_agent
