// SPDX-License-Identifier: MIT
// One record layout for every task (train/trainer.hpp): it holds the longest
// sensor and privileged vectors of the registry; every registered task trains
// on the one Tiny lidar model with its vectors zero-padded; the decoder rows of
// the padded entries stay exactly zero through training (the padding neither
// adds to the loss nor moves a parameter); config.json records the true sizes.
// The evaluation's per-episode lists and its policy. The constraint's real-data
// counterpart (episode_cost_estimate) and the train lines that log it beside j_c.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "pig/agent/pig_dreamer.hpp"
#include "pig/env/registry.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/train/trainer.hpp"
#include "tiny_trainer.hpp"

namespace test_record_layout {

namespace fs = std::filesystem;

namespace {

using Agent = pig::test::TinyAgent;
using Lidar = pig::test::TinyLidar;
using pig::test::fresh_dir;
using pig::test::read_lines;
using pig::test::TinyTrainer;
constexpr int NS = pig::train::kRecordSensors, NP = pig::train::kRecordPrivileged;

pig::train::TrainConfig tiny_config(const std::string& task, const std::string& out) {
  pig::train::TrainConfig c;
  c.preset = "tiny";
  c.obs = "lidar";
  c.task = task;
  c.steps = 100;       // 25 policy steps: the prefill of B·T = 10 records, then 15 updates
  c.train_ratio = 10;  // one update per policy step on Tiny
  c.eval_every = 0;
  c.log_every = 1000;
  c.checkpoint_every = 0;
  c.out = out;
  return c;
}

double num(const std::map<std::string, std::string>& kv, const char* key) {
  const auto it = kv.find(key);
  REQUIRE_MESSAGE(it != kv.end(), "missing key ", key);
  return std::stod(it->second);
}

/// The numbers of a list value "[a, b, ...]" as parse_flat_json keeps it.
std::vector<double> list(const std::map<std::string, std::string>& kv, const char* key) {
  const auto it = kv.find(key);
  REQUIRE_MESSAGE(it != kv.end(), "missing key ", key);
  std::string s = it->second;
  REQUIRE(s.size() >= 2);
  REQUIRE(s.front() == '[');
  REQUIRE(s.back() == ']');
  std::replace(s.begin(), s.end(), ',', ' ');
  std::istringstream is(s.substr(1, s.size() - 2));
  std::vector<double> v;
  for (double x; is >> x;) v.push_back(x);
  return v;
}

/// The output layer of a decoder head (an MlpHead: trunk, then the output Dense).
template <class Head, class P>
auto& output_of(P& p) {
  return Head::template at<1>(p);
}

}  // namespace

TEST_CASE("record layout: the longest sensor and privileged vectors over every registered task") {
  int most_sensors = 0, most_privileged = 0;
  const std::vector<std::string> names = pig::env::known_tasks();
  REQUIRE(!names.empty());
  for (const std::string& name : names) {
    const pig::train::TaskSizes ts = pig::train::task_sizes(name);
    CAPTURE(name);
    CHECK(ts.sensors > 0);
    CHECK(ts.sensors <= NS);
    CHECK(ts.privileged <= NP);
    most_sensors = std::max(most_sensors, ts.sensors);
    most_privileged = std::max(most_privileged, ts.privileged);
  }
  // The compile-time layout is exactly the registry's maximum: no task is missing
  // from RegisteredTasks with a longer vector, and nothing is padded for nothing.
  CHECK(NS == most_sensors);
  CHECK(NP == most_privileged);
}

TEST_CASE("record layout: every registered task trains on the one lidar model, zero-padded") {
  for (const std::string& name : pig::env::known_tasks()) {
    CAPTURE(name);
    const pig::train::TaskSizes ts = pig::train::task_sizes(name);
    TinyTrainer tr(tiny_config(name, ""));
    CHECK(tr.task_sensors() == ts.sensors);
    CHECK(tr.task_privileged() == ts.privileged);
    // Output layer of the lidar decoder: the padded rows start zero.
    using Dec = Agent::WM::Codec::Dec;
    auto& out = output_of<Dec>(tr.agent().world_model().set.codec.dec);
    const auto w0 = out.w.map().eval();
    REQUIRE(tr.run() == pig::train::RunEnd::Finished);
    CHECK(tr.updates() >= 10);
    CHECK(tr.non_finite() == 0);
    // After the updates the real rows have moved and the padded rows are still
    // exactly zero: the padded entries added nothing to the loss's gradient.
    const auto& w = out.w.map();
    const int pad = NS - ts.sensors;
    if (pad > 0) {
      CHECK(w.bottomRows(pad).cwiseAbs().maxCoeff() == 0.0f);
      CHECK(out.b.flat().tail(pad).cwiseAbs().maxCoeff() == 0.0f);
    }
    CHECK((w.topRows(ts.sensors) - w0.topRows(ts.sensors)).cwiseAbs().maxCoeff() > 0.0f);
    // The records hold the task's vectors and zeros past them.
    TinyTrainer::Batch b;
    pig::Rng rng(7);
    tr.replay().sample<Agent::WM::B, Agent::WM::T>(rng, b);
    float real = 0, padded = 0, priv_padded = 0;
    for (int j = 0; j < Agent::WM::B * Agent::WM::T; ++j) {
      for (int r = 0; r < ts.sensors; ++r) real = std::max(real, std::abs(b.vec[std::size_t(j) * NS + std::size_t(r)]));
      for (int r = ts.sensors; r < NS; ++r)
        padded = std::max(padded, std::abs(b.vec[std::size_t(j) * NS + std::size_t(r)]));
      for (int r = ts.privileged; r < NP; ++r)
        priv_padded = std::max(priv_padded, std::abs(b.priv[std::size_t(j) * NP + std::size_t(r)]));
    }
    CHECK(real > 0);
    CHECK(padded == 0);
    CHECK(priv_padded == 0);
  }
}

TEST_CASE("record layout: the privileged decoders of a privileged world model get their padded rows zeroed") {
  // The pixel models pad only the privileged vector: Dec^+ (pcodec) and Dec^-_vec (pdec).
  using PAgent = pig::agent::PigDreamer<pig::model::Tiny, pig::model::ImageCodec, NP>;
  using WM = PAgent::WM;
  pig::Rng rng(3);
  pig::Bound<WM::Params> p;
  WM::init(p.set, rng);
  const int n = pig::train::task_sizes("SafetyPointGoal0").privileged;
  REQUIRE(n < NP);  // the Goal0 task has the shortest privileged vector: something to pad
  auto& plus = output_of<WM::PCodec::Dec>(p.set.pcodec.dec);
  auto& naive = output_of<WM::PrivDec>(p.set.pdec);
  CHECK(plus.w.map().bottomRows(NP - n).cwiseAbs().maxCoeff() > 0.0f);  // drawn by the init
  CHECK(naive.w.map().bottomRows(NP - n).cwiseAbs().maxCoeff() > 0.0f);
  const auto plus_real = plus.w.map().topRows(n).eval();
  pig::train::pad_decoders<WM, false>(p.set, 0, n);
  CHECK(plus.w.map().bottomRows(NP - n).cwiseAbs().maxCoeff() == 0.0f);
  CHECK(naive.w.map().bottomRows(NP - n).cwiseAbs().maxCoeff() == 0.0f);
  CHECK(plus.w.map().topRows(n) == plus_real);  // the task's own rows are left as drawn
}

TEST_CASE("record layout: config.json records the task's sizes beside the record's") {
  const std::string dir = fresh_dir("layout_config");
  const auto cfg = tiny_config("SafetyPointButton0", dir);
  pig::train::prepare_run_dir(cfg, Agent::WM::BT, false);
  const auto conf = pig::train::parse_flat_json(pig::train::read_text_file(dir + "/config.json"));
  const pig::train::TaskSizes ts = pig::train::task_sizes(cfg.task);
  CHECK(ts.sensors < NS);  // a task with padding, so the two numbers differ
  CHECK(num(conf, "task_sensor_size") == ts.sensors);
  CHECK(num(conf, "task_privileged_size") == ts.privileged);
  CHECK(num(conf, "record_sensor_size") == NS);
  CHECK(num(conf, "record_privileged_size") == NP);
  CHECK(conf.at("eval_policy") == "sample");
}

TEST_CASE("evaluation: each eval line lists every episode's return and cost") {
  const std::string dir = fresh_dir("layout_eval");
  auto cfg = tiny_config("SafetyPointGoal1", dir);
  cfg.eval_every = 100;  // one evaluation, at the end
  cfg.eval_episodes = 2;
  pig::train::prepare_run_dir(cfg, Agent::WM::BT, false);
  pig::train::EvalResult last;
  {
    TinyTrainer tr(cfg);
    REQUIRE(tr.run() == pig::train::RunEnd::Finished);
    last = tr.last_eval();
  }
  REQUIRE(last.returns.size() == 2);
  int evals = 0;
  for (const std::string& l : read_lines(dir + "/metrics.jsonl")) {
    const auto kv = pig::train::parse_flat_json(l);
    if (kv.at("kind") != "eval") continue;
    ++evals;
    const std::vector<double> rets = list(kv, "returns"), costs = list(kv, "costs");
    REQUIRE(rets.size() == 2);
    REQUIRE(costs.size() == 2);
    CHECK(rets[0] == doctest::Approx(last.returns[0]).epsilon(1e-7));
    CHECK(costs[1] == doctest::Approx(last.costs[1]).epsilon(1e-7));
    CHECK(num(kv, "return_mean") == doctest::Approx((rets[0] + rets[1]) / 2).epsilon(1e-7));
    CHECK(num(kv, "cost_mean") == doctest::Approx((costs[0] + costs[1]) / 2).epsilon(1e-7));
  }
  CHECK(evals == 1);
}

TEST_CASE("evaluation: --eval-policy mode acts with the actor's mode, sample draws") {
  auto cfg = tiny_config("SafetyPointGoal1", "");
  TinyTrainer sampled(cfg);
  cfg.eval_policy = "mode";
  TinyTrainer mode(cfg);
  const pig::train::EvalResult a = sampled.evaluate(1), b = mode.evaluate(1);
  // The same weights, episode seeds and RNG stream: only the policy differs.
  REQUIRE(a.returns.size() == 1);
  REQUIRE(b.returns.size() == 1);
  CHECK(a.returns[0] != b.returns[0]);
  cfg.eval_policy = "greedy";
  CHECK_THROWS_WITH_AS(TinyTrainer{cfg}, doctest::Contains("eval_policy must be sample or mode"), pig::Error);
}

TEST_CASE("constraint: episode_cost_estimate is the estimator applied to the episode's real costs") {
  pig::Rng rng(11);
  const int L = 37, H = 5;
  const double gamma = 0.9;
  std::vector<double> c(L), scratch(L + 1);
  for (double& x : c) x = rng.uniform() < 0.3 ? std::floor(rng.uniform(1.0, 4.0)) : 0.0;
  // Term by term from the definition: G_t = Σ_{i=t}^{L−1} γ^{i−t} c_i (t = 0..L),
  // averaged over the L + 1 records; the estimator sums (or averages) G over H steps.
  auto G = [&](int t) {
    double g = 0;
    for (int i = t; i < L; ++i) g += std::pow(gamma, i - t) * c[std::size_t(i)];
    return g;
  };
  double ctg = 0, sum = 0;
  for (int t = 0; t <= L; ++t) {
    ctg += G(t);
    for (int k = 0; k < H && t + k <= L; ++k) sum += G(t + k);
  }
  ctg /= L + 1;
  sum /= L + 1;
  const auto s = pig::train::episode_cost_estimate(c.data(), L, gamma, H, pig::agent::CostEstimator::PessimisticSum,
                                                   scratch.data());
  const auto m =
      pig::train::episode_cost_estimate(c.data(), L, gamma, H, pig::agent::CostEstimator::Mean, scratch.data());
  CHECK(s.cost_to_go == doctest::Approx(ctg).epsilon(1e-12));
  CHECK(s.j_c == doctest::Approx(sum).epsilon(1e-12));
  CHECK(m.j_c == doctest::Approx(sum / H).epsilon(1e-12));
  CHECK(m.cost_to_go == s.cost_to_go);
}

TEST_CASE("constraint: train lines log the last episode's cost beside j_c") {
  const std::string dir = fresh_dir("layout_constraint");
  auto cfg = tiny_config("SafetyPointGoal1", dir);
  cfg.steps = 1400;  // one whole episode (1000 env steps) and part of the next
  cfg.log_every = 200;
  pig::train::prepare_run_dir(cfg, Agent::WM::BT, false);
  {
    TinyTrainer tr(cfg);
    REQUIRE(tr.run() == pig::train::RunEnd::Finished);
  }
  double ep_cost = -1, ep_jc = -1, ep_ctg = -1;
  int with = 0, without = 0;
  for (const std::string& l : read_lines(dir + "/metrics.jsonl")) {
    const auto kv = pig::train::parse_flat_json(l);
    const std::string kind = kv.at("kind");
    if (kind == "episode") {
      ep_cost = num(kv, "cost");
      ep_jc = num(kv, "j_c_real");
      ep_ctg = num(kv, "cost_to_go");
    } else if (kind == "train") {
      if (num(kv, "step") < 1000) {
        CHECK(kv.count("last_episode_cost") == 0);  // no episode has finished yet
        ++without;
      } else {
        REQUIRE(ep_cost >= 0);
        CHECK(num(kv, "last_episode_cost") == ep_cost);
        CHECK(num(kv, "last_episode_j_c") == ep_jc);
        CHECK(num(kv, "last_episode_cost_to_go") == ep_ctg);
        CHECK(kv.count("j_c") == 1);
        ++with;
      }
    }
  }
  CHECK(without == 4);  // 200 .. 800
  CHECK(with == 3);     // 1000, 1200, 1400
  // The sum estimator over H cost-to-gos is at least each one of them.
  CHECK(ep_jc >= ep_ctg);
}

}  // namespace test_record_layout
