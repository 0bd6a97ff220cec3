// SPDX-License-Identifier: MIT
// Distill(Lag) on Tiny: the world-model loss of the teacher's privileged model
// and the student's naive model against central differences in double; the
// student's distillation loss against central differences and its fit to the
// teacher; the agent's updates, the student's independence from i and the
// alternating collection.

#include <doctest/doctest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "pig/agent/distill.hpp"
#include "pig_fixture.hpp"

namespace test_distill {

namespace {

using pig::test::abs_sum;
using pig::test::as_vector;
using pig::test::CfgD;
using pig::test::check_tensors;
using pig::test::fill_batch;
using pig::test::kPriv;
using pig::test::Vec5;
using WM = pig::model::PrivilegedWorldModel<CfgD, Vec5, kPriv, pig::model::DistillVariant>;
using Student = pig::agent::StudentDistill<CfgD, WM>;

struct Setup : pig::test::WorldModelSetup<WM> {
  Setup() : WorldModelSetup(51) {}
};

template <class Buf, class LossFn>
void check_all(Buf& params, const std::vector<double>& grads, LossFn&& loss, const char* what, double eps,
               double floor) {
  check_tensors(params, grads, loss, what, eps, floor, 7);
}

}  // namespace

TEST_CASE("distill world model: loss gradient matches central differences, the heads train only the teacher's model") {
  Setup s;
  auto& w = s.ww->set;
  w.frozen = true;
  s.wg.buffer.set_zero();
  WM::loss(s.wp.set, s.wcfg, s.rng, w);
  WM::backward(s.wp.set, s.wcfg, w, s.wg.set);
  check_all(s.wp.buffer, as_vector(s.wg.buffer), [&] { return WM::loss(s.wp.set, s.wcfg, s.rng, w).loss; }, "wm", 1e-5,
            1e-5);
  // Heads alone: the privileged side learns, the naive side does not.
  s.wcfg.kl = {0, 0, 0};
  s.wcfg.decoder_scale = 0;
  s.wcfg.priv_decoder_scale = 0;
  s.wg.buffer.set_zero();
  WM::loss(s.wp.set, s.wcfg, s.rng, w);
  WM::backward(s.wp.set, s.wcfg, w, s.wg.set);
  CHECK(abs_sum(s.wg.buffer, "prssm.") > 0);
  CHECK(abs_sum(s.wg.buffer, "pcodec.enc") > 0);
  CHECK(abs_sum(s.wg.buffer, "rssm.") == 0);
  CHECK(abs_sum(s.wg.buffer, "codec.") == 0);
}

TEST_CASE("distill student: loss gradient matches central differences and the student fits the teacher") {
  Setup s;
  pig::Bound<Student::Actor::Params> teacher, student;
  pig::Bound<Student::Actor::Grads> g;
  Student::Actor::init(teacher.set, s.rng, 1.0);
  Student::Actor::init(student.set, s.rng, 1.0);
  for (std::size_t i = 0; i < teacher.buffer.size(); ++i) teacher.buffer.data()[i] += 0.3 * s.rng.normal();
  auto sw = std::make_unique<pig::Bound<Student::Work>>();
  Student::load(s.ww->set, teacher.set, sw->set);
  // The labels are the teacher's mode on f^+ of each record, in [-1, 1].
  CHECK(sw->set.target.map().cwiseAbs().maxCoeff() <= 1.0);
  CHECK(sw->set.target.map().cwiseAbs().maxCoeff() > 0.0);
  const double l0 = Student::loss(student.set, sw->set);
  g.buffer.set_zero();
  Student::backward(student.set, sw->set, g.set);
  check_all(student.buffer, as_vector(g.buffer), [&] { return Student::loss(student.set, sw->set); }, "student", 1e-6,
            1e-7);
  // Adam on the fixed batch: the loss falls and the means approach the labels.
  pig::AdamGroup<Student::Actor::Params> opt("student", pig::AdamConfig{1e-3, 0.9, 0.999, 1e-8, 100.0});
  auto mean_err = [&] {
    Student::loss(student.set, sw->set);
    return (sw->set.ns.mean.map() - sw->set.target.map()).cwiseAbs().mean();
  };
  const double e0 = mean_err();
  double l = l0;
  for (int k = 0; k < 300; ++k) {
    l = Student::loss(student.set, sw->set);
    g.buffer.set_zero();
    Student::backward(student.set, sw->set, g.set);
    opt.step(student.buffer, g.buffer);
  }
  INFO("loss ", l0, " -> ", l, ", mean error ", e0, " -> ", mean_err());
  CHECK(l < l0 - 1.0);
  CHECK(mean_err() < 0.25 * e0);
}

namespace {
using Agent = pig::agent::Distill<pig::model::Tiny, Vec5, kPriv>;
using Batch = pig::train::ReplayBatch<pig::test::PrivSpec, pig::model::Tiny::batch, pig::model::Tiny::seq>;
}  // namespace

TEST_CASE("distill agent: a few updates, every loss term finite, the student ignores i, the teacher reads it") {
  auto make = [] {
    auto a = std::make_unique<Agent>(pig::agent::SafeDreamerConfig{}, 6);
    Batch b;
    pig::Rng rng(3);
    for (int i = 0; i < 4; ++i) {
      fill_batch(b, rng);
      const auto m = a->train(b);
      for (double v : {m.wm.loss, m.wm.kl, m.wm.decoder, m.wm.reward, m.wm.cost, m.wm.priv_kl, m.wm.priv_decoder,
                       m.ac.actor_loss, m.ac.entropy, m.explore.actor_loss, m.explore.critic_loss,
                       m.explore.cost_critic_loss, m.wm_grad_norm})
        REQUIRE(std::isfinite(v));
    }
    return a;
  };
  auto x = make(), y = make();
  const float obs[5] = {0.1f, -0.4f, 0.2f, 1.0f, 0.0f};
  const float priv_x[kPriv] = {1, 2, 3, 4}, priv_y[kPriv] = {-3, 0.5f, 7, -1};
  std::uint64_t seed = 200;
  for (int episode = 0; episode < 4; ++episode) {
    const bool teacher = episode % 2 == 0;
    bool differ = false;
    for (int t = 0; t < 3; ++t) {
      float ax[2], ay[2];
      x->rng() = pig::Rng(seed);
      y->rng() = pig::Rng(seed);
      ++seed;
      x->act_collect(obs, priv_x, t == 0, true, ax);
      y->act_collect(obs, priv_y, t == 0, true, ay);
      REQUIRE(x->exploring() == teacher);
      differ = differ || ax[0] != ay[0] || ax[1] != ay[1];
    }
    INFO("episode ", episode);
    CHECK(differ == teacher);
  }
}

}  // namespace test_distill
