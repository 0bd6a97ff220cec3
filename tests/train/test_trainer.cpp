// SPDX-License-Identifier: MIT
// Trainer on Tiny with lidar observations on SafetyPointGoal1: a short run stays
// finite and writes parseable metrics; an interrupted and resumed run writes the
// same metrics as an uninterrupted one; a directory holding another run is
// refused untouched; the privileged vector reaches the replay but not the actor.

#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include "pig/core/thread_pool.hpp"
#include "pig/train/trainer.hpp"
#include "tiny_trainer.hpp"

namespace test_trainer {

namespace fs = std::filesystem;

namespace {

using Agent = pig::test::TinyAgent;
using Lidar = pig::test::TinyLidar;
using pig::test::fresh_dir;
using pig::test::read_lines;
using pig::test::TinyTrainer;

pig::train::TrainConfig tiny_config(const std::string& out) {
  pig::train::TrainConfig c;
  c.preset = "tiny";
  c.obs = "lidar";
  c.task = "SafetyPointGoal1";
  c.steps = 1400;  // 350 policy steps: one whole episode (1000 env steps) and part of the next
  c.seed = 3;
  c.train_ratio = 10;  // B·T = 10 on Tiny: one update per policy step
  c.eval_every = 700;
  c.eval_episodes = 1;
  c.log_every = 200;
  c.checkpoint_every = 0;
  c.out = out;
  return c;
}

/// One JSON-lines record: key -> raw value text. Fails the test on anything
/// that is not a flat object of numbers, strings, nulls and lists of numbers.
std::map<std::string, std::string> parse_line(const std::string& line) {
  std::map<std::string, std::string> kv;
  REQUIRE(line.size() >= 2);
  REQUIRE(line.front() == '{');
  REQUIRE(line.back() == '}');
  std::size_t i = 1;
  while (i < line.size() - 1) {
    while (line[i] == ' ' || line[i] == ',') ++i;
    REQUIRE(line[i] == '"');
    const std::size_t ke = line.find('"', i + 1);
    REQUIRE(ke != std::string::npos);
    const std::string key = line.substr(i + 1, ke - i - 1);
    i = ke + 1;
    REQUIRE(line[i] == ':');
    ++i;
    while (line[i] == ' ') ++i;
    std::size_t ve;
    if (line[i] == '"') {
      ve = line.find('"', i + 1) + 1;
    } else if (line[i] == '[') {
      ve = line.find(']', i) + 1;
    } else {
      ve = line.find_first_of(",}", i);
    }
    REQUIRE(ve != std::string::npos);
    kv[key] = line.substr(i, ve - i);
    i = ve;
  }
  return kv;
}

/// A line without its wall-clock rates (the only fields a resumed run may change).
std::string without_rates(const std::string& line) {
  const auto kv = parse_line(line);
  std::string s;
  for (const auto& [k, v] : kv)
    if (k.size() < 6 || k.compare(k.size() - 6, 6, "_per_s") != 0) s += k + "=" + v + ";";
  return s;
}

double number(const std::map<std::string, std::string>& kv, const std::string& key) {
  const auto it = kv.find(key);
  REQUIRE_MESSAGE(it != kv.end(), "missing key ", key);
  REQUIRE_MESSAGE(it->second != "null", key, " is null (non-finite)");
  return std::stod(it->second);
}

/// Runs a fresh Tiny trainer in cfg.out to the end: the uninterrupted run that
/// an interrupted one is compared with.
void run_whole(const pig::train::TrainConfig& cfg) {
  pig::train::prepare_run_dir(cfg, Agent::WM::BT, false);
  TinyTrainer tr(cfg);
  REQUIRE(tr.run() == pig::train::RunEnd::Finished);
}

/// Runs a Tiny trainer in cfg.out, fresh or resumed from its checkpoint, until
/// it has `until` env steps, then stops it as SIGINT does (checkpoint written);
/// returns the env steps it stopped at, and its last evaluation in *last.
std::int64_t run_until(const pig::train::TrainConfig& cfg, bool resume, std::int64_t until,
                       pig::train::EvalResult* last = nullptr) {
  pig::train::prepare_run_dir(cfg, Agent::WM::BT, resume);
  TinyTrainer tr(cfg);
  if (resume) tr.resume();
  std::atomic<bool> stop{false};
  tr.on_progress = [&](const pig::train::Progress& p) {
    if (p.env_steps >= until) stop = true;
  };
  REQUIRE(tr.run(&stop) == pig::train::RunEnd::Stopped);
  if (last) *last = tr.last_eval();
  return tr.env_steps();
}

/// VectorObs that writes noise over the privileged vector: what the actor does
/// must not depend on it.
struct NoisyPrivileged : Lidar {
  static void observe(Env& e, std::uint8_t* image, float* vec, float* priv) {
    Lidar::observe(e, image, vec, priv);
    if (priv == nullptr) return;
    static pig::Rng noise(12345);
    for (int i = 0; i < pig::train::kRecordPrivileged; ++i) priv[i] = static_cast<float>(noise.uniform(-5, 5));
  }
};

}  // namespace

TEST_CASE("trainer: a short Tiny lidar run stays finite and writes parseable metrics") {
  const std::string dir = fresh_dir("trainer_short");
  const auto cfg = tiny_config(dir);
  pig::train::prepare_run_dir(cfg, Agent::WM::BT, false);
  TinyTrainer tr(cfg);
  CHECK(tr.run() == pig::train::RunEnd::Finished);
  CHECK(tr.env_steps() == 1400);
  CHECK(tr.non_finite() == 0);
  // 350 policy steps and one episode-closing record make 351 records; the
  // first update comes with the 10th (prefill of B·T = 10), then one per record.
  CHECK(tr.updates() == 342);
  const auto lines = read_lines(dir + "/metrics.jsonl");
  REQUIRE(!lines.empty());
  int train = 0, episode = 0, eval = 0;
  for (const auto& l : lines) {
    const auto kv = parse_line(l);
    const std::string kind = kv.at("kind");
    if (kind == "\"train\"") {
      ++train;
      if (kv.count("wm_loss")) {
        for (const char* k : {"wm_loss", "kl", "decoder", "actor_loss", "critic_loss", "cost_critic_loss", "lambda", "mu",
                              "return_scale", "entropy", "penalty", "j_c", "wm_grad_norm", "env_steps_per_s",
                              "updates_per_s"})
          CHECK(std::isfinite(number(kv, k)));
      }
    } else if (kind == "\"episode\"") {
      ++episode;
      CHECK(number(kv, "length") == 250);  // 1000 env steps at action repeat 4
      CHECK(number(kv, "step") == 1000);
      CHECK(number(kv, "cost") >= 0);
    } else if (kind == "\"eval\"") {
      ++eval;
      CHECK(std::isfinite(number(kv, "return_mean")));
      CHECK(number(kv, "cost_mean") >= 0);
      CHECK(number(kv, "return_std") >= 0);
    } else {
      FAIL("unexpected kind ", kind);
    }
  }
  CHECK(train == 7);    // every 200 env steps
  CHECK(episode == 1);
  CHECK(eval == 2);     // at 700 and 1400
  CHECK(fs::exists(dir + "/checkpoint.bin"));
  CHECK(fs::exists(dir + "/replay.bin"));
}

TEST_CASE("trainer: interrupt and resume write the same metrics as an uninterrupted run") {
  const std::string da = fresh_dir("trainer_whole"), db = fresh_dir("trainer_resumed");
  run_whole(tiny_config(da));
  const auto cb = tiny_config(db);
  // Mid-episode and mid-log-period: the resume must replay the episode's actions.
  pig::train::EvalResult stopped_eval;
  CHECK(run_until(cb, false, 1108, &stopped_eval) == 1108);
  REQUIRE(stopped_eval.episodes > 0);  // the evaluation at 700
  // Lines written after the checkpoint (as a crash would leave) are dropped on resume.
  std::ofstream(db + "/metrics.jsonl", std::ios::app)
      << "{\"step\": 9999, \"kind\": \"train\"}\n"
      << "{\"step\": 9999, \"kind\": \"eval\", \"env_steps\": 9999, \"return_mean\": 5, \"return_std\": 0, "
         "\"cost_mean\": 5, \"cost_std\": 0, \"episodes\": 9}\n";
  {
    pig::train::prepare_run_dir(cb, Agent::WM::BT, true);
    TinyTrainer tr(cb);
    tr.resume();
    CHECK(tr.env_steps() == 1108);
    // The resumed trainer reports the stopped one's last evaluation, read back from
    // the metrics the checkpoint kept (9 significant digits), not the dropped line's.
    const pig::train::EvalResult& ev = tr.last_eval();
    CHECK(ev.episodes == stopped_eval.episodes);
    CHECK(ev.return_mean == doctest::Approx(stopped_eval.return_mean).epsilon(1e-8));
    CHECK(ev.return_std == doctest::Approx(stopped_eval.return_std).epsilon(1e-8));
    CHECK(ev.cost_mean == doctest::Approx(stopped_eval.cost_mean).epsilon(1e-8));
    CHECK(ev.cost_std == doctest::Approx(stopped_eval.cost_std).epsilon(1e-8));
    REQUIRE(tr.run() == pig::train::RunEnd::Finished);
  }
  const auto la = read_lines(da + "/metrics.jsonl"), lb = read_lines(db + "/metrics.jsonl");
  REQUIRE(la.size() == lb.size());
  int after = 0;
  for (std::size_t i = 0; i < la.size(); ++i) {
    CHECK(without_rates(la[i]) == without_rates(lb[i]));
    if (number(parse_line(la[i]), "step") > 1108) ++after;
  }
  CHECK(after >= 3);  // train lines at 1200 and 1400 and the eval at 1400 come from the resumed run
}

TEST_CASE("trainer: 1, 2 and 3 threads, every product split, give the same metrics and weights bit for bit") {
  // A pool with no split threshold splits every product (Tiny's are all below
  // the default one), so the updates of this run take the split path throughout;
  // a resume under another thread count continues the same run. (The checkpoint
  // files themselves differ: they hold the metrics file's length, whose
  // wall-clock rates differ.)
  auto run_on = [](const std::string& dir, int threads) {
    pig::ThreadPool pool(threads, 0);
    auto cfg = tiny_config(dir);
    cfg.threads = threads;
    pig::train::prepare_run_dir(cfg, Agent::WM::BT, false);
    TinyTrainer tr(cfg, &pool);
    REQUIRE(tr.run() == pig::train::RunEnd::Finished);
    // Every weight of the world model, actor and both critics, as bytes.
    std::string w;
    auto add = [&](const auto& buffer) {
      w.append(reinterpret_cast<const char*>(buffer.data()), sizeof(*buffer.data()) * buffer.num_values());
    };
    add(tr.agent().world_model().buffer);
    add(tr.agent().actor_critic().actor.buffer);
    add(tr.agent().actor_critic().critic.buffer);
    add(tr.agent().actor_critic().cost_critic.buffer);
    return w;
  };
  const std::string d1 = fresh_dir("trainer_threads1");
  const std::string w1 = run_on(d1, 1);
  const auto l1 = read_lines(d1 + "/metrics.jsonl");
  REQUIRE(!l1.empty());
  for (int threads : {2, 3}) {
    CAPTURE(threads);
    const std::string d = fresh_dir((std::string("trainer_threads") + std::to_string(threads)).c_str());
    CHECK(run_on(d, threads) == w1);
    const auto l = read_lines(d + "/metrics.jsonl");
    REQUIRE(l.size() == l1.size());
    for (std::size_t i = 0; i < l.size(); ++i) CHECK(without_rates(l[i]) == without_rates(l1[i]));
  }
  // Stopped on 2 threads, resumed on 3: the 1-thread run's metrics.
  const std::string dr = fresh_dir("trainer_threads_resume");
  auto cfg = tiny_config(dr);
  {
    pig::ThreadPool pool(2, 0);
    pig::train::prepare_run_dir(cfg, Agent::WM::BT, false);
    TinyTrainer tr(cfg, &pool);
    std::atomic<bool> stop{false};
    tr.on_progress = [&](const pig::train::Progress& p) {
      if (p.env_steps >= 1108) stop = true;
    };
    REQUIRE(tr.run(&stop) == pig::train::RunEnd::Stopped);
  }
  {
    pig::ThreadPool pool(3, 0);
    pig::train::prepare_run_dir(cfg, Agent::WM::BT, true);
    TinyTrainer tr(cfg, &pool);
    tr.resume();
    REQUIRE(tr.run() == pig::train::RunEnd::Finished);
  }
  const auto lr = read_lines(dr + "/metrics.jsonl");
  REQUIRE(lr.size() == l1.size());
  for (std::size_t i = 0; i < lr.size(); ++i) CHECK(without_rates(lr[i]) == without_rates(l1[i]));
}

TEST_CASE("trainer: last_logged_eval reads the last eval record of a metrics text") {
  using pig::train::last_logged_eval;
  const std::string two =
      "{\"step\": 700, \"kind\": \"eval\", \"env_steps\": 700, \"return_mean\": -1.25, \"return_std\": 0.5, "
      "\"cost_mean\": 12, \"cost_std\": 3, \"episodes\": 2}\n"
      "{\"step\": 800, \"kind\": \"train\", \"wm_loss\": 4}\n"
      "{\"step\": 1400, \"kind\": \"eval\", \"env_steps\": 1400, \"return_mean\": 2.5, \"return_std\": null, "
      "\"cost_mean\": 0, \"cost_std\": 0, \"episodes\": 3}\n"
      "{\"step\": 1400, \"kind\": \"train\", \"wm_loss\": 3}\n";
  const pig::train::EvalResult last = last_logged_eval(two);
  CHECK(last.episodes == 3);
  CHECK(last.return_mean == 2.5);
  CHECK(std::isnan(last.return_std));  // written as null: it was not finite
  CHECK(last.cost_mean == 0);
  // The first record alone (no trailing newline), and a text with none.
  const pig::train::EvalResult first = last_logged_eval(two.substr(0, two.find('\n')));
  CHECK(first.episodes == 2);
  CHECK(first.return_mean == -1.25);
  CHECK(first.return_std == 0.5);
  CHECK(first.cost_mean == 12);
  CHECK(first.cost_std == 3);
  CHECK(last_logged_eval("{\"step\": 800, \"kind\": \"train\", \"wm_loss\": 4}\n").episodes == 0);
  CHECK(last_logged_eval("").episodes == 0);
  // A torn record (missing fields) reports nothing rather than failing a resume.
  CHECK(last_logged_eval("{\"step\": 1400, \"kind\": \"eval\", \"return_mean\": 2.5").episodes == 0);
}

TEST_CASE("trainer: a crash between writing the replay and the checkpoint loses nothing") {
  // save() replaces replay.bin before checkpoint.bin. A crash between the two
  // leaves the newer replay beside the older checkpoint: resume must find the
  // older replay (kept as replay.bin.prev) and go on exactly as the
  // uninterrupted run does.
  const std::string da = fresh_dir("trainer_crash_whole"), db = fresh_dir("trainer_crash");
  run_whole(tiny_config(da));
  const auto cb = tiny_config(db);
  REQUIRE(run_until(cb, false, 1108) == 1108);
  CHECK_FALSE(fs::exists(db + "/replay.bin.prev"));  // removed once the checkpoint is in place
  fs::copy_file(db + "/checkpoint.bin", db + "/checkpoint.1108");
  fs::copy_file(db + "/replay.bin", db + "/replay.1108");
  REQUIRE(run_until(cb, true, 1208) == 1208);
  // The crash: the replay of 1208 in place, the checkpoint of 1108, the replay of 1108 as .prev.
  fs::copy_file(db + "/checkpoint.1108", db + "/checkpoint.bin", fs::copy_options::overwrite_existing);
  fs::rename(db + "/replay.1108", db + "/replay.bin.prev");
  fs::remove(db + "/checkpoint.1108");
  {
    pig::train::prepare_run_dir(cb, Agent::WM::BT, true);
    TinyTrainer tr(cb);
    tr.resume();
    CHECK(tr.env_steps() == 1108);
    CHECK_FALSE(fs::exists(db + "/replay.bin.prev"));  // renamed back into place
    REQUIRE(tr.run() == pig::train::RunEnd::Finished);
  }
  const auto la = read_lines(da + "/metrics.jsonl"), lb = read_lines(db + "/metrics.jsonl");
  REQUIRE(la.size() == lb.size());
  for (std::size_t i = 0; i < la.size(); ++i) CHECK(without_rates(la[i]) == without_rates(lb[i]));
}

TEST_CASE("trainer: a directory holding another run is refused and left untouched") {
  const std::string dir = fresh_dir("trainer_refuse");
  auto a = tiny_config(dir);
  pig::train::prepare_run_dir(a, Agent::WM::BT, false);
  const std::string before = pig::train::read_text_file(dir + "/config.json");
  std::ofstream(dir + "/metrics.jsonl") << "sentinel\n";

  auto b = a;
  b.seed = 4;
  CHECK_THROWS_WITH_AS(pig::train::prepare_run_dir(b, Agent::WM::BT, false), doctest::Contains("different run"),
                       pig::Error);
  CHECK_THROWS_WITH_AS(pig::train::prepare_run_dir(b, Agent::WM::BT, true), doctest::Contains("different run"),
                       pig::Error);
  // The same run again without --resume, and --resume without a checkpoint.
  CHECK_THROWS_WITH_AS(pig::train::prepare_run_dir(a, Agent::WM::BT, false), doctest::Contains("--resume"),
                       pig::Error);
  CHECK_THROWS_WITH_AS(pig::train::prepare_run_dir(a, Agent::WM::BT, true), doctest::Contains("no checkpoint"),
                       pig::Error);
  CHECK(pig::train::read_text_file(dir + "/config.json") == before);
  CHECK(pig::train::read_text_file(dir + "/metrics.jsonl") == "sentinel\n");

  const std::string other = fresh_dir("trainer_refuse_foreign");
  fs::create_directories(other);
  std::ofstream(other + "/notes.txt") << "mine\n";
  auto c = a;
  c.out = other;
  CHECK_THROWS_WITH_AS(pig::train::prepare_run_dir(c, Agent::WM::BT, false), doctest::Contains("not a pig run"),
                       pig::Error);
  CHECK(!fs::exists(other + "/config.json"));
  CHECK(pig::train::read_text_file(other + "/notes.txt") == "mine\n");

  // A checkpoint of another model is refused by the checkpoint itself.
  const std::string dd = fresh_dir("trainer_refuse_ckpt");
  auto d = tiny_config(dd);
  d.steps = 100;
  d.eval_every = 0;
  pig::train::prepare_run_dir(d, Agent::WM::BT, false);
  { std::ofstream(dd + "/checkpoint.bin", std::ios::binary) << "not a checkpoint"; }
  { std::ofstream(dd + "/replay.bin", std::ios::binary) << "not a replay"; }
  TinyTrainer tr(d);
  CHECK_THROWS_AS(tr.resume(), pig::Error);
}

TEST_CASE("trainer: privileged values are stored in the replay but never change the actions") {
  auto cfg = tiny_config("");
  cfg.steps = 600;
  cfg.eval_every = 0;
  TinyTrainer plain(cfg);
  pig::train::Trainer<Agent, NoisyPrivileged, pig::train::kRecordPrivileged> noisy(cfg);
  plain.run();
  noisy.run();
  REQUIRE(plain.replay().size() == noisy.replay().size());
  using Batch = TinyTrainer::Batch;
  Batch ba, bb;
  pig::Rng ra(5), rb(5);
  plain.replay().sample<Agent::WM::B, Agent::WM::T>(ra, ba);
  noisy.replay().sample<Agent::WM::B, Agent::WM::T>(rb, bb);
  CHECK(ba.action == bb.action);  // same actions (after prefill: sampled by the trained actor)
  CHECK(ba.vec == bb.vec);
  CHECK(ba.priv != bb.priv);      // while the stored privileged vectors differ
  // The stored privileged vector is the task's: its past_1_action entries
  // (ActionRepeat reports agent actions) equal the previous record's action.
  const int B = Agent::WM::B, A = Agent::WM::A, P = pig::train::kRecordPrivileged;
  int checked = 0;
  for (int t = 1; t < Agent::WM::T; ++t)
    for (int b = 0; b < B; ++b) {
      const std::size_t j = std::size_t(t * B + b), jp = std::size_t((t - 1) * B + b);
      if (ba.is_first[j] || ba.is_last[jp]) continue;
      for (int k = 0; k < A; ++k)
        CHECK(ba.priv[j * P + std::size_t(pig::env::kPastActionOffset + k)] == ba.action[jp * A + std::size_t(k)]);
      ++checked;
    }
  CHECK(checked > 0);
}

TEST_CASE("trainer: the PID Lagrangian reads each finished episode's cost and survives a resume") {
  const std::string dir = fresh_dir("trainer_pid");
  auto cfg = tiny_config(dir);
  cfg.steps = 1100;  // one whole episode
  cfg.eval_every = 0;
  cfg.lagrangian = "pid";
  cfg.cost_limit = 0.5;
  cfg.pid_kp = 0.2;
  pig::train::prepare_run_dir(cfg, Agent::WM::BT, false);
  const auto kv = pig::train::parse_flat_json(pig::train::read_text_file(dir + "/config.json"));
  CHECK(kv.at("lagrangian") == "pid");
  CHECK(std::stod(kv.at("pid_kp")) == 0.2);
  double penalty = 0;
  {
    TinyTrainer tr(cfg);
    REQUIRE(tr.run() == pig::train::RunEnd::Finished);
    penalty = tr.agent().actor_critic().pid.penalty;
    CHECK(tr.agent().lambda() == penalty);
  }
  // The controller fed the one logged episode cost by hand: δ = J − 0.5,
  // I = 0.001 + 0.1 δ, P = 0.05 δ, penalty = clip(0.2 P + I, 0, 100).
  double cost = -1;
  for (const auto& l : read_lines(dir + "/metrics.jsonl")) {
    const auto e = parse_line(l);
    if (e.at("kind") == "\"episode\"") cost = number(e, "cost");
  }
  REQUIRE(cost >= 0);
  const double delta = cost - 0.5;
  const double want = std::clamp(0.2 * 0.05 * delta + std::max(0.0, 0.001 + 0.1 * delta), 0.0, 100.0);
  CHECK(penalty == doctest::Approx(want).epsilon(1e-9));
  // The checkpoint carries the controller: a resumed trainer holds the same price.
  pig::train::prepare_run_dir(cfg, Agent::WM::BT, true);
  {
    TinyTrainer tr(cfg);
    tr.resume();
    CHECK(tr.agent().actor_critic().pid.penalty == penalty);
  }
  // Unknown constraint names are refused by name.
  auto bad = tiny_config(fresh_dir("trainer_pid_bad"));
  bad.lagrangian = "quadratic";
  CHECK_THROWS_WITH_AS(TinyTrainer{bad}, doctest::Contains("lagrangian"), pig::Error);
  bad.lagrangian = "augmented";
  bad.cost_estimator = "max";
  CHECK_THROWS_WITH_AS(TinyTrainer{bad}, doctest::Contains("cost_estimator"), pig::Error);
}

}  // namespace test_trainer
