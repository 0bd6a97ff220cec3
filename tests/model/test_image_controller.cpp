// SPDX-License-Identifier: MIT
// The deployed controller on camera frames: it packs the image encoder's
// kernels once per load (Policy::freeze_encoder) instead of once per step, and
// must still give the actions of the training-time policy, which packs them on
// every call; an edit through params() must reach the next step. The agents
// pack once per update: after train() their next step acts on the new kernels.
// A bf16 controller (nn::Weights::Bf16, and Bf16Conv with the encoder's
// convolutions in bf16 as well) gives a policy of the same weights' actions
// bit for bit and stays within the rounding of the float controller.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "alloc_counter.hpp"
#include "pig/agent/policy.hpp"
#include "pig/agent/safe_dreamer.hpp"
#include "pig/deploy/controller.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/model/world_model.hpp"
#include "pig/train/replay.hpp"

namespace test_image_controller {

namespace {
using Cfg = pig::model::Tiny;
using WM = pig::model::WorldModel<Cfg, pig::model::ImageCodec>;
using Ctl = pig::deploy::Controller<Cfg, pig::model::ImageCodec>;
using Pol = pig::agent::Policy<WM, Ctl::Actor, 1>;
constexpr int kFrame = WM::Obs;

/// A frame that changes with t: a moving gradient plus a pseudo-random texture.
void frame_at(int t, std::uint8_t* f) {
  for (int i = 0; i < kFrame; ++i) f[i] = static_cast<std::uint8_t>((i * 13 + t * 29 + (i * i) % 17) % 256);
}

/// A world model and actor from their init, moved away from the init's zero
/// output layers and unit norms so that every part moves the action, and
/// their deployed parts written to `path`.
void init_and_save(const std::string& path, std::uint64_t seed, pig::Bound<WM::Params>& wm,
                   pig::Bound<Ctl::Actor::Params>& actor) {
  pig::Rng rng(seed);
  WM::init(wm.set, rng);
  Ctl::Actor::init(actor.set, rng, 1.0);
  for (std::size_t i = 0; i < wm.buffer.size(); ++i) wm.buffer.data()[i] += float(0.05 * rng.normal());
  for (std::size_t i = 0; i < actor.buffer.size(); ++i) actor.buffer.data()[i] += float(0.05 * rng.normal());
  Ctl::save(path, wm.set.codec.enc, wm.set.rssm, actor.set);
}
}  // namespace

TEST_CASE("image controller: packed-once kernels give the training-time policy's actions, params() edits count") {
  static_assert(pig::PackedLhs<float, 4, 48, 64>::blocked && pig::PackedLhs<float, 8, 64, 16>::blocked,
                "Tiny's two encoder stages must run on packed kernels at batch 1 for this test to mean anything");
  const std::string path = std::string(PIG_TEST_DATA_DIR) + "/image_policy.bin";
  pig::Bound<WM::Params> wm;
  pig::Bound<Ctl::Actor::Params> actor;
  init_and_save(path, 31, wm, actor);

  for (bool sample : {false, true}) {
    CAPTURE(sample);
    Ctl ctl(path, {sample, 9});
    Pol pol;
    pig::Rng r(9);
    std::vector<std::uint8_t> frame(kFrame);
    std::size_t allocs = 0;
    for (int t = 0; t < 12; ++t) {
      CAPTURE(t);
      frame_at(t, frame.data());
      WM::Codec::load_frames(frame.data(), pol.work().obs);
      const bool first[1] = {t == 0};
      float a[WM::A];
      pol.act(wm.set, actor.set, first, r, sample, a);
      pig::test::AllocScope scope;
      const float* c = ctl.step(frame.data());
      if (t > 0) allocs += scope.count();
      for (int i = 0; i < WM::A; ++i) REQUIRE(c[i] == a[i]);
      REQUIRE(ctl.state().embed.map() == pol.work().embed.map());
    }
    CHECK(allocs == 0);

    // An edit of the first kernel through params(): the next step packs again.
    // The policy reads the edited kernel directly, so a stale packed copy in
    // the controller would show as a different embedding.
    float& w3 = wm.set.codec.enc.stage<0>().conv.w.data[3];
    const float kept = w3;
    ctl.params().enc.stage<0>().conv.w.data[3] = kept + 0.25f;
    w3 = kept + 0.25f;
    frame_at(12, frame.data());
    WM::Codec::load_frames(frame.data(), pol.work().obs);
    const bool first[1] = {false};
    float a[WM::A];
    pol.act(wm.set, actor.set, first, r, sample, a);
    const float* c = ctl.step(frame.data());
    for (int i = 0; i < WM::A; ++i) CHECK(c[i] == a[i]);
    CHECK(ctl.state().embed.map() == pol.work().embed.map());
    w3 = kept;  // exactly: the next pass loads the file's kernel again
  }
  std::remove(path.c_str());
}

/// A controller of weights Wt against a Policy of the same Wt (bit for bit,
/// the embedding included) and against the float controller (within the
/// weights' relative rounding of at most 2^-8; Bf16Conv also rounds the
/// encoder's image side, which changes the embedding: on this random policy
/// not the sampled or modal categorical state, so not h or the actions).
template <pig::nn::Weights Wt>
void check_bf16_controller(const std::string& file) {
  using CtlB = pig::deploy::Controller<Cfg, pig::model::ImageCodec, Wt>;
  using PolB = pig::agent::Policy<WM, Ctl::Actor, 1, Wt>;
  const std::string path = std::string(PIG_TEST_DATA_DIR) + "/" + file;
  pig::Bound<WM::Params> wm;
  pig::Bound<Ctl::Actor::Params> actor;
  init_and_save(path, 47, wm, actor);

  for (bool sample : {false, true}) {
    CAPTURE(sample);
    CtlB ctl(path, {sample, 3});
    Ctl ctl_f(path, {sample, 3});
    pig::deploy::Controller<Cfg, pig::model::ImageCodec, pig::nn::Weights::Bf16> ctl_b(path, {sample, 3});
    PolB pol;
    pig::Rng r(3);
    std::vector<std::uint8_t> frame(kFrame);
    std::size_t allocs = 0;
    double worst_action = 0, worst_h = 0, worst_embed_vs_bf16 = 0;
    for (int t = 0; t < 12; ++t) {
      CAPTURE(t);
      frame_at(t, frame.data());
      WM::Codec::load_frames(frame.data(), pol.work().obs);
      const bool first[1] = {t == 0};
      float a[WM::A];
      pol.act(wm.set, actor.set, first, r, sample, a);  // copies made per call
      pig::test::AllocScope scope;
      const float* c = ctl.step(frame.data());
      if (t > 0) allocs += scope.count();
      for (int i = 0; i < WM::A; ++i) REQUIRE(c[i] == a[i]);
      REQUIRE(ctl.state().h.map() == pol.work().h.map());
      REQUIRE(ctl.state().embed.map() == pol.work().embed.map());
      const float* f = ctl_f.step(frame.data());
      for (int i = 0; i < WM::A; ++i) worst_action = std::max(worst_action, double(std::abs(c[i] - f[i])));
      worst_h = std::max(worst_h, double((ctl.state().h.map() - ctl_f.state().h.map()).cwiseAbs().maxCoeff()));
      ctl_b.step(frame.data());
      worst_embed_vs_bf16 = std::max(
          worst_embed_vs_bf16, double((ctl.state().embed.map() - ctl_b.state().embed.map()).cwiseAbs().maxCoeff()));
    }
    CHECK(allocs == 0);
    // The two controllers stay close over the episode, yet the bf16 one is
    // not the float one; only Bf16Conv's encoder differs from Bf16's.
    CAPTURE(worst_action);
    CAPTURE(worst_h);
    CAPTURE(worst_embed_vs_bf16);
    CHECK(worst_h > 0);
    CHECK(worst_h < 0.02);
    CHECK(worst_action < 0.02);
    CHECK((worst_embed_vs_bf16 > 0) == (Wt == pig::nn::Weights::Bf16Conv));

    // An edit of an actor weight through params(): the next step makes the
    // copies again (a stale copy would keep the old action).
    float* w_ctl = nullptr;
    pig::for_each_tensor(ctl.params().actor, [&](const std::string&, auto& t) {
      if (w_ctl == nullptr) w_ctl = t.data;
    });
    float* w_pol = nullptr;
    pig::for_each_tensor(actor.set, [&](const std::string&, auto& t) {
      if (w_pol == nullptr) w_pol = t.data;
    });
    float kept[16];
    for (int i = 0; i < 16; ++i) {
      kept[i] = w_pol[i];
      w_ctl[i] += 0.75f;
      w_pol[i] += 0.75f;
    }
    frame_at(12, frame.data());
    WM::Codec::load_frames(frame.data(), pol.work().obs);
    const bool first[1] = {false};
    float a[WM::A];
    pol.act(wm.set, actor.set, first, r, sample, a);
    const float* c = ctl.step(frame.data());
    for (int i = 0; i < WM::A; ++i) CHECK(c[i] == a[i]);
    for (int i = 0; i < 16; ++i) w_pol[i] = kept[i];  // exactly: the next pass loads the file's weights
  }
  std::remove(path.c_str());
}

TEST_CASE("bf16 controller: a bf16 policy's actions bit for bit, the float controller's within rounding") {
  check_bf16_controller<pig::nn::Weights::Bf16>("image_policy_bf16.bin");
}

TEST_CASE("bf16conv controller: a bf16conv policy's actions bit for bit, the float controller's within rounding") {
  check_bf16_controller<pig::nn::Weights::Bf16Conv>("image_policy_bf16conv.bin");
}

TEST_CASE("image agent: act packs the encoder once per update and acts on the current parameters") {
  using Agent = pig::agent::SafeDreamer<Cfg, pig::model::ImageCodec>;
  using Spec = pig::train::ReplaySpec<kFrame, 0, 0, Cfg::action>;
  using Batch = pig::train::ReplayBatch<Spec, Agent::WM::B, Agent::WM::T>;
  static_assert(std::is_same_v<Agent::Pol, pig::agent::Policy<WM, Agent::Actor, 1>>);
  Agent agent({}, 21);
  // References for the whole test: world_model() and policy() themselves drop
  // the packed copy, so the updates below must be what makes the agent pack again.
  auto& wm = agent.world_model();
  const auto& agent_work = agent.policy().work();
  auto batch = std::make_unique<Batch>();
  pig::Rng rng(5);
  std::vector<std::uint8_t> frame(kFrame);
  std::vector<float> obs(kFrame);
  for (int round = 0; round < 3; ++round) {
    CAPTURE(round);
    Agent::Pol pol;  // packs the current kernels on every call
    pig::Rng unused(0);
    for (int t = 0; t < 3; ++t) {
      CAPTURE(t);
      frame_at(10 * round + t, frame.data());
      WM::Codec::load_frames(frame.data(), pol.work().obs);
      for (int i = 0; i < kFrame; ++i) obs[static_cast<std::size_t>(i)] = pol.work().obs(i, 0);
      float a[WM::A], b[WM::A];
      agent.act(obs.data(), t == 0, false, a);
      const bool first[1] = {t == 0};
      pol.act(wm.set, agent.deployed_actor().set, first, unused, false, b);
      for (int i = 0; i < WM::A; ++i) REQUIRE(a[i] == b[i]);
    }
    // The embedding of the last frame: a stale packed encoder would differ here
    // even where the action's mode happened not to.
    CHECK(agent_work.embed.map() == pol.work().embed.map());
    // An update moves every encoder kernel; the next act() must see it.
    const float before = wm.set.codec.enc.stage<0>().conv.w.data[5];
    for (auto& v : batch->image) v = static_cast<std::uint8_t>(rng.below(256));
    for (auto& v : batch->action) v = static_cast<float>(rng.uniform(-1, 1));
    for (std::size_t j = 0; j < batch->reward.size(); ++j) {
      batch->reward[j] = static_cast<float>(rng.uniform());
      batch->cost[j] = static_cast<float>(rng.below(2));
      batch->is_first[j] = j < std::size_t(Agent::WM::B);
    }
    agent.train(*batch);
    REQUIRE(wm.set.codec.enc.stage<0>().conv.w.data[5] != before);
  }
}

namespace {
struct StepPair {
  using Scalar = float;
  WM::R::ImgCache<1> full, deter;
  pig::Tensor<float, WM::D, 1> h;
  pig::Tensor<float, WM::SK, 1> z;
  pig::Tensor<float, WM::A, 1> a;
  template <class F>
  void each(F&& f) {
    f("full", full);
    f("deter", deter);
    f("h", h);
    f("z", z);
    f("a", a);
  }
};
}  // namespace

TEST_CASE("rssm: the acting policy's deter_step gives img_step's h' and leaves the prior alone") {
  pig::Bound<WM::Params> wm;
  pig::Rng rng(8);
  WM::init(wm.set, rng);
  for (std::size_t i = 0; i < wm.buffer.size(); ++i) wm.buffer.data()[i] += float(0.05 * rng.normal());
  pig::Bound<StepPair> sp;
  auto& s = sp.set;
  for (int i = 0; i < s.h.size; ++i) s.h.data[i] = float(rng.uniform(-1, 1));
  for (int i = 0; i < s.z.size; ++i) s.z.data[i] = i % Cfg::classes == 3 ? 1.0f : 0.0f;  // one-hot per group
  for (int i = 0; i < s.a.size; ++i) s.a.data[i] = float(rng.uniform(-1, 1));
  s.deter.prior.map().setConstant(std::numeric_limits<float>::quiet_NaN());
  WM::R::img_step(wm.set.rssm, s.h.map(), s.z.map(), s.a.map(), s.full);
  WM::R::deter_step(wm.set.rssm, s.h.map(), s.z.map(), s.a.map(), s.deter);
  CHECK(s.deter.h.map() == s.full.h.map());
  CHECK(s.full.prior.map().allFinite());
  CHECK(s.deter.prior.map().array().isNaN().all());
  // h' depends on every input (a step that dropped one would still agree above
  // only by accident of a zero weight).
  const auto h1 = s.full.h.map().eval();
  s.a.data[0] += 0.5f;
  WM::R::deter_step(wm.set.rssm, s.h.map(), s.z.map(), s.a.map(), s.deter);
  CHECK((s.deter.h.map() - h1).cwiseAbs().maxCoeff() > 1e-6f);
}

}  // namespace test_image_controller
