// SPDX-License-Identifier: MIT
// Actor-critic in imagination on Tiny (double): the actor loss (through the
// dynamics, heads, critics, λ-returns and the augmented Lagrangian) and both
// critic losses against central differences on the frozen surrogate; the
// world model is untouched by the update; no allocation per update.

#include <doctest/doctest.h>

#include <memory>
#include <vector>

#include "alloc_counter.hpp"
#include "gradcheck.hpp"
#include "pig/agent/actor_critic.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/model/world_model.hpp"
#include "pig/train/replay.hpp"

namespace test_actor_critic {

namespace {

template <class Cfg, int F>
using Vec5 = pig::model::VectorCodec<Cfg, 5, F>;
using Cfg = pig::model::WithScalar<pig::model::Tiny, double>;
using WM = pig::model::WorldModel<Cfg, Vec5>;
using AC = pig::agent::ActorCritic<Cfg, WM>;
using Spec = pig::train::ReplaySpec<0, 5, 0, 2>;

struct Setup {
  pig::Bound<WM::Params> wp;
  std::unique_ptr<pig::Bound<WM::Work>> ww = WM::make_work();
  pig::train::ReplayBatch<Spec, WM::B, WM::T> batch;
  WM::LossConfig wcfg;
  pig::agent::ActorCriticConfig cfg;
  std::unique_ptr<AC> ac;
  pig::Rng rng{21};
  explicit Setup(pig::agent::Constraint constraint = pig::agent::Constraint::Augmented,
                 pig::agent::CostEstimator estimator = pig::agent::CostEstimator::Mean) {
    WM::init(wp.set, rng);
    for (std::size_t i = 0; i < wp.buffer.size(); ++i) wp.buffer.data()[i] += 0.1 * rng.normal();
    for (auto& v : batch.vec) v = float(rng.normal());
    for (auto& a : batch.action) a = float(rng.uniform(-1, 1));
    for (std::size_t j = 0; j < batch.reward.size(); ++j) {
      batch.reward[j] = float(rng.normal());
      batch.is_first[j] = j < std::size_t(WM::B);
      batch.is_terminal[j] = 0;
    }
    WM::load(batch, ww->set);
    WM::loss(wp.set, wcfg, rng, ww->set);
    cfg.lagrangian.cost_limit = 0.0;  // keep the penalty active
    cfg.lagrangian.lambda0 = 0.5;
    cfg.lagrangian.mu0 = 0.2;
    cfg.lagrangian.estimator = estimator;
    cfg.constraint = constraint;
    cfg.pid.cost_limit = 0.0;
    cfg.actent = 0.05;  // large enough that the entropy path shows in the check
    cfg.gamma = 0.9;
    ac = std::make_unique<AC>(cfg, rng);
    // Move the zero-initialised critics off their symmetric start.
    for (auto* b : {&ac->actor.buffer, &ac->critic.buffer, &ac->cost_critic.buffer})
      for (std::size_t i = 0; i < b->size(); ++i) b->data()[i] += 0.1 * rng.normal();
    ac->critic_slow.update(ac->critic.buffer);
    ac->cost_critic_slow.update(ac->cost_critic.buffer);
    ac->select_starts(ww->set, rng);
  }
};

template <class Buf, class Grad, class LossFn>
void check_all(Buf& params, const Grad& grads, LossFn&& loss, const char* what) {
  std::size_t i = 0;
  for (const auto& t : params.tensors()) {
    const std::size_t n = static_cast<std::size_t>(t.rows * t.cols);
    auto r = pig::test::check_gradient(params.data() + t.offset, grads.data() + t.offset, n, loss, 1e-6, 8, 7 + i++,
                                       1e-7);
    INFO(what, " ", t.name, " analytic ", r.worst_analytic, " numeric ", r.worst_numeric);
    CHECK(r.max_rel_error < 1e-4);
    CHECK(r.nonzero > 0);
  }
}

}  // namespace

TEST_CASE("actor-critic: actor and critic gradients match central differences (frozen draws)") {
  Setup s;
  auto m0 = s.ac->loss_and_grads(s.wp.set, s.rng);  // draws, advances λ/μ once, sets the scale
  CHECK(std::isfinite(m0.actor_loss));
  CHECK(m0.penalty != 0.0);
  auto& w = s.ac->work->set;
  w.frozen = true;
  const auto m1 = s.ac->loss_and_grads(s.wp.set, s.rng);
  CHECK(std::isfinite(m1.critic_loss));
  std::vector<double> ga(s.ac->actor_g.buffer.data(), s.ac->actor_g.buffer.data() + s.ac->actor_g.buffer.size());
  std::vector<double> gc(s.ac->critic_g.buffer.data(), s.ac->critic_g.buffer.data() + s.ac->critic_g.buffer.size());
  std::vector<double> gcc(s.ac->cost_critic_g.buffer.data(),
                          s.ac->cost_critic_g.buffer.data() + s.ac->cost_critic_g.buffer.size());
  struct Raw {
    const std::vector<double>& v;
    const double* data() const { return v.data(); }
  };
  check_all(s.ac->actor.buffer, Raw{ga}, [&] { return s.ac->evaluate(s.wp.set, s.rng).actor_loss; }, "actor");
  check_all(s.ac->critic.buffer, Raw{gc}, [&] { return s.ac->evaluate(s.wp.set, s.rng).critic_loss; }, "critic");
  check_all(s.ac->cost_critic.buffer, Raw{gcc}, [&] { return s.ac->evaluate(s.wp.set, s.rng).cost_critic_loss; },
            "cost critic");
}

TEST_CASE("actor-critic: the dynamics and penalty paths both carry gradient") {
  Setup s;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  auto& w = s.ac->work->set;
  w.frozen = true;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  std::vector<double> full(s.ac->actor_g.buffer.data(), s.ac->actor_g.buffer.data() + s.ac->actor_g.buffer.size());
  // Turn the penalty off (same frozen trajectory): the actor gradient changes.
  s.ac->cfg.safe = false;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  double diff = 0, norm = 0;
  for (std::size_t i = 0; i < full.size(); ++i) {
    diff += std::abs(full[i] - s.ac->actor_g.buffer.data()[i]);
    norm += std::abs(s.ac->actor_g.buffer.data()[i]);
  }
  CHECK(diff > 1e-9);
  CHECK(norm > 1e-9);
}

TEST_CASE("actor-critic: update leaves the world model alone, moves λ, allocates nothing") {
  Setup s;
  std::vector<double> before(s.wp.buffer.data(), s.wp.buffer.data() + s.wp.buffer.size());
  s.ac->update(s.wp.set, s.ww->set, s.rng);
  const double lam1 = s.ac->lagrangian.lambda;
  pig::test::AllocScope scope;
  pig::agent::ActorCriticMetrics m;
  for (int i = 0; i < 20; ++i) m = s.ac->update(s.wp.set, s.ww->set, s.rng);
  CHECK(scope.count() == 0);
  CHECK(std::isfinite(m.actor_loss));
  CHECK(std::isfinite(m.critic_loss));
  CHECK(s.ac->lagrangian.lambda != lam1);
  for (std::size_t i = 0; i < before.size(); ++i) REQUIRE(s.wp.buffer.data()[i] == before[i]);
}

TEST_CASE("actor-critic: under the PID Lagrangian the actor pays the current price, updates keep it, episodes move it") {
  Setup s(pig::agent::Constraint::Pid);
  s.ac->pid.penalty = 0.7;  // as after some episodes
  const auto m0 = s.ac->loss_and_grads(s.wp.set, s.rng);
  CHECK(m0.lambda == doctest::Approx(0.7));
  CHECK(m0.mu == 0.0);
  CHECK(m0.j_c > 0.0);
  CHECK(m0.penalty == doctest::Approx(0.7 * m0.j_c));  // d = 0
  auto& w = s.ac->work->set;
  w.frozen = true;
  s.ac->loss_and_grads(s.wp.set, s.rng);
  std::vector<double> ga(s.ac->actor_g.buffer.data(), s.ac->actor_g.buffer.data() + s.ac->actor_g.buffer.size());
  struct Raw {
    const std::vector<double>& v;
    const double* data() const { return v.data(); }
  };
  check_all(s.ac->actor.buffer, Raw{ga}, [&] { return s.ac->evaluate(s.wp.set, s.rng).actor_loss; }, "actor (pid)");
  w.frozen = false;
  for (int i = 0; i < 3; ++i) s.ac->update(s.wp.set, s.ww->set, s.rng);
  CHECK(s.ac->pid.penalty == 0.7);
  CHECK(s.ac->lagrangian.lambda == 0.5);  // the augmented multiplier is not advanced under PID
  // One episode of cost 5 against d = 0 with the default gains: I = 0.001 + 0.1·5.
  s.ac->end_episode(5.0);
  CHECK(s.ac->pid.penalty == doctest::Approx(0.501));
  CHECK(s.ac->multiplier() == doctest::Approx(0.501));
  CHECK(s.ac->quadratic_weight() == 0.0);  // what Distill logs as mu: PID has no μ
  // The augmented Lagrangian ignores episodes.
  Setup a;
  const double lam = a.ac->lagrangian.lambda;
  a.ac->end_episode(5.0);
  CHECK(a.ac->lagrangian.lambda == lam);
  CHECK(a.ac->pid.penalty == 0.0);
  CHECK(a.ac->quadratic_weight() > 0.0);
}

TEST_CASE("actor-critic: J_c is the mean cost return under the mean estimator and H times it under the pessimistic sum") {
  // cost_return_mean averages C^λ over all H x N entries, so the mean estimator's
  // (1/N) Σ_n (1/H) Σ_k C^λ_{k,n} equals it and the sum's (1/N) Σ_n Σ_k is H times it.
  constexpr int H = Cfg::horizon;
  for (auto c : {pig::agent::Constraint::Augmented, pig::agent::Constraint::Pid}) {
    Setup mean(c, pig::agent::CostEstimator::Mean);
    const auto mm = mean.ac->evaluate(mean.wp.set, mean.rng);
    CHECK(mm.cost_return_mean != 0.0);
    CHECK(mm.j_c == doctest::Approx(mm.cost_return_mean).epsilon(1e-12));
    Setup sum(c, pig::agent::CostEstimator::PessimisticSum);
    const auto ms = sum.ac->evaluate(sum.wp.set, sum.rng);
    CHECK(ms.j_c == doctest::Approx(H * ms.cost_return_mean).epsilon(1e-12));
  }
}

}  // namespace test_actor_critic
