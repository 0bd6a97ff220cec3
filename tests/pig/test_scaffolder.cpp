// SPDX-License-Identifier: MIT
// Scaffolder(Lag) on Tiny: the world-model loss with the full model (second
// encoder and decoder of o, Enc^+ of i, full heads on f^+, embed head) against
// central differences in double; the target actor in Nested Latent
// Imagination and the exploration actor in the full model against central
// differences on the frozen surrogate; which parts each imagined quantity
// depends on; the agent's updates and the alternating collection.

#include <doctest/doctest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "pig/agent/scaffolder.hpp"
#include "pig_fixture.hpp"

namespace test_scaffolder {

namespace {

using pig::test::abs_sum;
using pig::test::as_vector;
using pig::test::CfgD;
using pig::test::check_tensors;
using pig::test::fill_batch;
using pig::test::kPriv;
using pig::test::Vec5;
using WM = pig::model::PrivilegedWorldModel<CfgD, Vec5, kPriv, pig::model::ScaffolderVariant>;
using AC = pig::agent::ActorCritic<CfgD, WM>;
using XAC = pig::agent::ActorCritic<CfgD, pig::agent::ExploreView<WM>>;

struct Setup : pig::test::WorldModelSetup<WM> {
  Setup() : WorldModelSetup(41) {}
};

template <class Buf, class LossFn>
void check_all(Buf& params, const std::vector<double>& grads, LossFn&& loss, const char* what, double eps,
               double floor) {
  check_tensors(params, grads, loss, what, eps, floor, 5);
}

}  // namespace

TEST_CASE("scaffolder world model: loss gradient matches central differences, full model included") {
  Setup s;
  auto& w = s.ww->set;
  const auto m0 = WM::loss(s.wp.set, s.wcfg, s.rng, w);
  CHECK(m0.full_decoder > 0);
  CHECK(m0.priv_decoder > 0);
  CHECK(m0.naive_priv_decoder > 0);
  CHECK(m0.embed_pred > 0);
  w.frozen = true;
  s.wg.buffer.set_zero();
  WM::loss(s.wp.set, s.wcfg, s.rng, w);
  WM::backward(s.wp.set, s.wcfg, w, s.wg.set);
  check_all(s.wp.buffer, as_vector(s.wg.buffer), [&] { return WM::loss(s.wp.set, s.wcfg, s.rng, w).loss; }, "wm", 1e-5,
            1e-5);
  // Every group of the full model learns (the second encoder of o included).
  for (const char* g : {"fcodec.enc", "fcodec.dec", "pcodec.enc", "pcodec.dec", "prssm.", "reward.", "embed_head."})
    CHECK_MESSAGE(abs_sum(s.wg.buffer, g) > 0, g);
}

TEST_CASE("scaffolder world model: the reward, cost and continue heads read the full model only") {
  Setup s;
  auto& w = s.ww->set;
  w.frozen = true;
  // With every other loss off, the head losses train the full model and not the naive one.
  s.wcfg.kl = {0, 0, 0};
  s.wcfg.decoder_scale = 0;
  s.wcfg.priv_decoder_scale = 0;
  s.wcfg.embed_scale = 0;
  s.wg.buffer.set_zero();
  WM::loss(s.wp.set, s.wcfg, s.rng, w);
  WM::backward(s.wp.set, s.wcfg, w, s.wg.set);
  CHECK(abs_sum(s.wg.buffer, "reward.") > 0);
  CHECK(abs_sum(s.wg.buffer, "prssm.") > 0);
  CHECK(abs_sum(s.wg.buffer, "pcodec.enc") > 0);
  CHECK(abs_sum(s.wg.buffer, "fcodec.enc") > 0);
  CHECK(abs_sum(s.wg.buffer, "rssm.") == 0);
  CHECK(abs_sum(s.wg.buffer, "codec.") == 0);
}

TEST_CASE("scaffolder target actor (nested imagination): gradients match central differences (frozen draws)") {
  Setup s;
  auto ac = pig::test::perturbed_actor_critic<AC>(s.rng);
  ac->select_starts(s.ww->set, s.rng);
  ac->loss_and_grads(s.wp.set, s.rng);
  ac->work->set.frozen = true;
  ac->loss_and_grads(s.wp.set, s.rng);
  const auto ga = as_vector(ac->actor_g.buffer), gc = as_vector(ac->critic_g.buffer), gcc = as_vector(ac->cost_critic_g.buffer);
  check_all(ac->actor.buffer, ga, [&] { return ac->evaluate(s.wp.set, s.rng).actor_loss; }, "actor", 1e-6, 1e-7);
  check_all(ac->critic.buffer, gc, [&] { return ac->evaluate(s.wp.set, s.rng).critic_loss; }, "critic", 1e-6, 1e-7);
  check_all(ac->cost_critic.buffer, gcc, [&] { return ac->evaluate(s.wp.set, s.rng).cost_critic_loss; },
            "cost critic", 1e-6, 1e-7);
  double nz = 0;
  for (double v : ga) nz += std::abs(v);
  CHECK(nz > 0);
}

TEST_CASE("scaffolder target actor: imagined rewards come from f^+, critics read both states") {
  Setup s;
  auto ac = pig::test::perturbed_actor_critic<AC>(s.rng);
  ac->select_starts(s.ww->set, s.rng);
  ac->loss_and_grads(s.wp.set, s.rng);
  auto& w = ac->work->set;
  w.frozen = true;  // actions fixed: the full model's trajectory no longer depends on the naive one
  const auto m0 = ac->evaluate(s.wp.set, s.rng);
  std::vector<double> r0(w.r.data, w.r.data + decltype(w.r)::size), v0(w.v.data, w.v.data + decltype(w.v)::size);
  pig::for_each_tensor(s.wp.set.rssm, [&](const std::string&, auto& t) {
    for (int i = 0; i < t.size; ++i) t.data[i] += 0.3;
  });
  ac->evaluate(s.wp.set, s.rng);
  CHECK(std::vector<double>(w.r.data, w.r.data + decltype(w.r)::size) == r0);
  CHECK(std::vector<double>(w.v.data, w.v.data + decltype(w.v)::size) != v0);
  CHECK(std::isfinite(m0.actor_loss));
}

TEST_CASE("scaffolder exploration actor (full model): gradients match central differences (frozen draws)") {
  Setup s;
  auto xac = pig::test::perturbed_actor_critic<XAC>(s.rng);
  xac->select_starts(s.ww->set, s.rng);
  xac->loss_and_grads(s.wp.set, s.rng);
  xac->work->set.frozen = true;
  xac->loss_and_grads(s.wp.set, s.rng);
  const auto ga = as_vector(xac->actor_g.buffer), gc = as_vector(xac->critic_g.buffer),
             gcc = as_vector(xac->cost_critic_g.buffer);
  check_all(xac->actor.buffer, ga, [&] { return xac->evaluate(s.wp.set, s.rng).actor_loss; }, "actor", 1e-6, 1e-7);
  check_all(xac->critic.buffer, gc, [&] { return xac->evaluate(s.wp.set, s.rng).critic_loss; }, "critic", 1e-6,
            1e-7);
  check_all(xac->cost_critic.buffer, gcc, [&] { return xac->evaluate(s.wp.set, s.rng).cost_critic_loss; },
            "cost critic", 1e-6, 1e-7);
  // Its starts are the full posteriors: the imagined feature is f^+ of the batch.
  auto& w = xac->work->set;
  const auto& fplus = s.ww->set.pw.seq.feat;
  for (int r = 0; r < WM::F; ++r) CHECK(w.feat(r, 0) == fplus(r, w.perm[0]));
  // The naive model is not part of it.
  const double l0 = xac->evaluate(s.wp.set, s.rng).actor_loss;
  pig::for_each_tensor(s.wp.set.rssm, [&](const std::string&, auto& t) {
    for (int i = 0; i < t.size; ++i) t.data[i] += 0.3;
  });
  CHECK(xac->evaluate(s.wp.set, s.rng).actor_loss == l0);
}

namespace {
using Agent = pig::agent::Scaffolder<pig::model::Tiny, Vec5, kPriv>;
using Batch = pig::train::ReplayBatch<pig::test::PrivSpec, pig::model::Tiny::batch, pig::model::Tiny::seq>;
}  // namespace

TEST_CASE("scaffolder agent: a few updates, every loss term finite, both actors trained") {
  Agent agent({}, 3);
  Batch b;
  pig::Rng rng(1);
  const std::vector<float> x0(agent.explore_actor_critic().actor.buffer.data(),
                              agent.explore_actor_critic().actor.buffer.data() +
                                  agent.explore_actor_critic().actor.buffer.size());
  for (int i = 0; i < 6; ++i) {
    fill_batch(b, rng);
    const auto m = agent.train(b);
    for (double v : {m.wm.loss, m.wm.kl, m.wm.decoder, m.wm.reward, m.wm.cost, m.wm.cont, m.wm.priv_kl,
                     m.wm.priv_decoder, m.wm.naive_priv_decoder, m.wm.embed_pred, m.wm.full_decoder,
                     m.ac.actor_loss, m.ac.critic_loss, m.ac.cost_critic_loss, m.ac.entropy, m.explore.actor_loss,
                     m.explore.critic_loss, m.explore.cost_critic_loss, m.explore.entropy, m.explore.penalty,
                     m.wm_grad_norm})
      REQUIRE(std::isfinite(v));
    REQUIRE(m.wm.full_decoder > 0);
    REQUIRE(m.explore.entropy != 0);
  }
  const auto& xb = agent.explore_actor_critic().actor.buffer;
  CHECK(std::vector<float>(xb.data(), xb.data() + xb.size()) != x0);
}

TEST_CASE("scaffolder agent: collection alternates episodes between the actors, only the explorer reads i") {
  // Two identical agents collect the same episodes with different privileged
  // vectors and the same random draws: their actions differ exactly in the
  // episodes the exploration actor collects.
  auto make = [] {
    auto a = std::make_unique<Agent>(pig::agent::SafeDreamerConfig{}, 4);
    Batch b;
    pig::Rng rng(2);
    fill_batch(b, rng);
    a->train(b);
    return a;
  };
  auto x = make(), y = make();
  const float obs[5] = {0.1f, -0.4f, 0.2f, 1.0f, 0.0f};
  const float priv_x[kPriv] = {1, 2, 3, 4}, priv_y[kPriv] = {-3, 0.5f, 7, -1};
  std::uint64_t seed = 100;
  for (int episode = 0; episode < 4; ++episode) {
    const bool explorer = episode % 2 == 0;  // π^+ collects the first episode
    bool differ = false;
    for (int t = 0; t < 3; ++t) {
      float ax[2], ay[2];
      x->rng() = pig::Rng(seed);
      y->rng() = pig::Rng(seed);
      ++seed;
      x->act_collect(obs, priv_x, t == 0, true, ax);
      y->act_collect(obs, priv_y, t == 0, true, ay);
      REQUIRE(x->exploring() == explorer);
      differ = differ || ax[0] != ay[0] || ax[1] != ay[1];
    }
    INFO("episode ", episode);
    CHECK(differ == explorer);
  }
}

}  // namespace test_scaffolder
