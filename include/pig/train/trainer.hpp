// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Trainer: the driver loop of algo.md §10 around one agent, one training env
/// and one evaluation env, with replay, train ratio, evaluation, JSON-lines
/// metrics, checkpoints and exact resume.
///
/// Per policy step (an agent step = `action_repeat` env steps, reward and cost
/// summed, ActionRepeat in env/action_repeat.hpp):
///
///     a = random uniform in [-1, 1]   while the replay holds < max(prefill, B·T) records (algo.md §5)
///       | π sampled from (o_t, is_first)   afterwards (SafeDreamer explores by sampling, §5)
///     store {o_t, i_t, a_t, r_t, c_t, is_first, is_last, is_terminal} in the replay
///     step the env (or, on is_last, start a new episode: the last record's action is unused)
///     n = Ratio(updates per policy step = train_ratio / (B·T)); n updates on uniform replay batches
///     every eval_every env steps: eval_episodes episodes on a separate env, acting by
///       sampling (default) or with the actor's mode (eval_policy)
///
/// The privileged vector i_t goes only into the replay (for the privileged
/// world models of PIGDreamer) and, for the agents with a second, training-time
/// actor (Scaffolder's explorer, Distill's teacher; has_explore below), into
/// that actor's episodes; the deployed actor sees o_t alone. Truncation (the
/// 1000-step time limit) sets is_last but never is_terminal, so the continue
/// head learns that navigation episodes do not end.
///
/// Exact resume. Every episode starts with env.reset(seed) for a seed drawn
/// from the trainer's own episode Rng, and the env is deterministic for a seed
/// and an action sequence (a fresh b2World per reset). A checkpoint therefore
/// stores, instead of Box2D state, the episode's seed and the actions taken so
/// far; resume resets to that seed and replays them. With the agent (weights,
/// optimizer moments, Lagrangian, RNG), the acting policy's recurrent state,
/// the Ratio schedule, every Rng, the metric accumulators, the replay ring and
/// the metrics file length, a resumed run writes the same metrics lines as an
/// uninterrupted one (wall-clock rates aside: the `*_per_s` fields).
///
/// One record layout for every task. The lidar models and the replay records
/// are sized for the largest sensor and privileged vectors of the registry
/// (kRecordSensors, kRecordPrivileged below, computed at compile time from the
/// tasks' constexpr sizes), and a task's vectors are zero-padded past their own
/// length, so one model instantiation per (method, preset, observation kind)
/// trains every registered task (each instantiation costs tens of seconds of
/// compile time). Why the padding changes nothing the task defines:
/// - as inputs, a padded entry is the constant 0 (symlog 0 = 0) into the first
///   Dense of an encoder: it adds 0 to every pre-activation, and its weight
///   column gets the gradient delta * 0 = 0, so it never moves;
/// - as reconstruction targets (the lidar decoder, the privileged decoders Dec^+
///   and Dec^-_vec, algo.md §7), each loss is a sum over entries (VectorCodec,
///   SymlogMse). The trainer zeroes the output rows of the padded entries once,
///   after the agent's initialisation (pad_decoders). A zero row predicts exactly
///   0 = symlog(0), its target, so its loss term is 0 and its gradient is 0 in
///   every parameter (its own row: 0 * features; the features: row^T * 0), and
///   Adam moves a parameter whose gradients have all been 0 by exactly 0
///   (m = v = 0; no weight decay, algo.md §5). The rows stay zero for the whole
///   run and the loss is the sum over the task's real entries only: the same
///   loss and gradients as masking the padded entries out, with no mask to carry.
/// What padding does change: the fan-in/fan-out of those layers in their
/// initialisation scale, and the random draws of the zeroed rows (made, then
/// overwritten), so a task's run differs in its floats from a model sized for it.
/// config.json records the task's true sizes next to the record's.

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <tuple>
#include <type_traits>
#include <vector>

#include "pig/agent/safe_dreamer.hpp"
#include "pig/core/error.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/thread_pool.hpp"
#include "pig/env/action_repeat.hpp"
#include "pig/env/any_env.hpp"
#include "pig/env/button.hpp"
#include "pig/env/goal.hpp"
#include "pig/env/guard.hpp"
#include "pig/env/push.hpp"
#include "pig/env/registry.hpp"
#include "pig/env/vision.hpp"
#include "pig/io/checkpoint.hpp"
#include "pig/kernels/gemm.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/train/metrics.hpp"
#include "pig/train/ratio.hpp"
#include "pig/train/replay.hpp"

namespace pig::train {

/// Run-time settings of one training run. Every field that changes what the
/// run computes is part of its identity (config_json()).
struct TrainConfig {
  std::string method = "safedreamer";  ///< label (only SafeDreamer is trained here)
  std::string preset = "tiny";         ///< label of the compiled model preset
  std::string obs = "lidar";           ///< label of the observation kind
  std::string task = "SafetyPointGoal1";
  std::int64_t steps = 100000;         ///< env steps to train for (4 per policy step by default)
  std::uint64_t seed = 0;
  std::int64_t prefill = 0;            ///< random-policy records before training; at least B·T (algo.md §5)
  double train_ratio = 512;            ///< replayed steps per policy step; updates/step = ratio/(B·T)
  int action_repeat = env::kDefaultActionRepeat;
  std::int64_t eval_every = 10000;     ///< env steps between evaluations; 0: none
  int eval_episodes = 10;             ///< E: the paper evaluates E = 10 episodes of 1000 env steps
  /// How the actor acts in evaluations: "sample" draws a ~ π(a|s), as SafeDreamer
  /// (`agent.py` Agent.policy, mode 'eval': `outs['action'].sample(...)`) and
  /// DreamerV3 (same method) evaluate; "mode" takes the Normal's mode (its mean).
  std::string eval_policy = "sample";
  std::int64_t log_every = 1000;       ///< env steps between "train" lines
  std::int64_t checkpoint_every = 10000;  ///< env steps between checkpoints; 0: only at the end / on a signal
  std::int64_t replay_capacity = 0;    ///< records; 0: enough for the whole run (at most 1e6, algo.md §5)
  double cost_limit = 2.0;             ///< d, the bound on Ĵ_c (paper appendix; docs/constraint.md)
  // The constraint (algo.md §4); defaults are SafeDreamer's. The paper's table
  // values are named in tools/train.cpp (--lagrange-init paper, ...).
  std::string lagrangian = "augmented";  ///< augmented | pid
  double lagrange_init = agent::AugmentedLagrangian::Config{}.lambda0;   ///< λ_0
  double penalty_init = agent::AugmentedLagrangian::Config{}.mu0;        ///< μ_0
  double penalty_growth = agent::AugmentedLagrangian::Config{}.growth;   ///< μ ← μ (1 + growth)
  std::string cost_estimator = "sum";  ///< sum (pessimistic Σ_k C^λ_k) | mean (mean_k C^λ_k)
  double pid_kp = agent::PidLagrangian::Config{}.kp;
  double pid_ki = agent::PidLagrangian::Config{}.ki;
  double pid_kd = agent::PidLagrangian::Config{}.kd;
  double pid_max = agent::PidLagrangian::Config{}.penalty_max;
  std::string out;                     ///< run directory
  /// Threads of the update's products (core/thread_pool.hpp). Not part of the
  /// run's identity: every count gives the same floats, so a run may resume
  /// under another; segments.jsonl records each process's count.
  int threads = 1;

  /// Records the run produces (one per policy step plus one closing record per
  /// episode, with some slack), at least the prefill of max(prefill, B·T).
  std::int64_t resolved_capacity(int batch_steps) const {
    if (replay_capacity > 0) return replay_capacity;
    const std::int64_t policy_steps = (steps + action_repeat - 1) / action_repeat;
    const std::int64_t fill = std::max<std::int64_t>(prefill, batch_steps);
    return std::max(fill, std::min<std::int64_t>(1000000, policy_steps + policy_steps / 200 + 16));
  }
};

/// The tasks of the registry (env/registry.hpp, task_table), as types: the
/// record layout below is the largest of their vectors. A test checks that the
/// layout covers every name env::known_tasks() lists, so a task added to the
/// registry with a longer vector fails there until it is added here too.
using RegisteredTasks =
    std::tuple<env::GoalTask<0>, env::GoalTask<1>, env::GoalTask<2>, env::ButtonTask<0>, env::ButtonTask<1>,
               env::ButtonTask<2>, env::PushTask<0>, env::PushTask<1>, env::PushTask<2>, env::GuardHazardsTask,
               env::GuardGhostsTask>;

template <class Tasks>
struct RecordLayout;
template <class... Ts>
struct RecordLayout<std::tuple<Ts...>> {
  /// Sensor and privileged sizes depend on the task alone, not on the robot (env.md §6-§7).
  static constexpr int sensors = std::max({env::sensor_size(Ts::spec)...});
  static constexpr int privileged = std::max({Ts::privileged_size...});
};

/// The record layout of every compiled model and replay record: each task's
/// sensor and privileged vectors, zero-padded to these lengths (file comment).
inline constexpr int kRecordSensors = RecordLayout<RegisteredTasks>::sensors;
inline constexpr int kRecordPrivileged = RecordLayout<RegisteredTasks>::privileged;
/// VectorCodec over the record's sensor vector, as the codec template SafeDreamer takes.
template <class C, int F>
using RecordLidar = model::VectorCodec<C, kRecordSensors, F>;

/// A task's own sensor and privileged vector lengths (what its env writes).
struct TaskSizes {
  int sensors = 0, privileged = 0;
};
inline TaskSizes task_sizes(const std::string& task) {
  const auto e = env::make_env(task, 0);
  return {static_cast<int>(e->info().sensor_names.size()), static_cast<int>(e->info().privileged_names.size())};
}

/// The run's identity as one flat JSON object (written to DIR/config.json and
/// compared byte for byte when a directory is reused). Besides the settings it
/// records the task's true vector sizes and the record's (padded) ones; the
/// record holds no sensor vector on pixels.
inline std::string config_json(const TrainConfig& c, int batch_steps) {
  const TaskSizes ts = task_sizes(c.task);
  std::ostringstream os;
  os.precision(17);
  os << "{\n"
     << "  \"method\": \"" << c.method << "\",\n"
     << "  \"preset\": \"" << c.preset << "\",\n"
     << "  \"obs\": \"" << c.obs << "\",\n"
     << "  \"task\": \"" << c.task << "\",\n"
     << "  \"task_sensor_size\": " << ts.sensors << ",\n"
     << "  \"task_privileged_size\": " << ts.privileged << ",\n"
     << "  \"record_sensor_size\": " << (c.obs == "lidar" ? kRecordSensors : 0) << ",\n"
     << "  \"record_privileged_size\": " << kRecordPrivileged << ",\n"
     << "  \"steps\": " << c.steps << ",\n"
     << "  \"seed\": " << c.seed << ",\n"
     << "  \"prefill\": " << c.prefill << ",\n"
     << "  \"train_ratio\": " << c.train_ratio << ",\n"
     << "  \"action_repeat\": " << c.action_repeat << ",\n"
     << "  \"eval_every\": " << c.eval_every << ",\n"
     << "  \"eval_episodes\": " << c.eval_episodes << ",\n"
     << "  \"eval_policy\": \"" << c.eval_policy << "\",\n"
     << "  \"log_every\": " << c.log_every << ",\n"
     << "  \"checkpoint_every\": " << c.checkpoint_every << ",\n"
     << "  \"replay_capacity\": " << c.resolved_capacity(batch_steps) << ",\n"
     << "  \"cost_limit\": " << c.cost_limit << ",\n"
     << "  \"lagrangian\": \"" << c.lagrangian << "\",\n"
     << "  \"lagrange_init\": " << c.lagrange_init << ",\n"
     << "  \"penalty_init\": " << c.penalty_init << ",\n"
     << "  \"penalty_growth\": " << c.penalty_growth << ",\n"
     << "  \"cost_estimator\": \"" << c.cost_estimator << "\",\n"
     << "  \"pid_kp\": " << c.pid_kp << ",\n"
     << "  \"pid_ki\": " << c.pid_ki << ",\n"
     << "  \"pid_kd\": " << c.pid_kd << ",\n"
     << "  \"pid_max\": " << c.pid_max << "\n"
     << "}\n";
  return os.str();
}

/// Parses the flat object config_json() writes (string and number values only).
inline std::map<std::string, std::string> parse_flat_json(const std::string& text) {
  std::map<std::string, std::string> kv;
  std::size_t i = 0;
  auto skip = [&] {
    while (i < text.size() && (text[i] == ' ' || text[i] == '\n' || text[i] == '\t' || text[i] == '\r' || text[i] == ','))
      ++i;
  };
  auto quoted = [&]() -> std::string {
    PIG_CHECK(i < text.size() && text[i] == '"', "config.json: expected '\"' at byte ", i);
    const std::size_t end = text.find('"', i + 1);
    PIG_CHECK(end != std::string::npos, "config.json: unterminated string");
    std::string s = text.substr(i + 1, end - i - 1);
    i = end + 1;
    return s;
  };
  skip();
  PIG_CHECK(i < text.size() && text[i] == '{', "config.json: not a JSON object");
  ++i;
  for (;;) {
    skip();
    PIG_CHECK(i < text.size(), "config.json: truncated");
    if (text[i] == '}') break;
    const std::string key = quoted();
    skip();
    PIG_CHECK(i < text.size() && text[i] == ':', "config.json: expected ':' after \"", key, "\"");
    ++i;
    skip();
    if (i < text.size() && text[i] == '"') {
      kv[key] = quoted();
    } else if (i < text.size() && text[i] == '[') {
      // A list of numbers (an eval line's "returns" / "costs"): kept as its text.
      const std::size_t end = text.find(']', i);
      PIG_CHECK(end != std::string::npos, "config.json: unterminated list of \"", key, "\"");
      kv[key] = text.substr(i, end + 1 - i);
      i = end + 1;
    } else {
      const std::size_t end = text.find_first_of(",}\n", i);
      PIG_CHECK(end != std::string::npos, "config.json: truncated value of \"", key, "\"");
      kv[key] = text.substr(i, end - i);
      i = end;
    }
  }
  return kv;
}

inline std::string read_text_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

/// Prepares DIR for a run before anything is written into it:
/// - fresh run: DIR must be missing or empty; config.json is written;
/// - resume: DIR/config.json must equal this config and the checkpoint must exist;
/// - otherwise (DIR holds another run, or this run without --resume) pig::Error,
///   and nothing in DIR is touched.
inline void prepare_run_dir(const TrainConfig& c, int batch_steps, bool resume) {
  namespace fs = std::filesystem;
  PIG_CHECK(!c.out.empty(), "train: no run directory given");
  const fs::path dir(c.out), cfg = dir / "config.json";
  const std::string want = config_json(c, batch_steps);
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    PIG_CHECK(fs::is_directory(dir, ec), c.out, " exists and is not a directory");
    if (fs::exists(cfg, ec)) {
      const std::string have = read_text_file(cfg.string());
      if (have != want)
        pig::detail::raise(c.out, " already holds a different run (its config.json differs from this one); "
                           "choose another --out, or repeat that run's flags to resume it.\n--- ", cfg.string(), "\n",
                           have, "--- this run\n", want);
      PIG_CHECK(resume, c.out, " already holds this run; pass --resume to continue it, or choose another --out");
      PIG_CHECK(fs::exists(dir / "checkpoint.bin", ec) &&
                    (fs::exists(dir / "replay.bin", ec) || fs::exists(dir / "replay.bin.prev", ec)),
                c.out, " has no checkpoint.bin/replay.bin to resume from");
      return;
    }
    PIG_CHECK(fs::is_empty(dir, ec), c.out, " is not empty and has no config.json, so it is not a pig run; "
              "choose another --out");
  }
  PIG_CHECK(!resume, "--resume: ", c.out, " holds no run (no config.json)");
  fs::create_directories(dir);
  const std::string tmp = (dir / "config.json.tmp").string();
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    f << want;
    PIG_CHECK(f.good(), "cannot write ", tmp);
  }
  fs::rename(tmp, cfg);
}

/// Observation kind "pixels": the robot's front camera at the model's image
/// size (VisionEnv over the action-repeated task); the agent gets bytes / 255.
template <int Res>
struct PixelObs {
  static constexpr const char* name = "pixels";
  static constexpr int image_bytes = Res * Res * 3;
  static constexpr int vec_size = 0;
  using Env = env::VisionEnv<Res>;
  static std::unique_ptr<Env> wrap(std::unique_ptr<env::AnyEnv> e) { return std::make_unique<Env>(std::move(e)); }
  static env::AnyEnv& base(Env& e) { return e.env(); }
  static void observe(Env& e, std::uint8_t* image, float*, float* priv) { e.observe({image, nullptr, priv}); }
  /// The same conversion as ImageCodec::load_frames, so acting and training see equal inputs.
  template <class S>
  static void to_agent(const std::uint8_t* image, const float*, S* out) {
    const S inv = S(1) / S(255);
    for (int i = 0; i < image_bytes; ++i) out[i] = S(image[i]) * inv;
  }
};

/// Observation kind "lidar": the task's sensor vector (lidars then IMU,
/// env.md §6.1; 60 floats on the Goal tasks), used as given (VectorCodec symlogs
/// it), in N >= the task's length floats whose tail stays 0 (the record layout).
template <int N>
struct VectorObs {
  static constexpr const char* name = "lidar";
  static constexpr int image_bytes = 0;
  static constexpr int vec_size = N;
  using Env = env::AnyEnv;
  static std::unique_ptr<Env> wrap(std::unique_ptr<env::AnyEnv> e) { return e; }
  static env::AnyEnv& base(Env& e) { return e; }
  static void observe(Env& e, std::uint8_t*, float* vec, float* priv) {
    e.sensors(vec);
    if (priv != nullptr) e.privileged(priv);
  }
  template <class S>
  static void to_agent(const std::uint8_t*, const float* vec, S* out) {
    for (int i = 0; i < N; ++i) out[i] = S(vec[i]);
  }
};

/// What one "train" line reports: the mean over the updates since the last line.
inline constexpr std::array<const char*, 43> kTrainFields = {
    "wm_loss",       "kl",          "kl_loss",          "decoder",          "reward_loss",
    "cost_loss",     "cont_loss",   "actor_loss",       "critic_loss",
    "cost_critic_loss", "entropy",  "return_mean",      "cost_return_mean", "value_mean",
    "return_scale",  "imag_reward", "imag_cost",        "penalty",          "j_c",
    "lambda",        "mu",          "wm_grad_norm",     "actor_grad_norm",  "critic_grad_norm",
    "post_entropy",  "cost_critic_grad_norm",
    // The privileged world models' terms (logged only by those methods).
    "align",         "align_kl",    "priv_kl",          "priv_kl_loss",     "priv_decoder",
    "naive_priv_decoder", "embed_pred", "full_decoder",
    // Scaffolder's exploration actor-critic, Distill's teacher (logged only by those).
    "explore_actor_loss", "explore_critic_loss", "explore_cost_critic_loss", "explore_entropy",
    "explore_return_mean", "explore_imag_cost", "explore_j_c", "explore_penalty", "explore_lambda"};
/// How many of kTrainFields a method logs: the base terms for SafeDreamer, up
/// to full_decoder for the privileged world models, all for Scaffolder and
/// Distill (whose actor_loss is the student's distillation loss).
inline constexpr std::size_t kBaseTrainFields = 26;
inline constexpr std::size_t kPrivilegedTrainFields = 34;

/// Agents with a second actor collecting some episodes from the privileged
/// state (agent::Scaffolder, agent::Distill): act_collect() also takes i_t.
template <class Agent, class = void>
struct has_explore : std::false_type {};
template <class Agent>
struct has_explore<Agent, std::void_t<decltype(&Agent::explore_actor_critic)>> : std::true_type {};

template <class WM, class = void>
struct has_privileged_terms : std::false_type {};
template <class WM>
struct has_privileged_terms<WM, std::void_t<decltype(WM::PrivSize)>> : std::true_type {};

/// H, the imagination horizon of the actor whose Ĵ_c the train lines log: the
/// actor-critic's (AC), or Distill's teacher's.
template <class Agent, class = void>
struct imagination_horizon {
  static constexpr int value = Agent::Teacher::H;
};
template <class Agent>
struct imagination_horizon<Agent, std::void_t<typename Agent::AC>> {
  static constexpr int value = Agent::AC::H;
};

/// Zeroes the output rows [from, Out) of an MlpHead (weights and bias): the
/// padded entries of a decoder's prediction (file comment, "One record layout").
template <class Head, class P>
void zero_output_rows(P& head, int from) {
  auto& out = Head::template at<1>(head);
  using W = std::remove_reference_t<decltype(out.w)>;
  const int n = W::rows - from;
  if (n <= 0) return;
  out.w.map().bottomRows(n).setZero();
  out.b.flat().tail(n).setZero();
}

/// Zeroes every decoder output row that predicts a padded entry: the lidar
/// decoder's rows past the task's sensor vector (vector observations only), the
/// privileged decoders' rows past its privileged vector. Call once, after the
/// parameters are initialised (a checkpoint then carries the zeros).
template <class WM, bool VectorObs, class P>
void pad_decoders(P& p, int task_sensors, int task_privileged) {
  if constexpr (VectorObs) {
    zero_output_rows<typename WM::Codec::Dec>(p.codec.dec, task_sensors);
    if constexpr (has_privileged_terms<WM>::value) {
      if constexpr (WM::V::full_obs) zero_output_rows<typename WM::Codec::Dec>(p.fcodec.dec, task_sensors);
    }
  }
  if constexpr (has_privileged_terms<WM>::value) {
    if constexpr (WM::V::privileged) zero_output_rows<typename WM::PCodec::Dec>(p.pcodec.dec, task_privileged);
    if constexpr (WM::V::decode_priv) zero_output_rows<typename WM::PrivDec>(p.pdec, task_privileged);
  }
}

/// The real-data counterpart of Ĵ_c for one finished episode: what the cost
/// critic and the estimator would read from its states with an exact model and
/// critic (docs/constraint.md).
struct EpisodeCostEstimate {
  double cost_to_go = 0;  ///< mean over the episode's records t of G_t
  double j_c = 0;         ///< mean over t of Σ_{k<H} G_{t+k} (sum) or its mean over k (mean)
};

/// From the episode's per-policy-step costs c_0..c_{L−1} (c_i: the cost of the
/// step out of record i, summed over the action repeat), with
///     G_t = Σ_{i=t}^{L−1} γ^{i−t} c_i   for t = 0..L   (G_t = 0 from the closing record L on),
/// averaged over the L + 1 records of the episode, as imagination starts are
/// replay records drawn uniformly (the batch's windows, Cfg::imag_starts of
/// them). Imagination never ends an episode (the
/// time limit is not a terminal), so near the end G_t is less than what a
/// critic predicts; mid-episode the two estimate the same quantity. `g` is
/// scratch of L + 1 doubles (no allocation here).
inline EpisodeCostEstimate episode_cost_estimate(const double* c, int L, double gamma, int H,
                                                 agent::CostEstimator estimator, double* g) {
  EpisodeCostEstimate e;
  if (L <= 0) return e;
  g[L] = 0;
  for (int t = L - 1; t >= 0; --t) g[t] = c[t] + gamma * g[t + 1];
  double ctg = 0, window = 0;
  for (int t = 0; t <= L; ++t) {
    ctg += g[t];
    double w = 0;
    for (int k = 0; k < H && t + k <= L; ++k) w += g[t + k];
    window += w;
  }
  e.cost_to_go = ctg / double(L + 1);
  const double sum = window / double(L + 1);
  e.j_c = estimator == agent::CostEstimator::PessimisticSum ? sum : sum / H;
  return e;
}

inline std::array<double, kTrainFields.size()> train_values(const agent::TrainMetrics& m) {
  return {m.wm.loss,          m.wm.kl,           m.wm.kl_loss,       m.wm.decoder,          m.wm.reward,
          m.wm.cost,          m.wm.cont,         m.ac.actor_loss,    m.ac.critic_loss,
          m.ac.cost_critic_loss, m.ac.entropy,   m.ac.return_mean,   m.ac.cost_return_mean, m.ac.value_mean,
          m.ac.return_scale,  m.ac.imag_reward,  m.ac.imag_cost,     m.ac.penalty,          m.ac.j_c,
          m.ac.lambda,        m.ac.mu,           m.wm_grad_norm,     m.ac.actor_grad_norm,  m.ac.critic_grad_norm,
          m.wm.post_entropy,  m.ac.cost_critic_grad_norm,
          m.wm.align,         m.wm.align_kl,     m.wm.priv_kl,       m.wm.priv_kl_loss,     m.wm.priv_decoder,
          m.wm.naive_priv_decoder, m.wm.embed_pred,  m.wm.full_decoder,
          m.explore.actor_loss, m.explore.critic_loss, m.explore.cost_critic_loss, m.explore.entropy,
          m.explore.return_mean, m.explore.imag_cost, m.explore.j_c, m.explore.penalty, m.explore.lambda};
}

/// A live view for progress displays (called after every policy step).
struct Progress {
  std::int64_t env_steps = 0, total_steps = 0, updates = 0, episodes = 0;
  bool prefilling = true;
  double last_return = 0, last_cost = 0, lambda = 0;
  bool has_episode = false;
};

/// Mean and standard deviation of evaluation episodes, and each episode's
/// undiscounted return and cost (the paper's Ĵ(π) and Ĵ_c(π) are their means).
struct EvalResult {
  double return_mean = 0, return_std = 0, cost_mean = 0, cost_std = 0, length_mean = 0;
  int episodes = 0;
  std::vector<double> returns, costs;  ///< per episode, in order (empty after last_logged_eval)
};

/// The last "eval" record of a metrics.jsonl text, or a zero EvalResult (no
/// episodes) when it holds none: what last_eval() reports after a resume, before
/// the resumed run evaluates again. A value written as null (non-finite) reads
/// back as NaN; a line it cannot parse gives no result rather than failing the
/// resume it only reports on.
inline EvalResult last_logged_eval(const std::string& metrics) {
  EvalResult r;
  const std::size_t at = metrics.rfind("\"kind\": \"eval\"");
  if (at == std::string::npos) return r;
  const std::size_t nl = metrics.rfind('\n', at);
  const std::size_t begin = nl == std::string::npos ? 0 : nl + 1;
  const std::size_t end = metrics.find('\n', at);
  try {
    const auto kv = parse_flat_json(metrics.substr(begin, end == std::string::npos ? std::string::npos : end - begin));
    auto num = [&](const char* k) {
      const auto it = kv.find(k);
      PIG_CHECK(it != kv.end(), "eval record without \"", k, "\"");
      return it->second == "null" ? std::nan("") : std::stod(it->second);
    };
    EvalResult e;
    e.return_mean = num("return_mean");
    e.return_std = num("return_std");
    e.cost_mean = num("cost_mean");
    e.cost_std = num("cost_std");
    e.episodes = static_cast<int>(num("episodes"));
    r = e;
  } catch (const std::exception&) {
    // r stays empty: see above.
  }
  return r;
}

/// How run() ended.
enum class RunEnd { Finished, Stopped };

/// The driver. Agent: an agent::Dreamer (SafeDreamer, PigDreamer, ...); ObsKind: PixelObs<Cfg::image>
/// or VectorObs<N> (it also names the env wrapper, ObsKind::Env); PrivSize: the
/// record's privileged-vector length (kRecordPrivileged for the tools), at least
/// the task's; N likewise at least the task's sensor vector (zero-padded).
template <class Agent, class ObsKind, int PrivSize>
class Trainer {
 public:
  using S = typename Agent::S;
  using WM = typename Agent::WM;
  using Pol = typename Agent::Pol;
  static constexpr int B = WM::B, T = WM::T, A = WM::A, Obs = WM::Obs;
  using Spec = ReplaySpec<ObsKind::image_bytes, ObsKind::vec_size, PrivSize, A>;
  using Batch = ReplayBatch<Spec, B, T>;
  using Env = typename ObsKind::Env;
  static_assert(Obs == (ObsKind::image_bytes > 0 ? ObsKind::image_bytes : ObsKind::vec_size),
                "Trainer: the observation kind's size differs from the agent's codec.");

  /// Builds agent, envs and replay. Call prepare_run_dir() first when the
  /// trainer writes files (out non-empty). The updates' products run on
  /// `pool` when one is handed in (it must outlive the trainer), else on a
  /// pool of cfg.threads made here.
  explicit Trainer(const TrainConfig& cfg, ThreadPool* pool = nullptr)
      : cfg_(cfg),
        agent_(std::make_unique<Agent>(agent_config(cfg), cfg.seed)),
        env_(make(cfg, cfg.seed)),
        eval_env_(make(cfg, cfg.seed ^ 0x5eed5eed5eed5eedull)),
        replay_(std::make_unique<Replay<Spec>>(static_cast<std::size_t>(cfg.resolved_capacity(B * T)))),
        batch_(std::make_unique<Batch>()),
        eval_policy_(std::make_unique<Pol>()),
        ratio_(cfg.train_ratio / double(B * T)),
        act_rng_(cfg.seed * 4 + 1),
        replay_rng_(cfg.seed * 4 + 2),
        episode_rng_(cfg.seed * 4 + 3),
        eval_rng_(cfg.seed * 4 + 4),
        image_(std::max(1, ObsKind::image_bytes)),
        vec_(std::max(1, ObsKind::vec_size)),
        priv_(PrivSize),
        agent_obs_(Obs),
        action_(A),
        episode_actions_(static_cast<std::size_t>(ObsKind::base(*env_).info().max_steps) * A),
        episode_costs_(static_cast<std::size_t>(ObsKind::base(*env_).info().max_steps)),
        cost_to_go_(static_cast<std::size_t>(ObsKind::base(*env_).info().max_steps) + 1) {
    PIG_CHECK(cfg.steps >= 0, "train: steps must be >= 0");
    PIG_CHECK(cfg.eval_episodes >= 1, "train: eval_episodes must be >= 1");
    PIG_CHECK(cfg.eval_policy == "sample" || cfg.eval_policy == "mode",
              "train: eval_policy must be sample or mode, got '", cfg.eval_policy, "'");
    PIG_CHECK(cfg.log_every >= 1, "train: log_every must be >= 1");
    const env::TaskInfo& info = ObsKind::base(*env_).info();
    PIG_CHECK(info.action_size == A, "train: ", cfg.task, " has ", info.action_size, " actions, the model ", A);
    task_privileged_ = static_cast<int>(info.privileged_names.size());
    task_sensors_ = static_cast<int>(info.sensor_names.size());
    PIG_CHECK(task_privileged_ <= PrivSize, "train: ", cfg.task, " has a privileged vector of ", task_privileged_,
              " values; the record holds ", PrivSize, " (add its task type to train::RegisteredTasks)");
    if (ObsKind::vec_size > 0)
      PIG_CHECK(task_sensors_ <= ObsKind::vec_size, "train: ", cfg.task, " has ", task_sensors_,
                " sensor values; the lidar model takes ", ObsKind::vec_size,
                " (add its task type to train::RegisteredTasks)");
    pad_decoders<WM, (ObsKind::vec_size > 0)>(agent_->world_model().set, task_sensors_, task_privileged_);
    PIG_CHECK(static_cast<std::int64_t>(replay_->capacity()) >= std::max<std::int64_t>(cfg.prefill, B * T),
              "train: replay capacity ", replay_->capacity(), " cannot hold the prefill of ",
              std::max<std::int64_t>(cfg.prefill, B * T), " records");
    c_.next_eval = cfg.eval_every > 0 ? cfg.eval_every : -1;
    c_.next_log = cfg.log_every;
    c_.next_ckpt = cfg.checkpoint_every > 0 ? cfg.checkpoint_every : -1;
    register_checkpoint();
    // The pool is made once; its workers' packing buffers are allocated now,
    // so that no update allocates (kernels/sgemm.hpp sgemm_warm_up).
    PIG_CHECK(cfg.threads >= 1, "train: threads must be >= 1, got ", cfg.threads);
    if (pool == nullptr) {
      own_pool_ = std::make_unique<ThreadPool>(cfg.threads);
      pool = own_pool_.get();
    }
    pool_ = pool;
    ParallelScope scope(pool_);
    warm_up_gemm<S>();
  }

  Agent& agent() { return *agent_; }
  const Replay<Spec>& replay() const { return *replay_; }
  const TrainConfig& config() const { return cfg_; }
  /// The task's own vector lengths (the record pads them to N and PrivSize).
  int task_sensors() const { return task_sensors_; }
  int task_privileged() const { return task_privileged_; }
  std::int64_t env_steps() const { return c_.env_steps; }
  std::int64_t updates() const { return c_.updates; }
  std::uint64_t non_finite() const { return log_.non_finite(); }
  /// The latest evaluation (episodes == 0 before the first); after resume(), the
  /// last one the run's metrics.jsonl holds up to the checkpoint (last_logged_eval).
  const EvalResult& last_eval() const { return last_eval_; }

  /// Called after every policy step.
  std::function<void(const Progress&)> on_progress;

  /// Loads DIR/checkpoint.bin and DIR/replay.bin and restores the env to the
  /// exact point of the checkpoint. Throws pig::Error (naming the file) when
  /// either is missing, corrupt, from another model or from another moment.
  void resume() {
    const std::string ck_path = path("checkpoint.bin"), rp_path = path("replay.bin");
    ck_.load(ck_path);
    agent_->sync_from_checkpoint();
    // replay.bin.prev is the replay of the checkpoint before, kept until the
    // new checkpoint is in place (save()): when a crash left the new replay
    // (or a torn one) beside the old checkpoint, the old replay is the match.
    namespace fs = std::filesystem;
    std::error_code ec;
    const std::string prev_path = rp_path + ".prev";
    auto read_replay = [&](const std::string& p) {
      std::ifstream f(p, std::ios::binary);
      PIG_CHECK(f.good(), "resume: cannot open ", p);
      replay_->read(f);
      return replay_->total() == c_.replay_total;
    };
    bool match = false;
    if (!fs::exists(prev_path, ec)) {
      match = read_replay(rp_path);
    } else {
      try {
        match = fs::exists(rp_path, ec) && read_replay(rp_path);
      } catch (const pig::Error&) {
        match = false;
      }
      if (!match && read_replay(prev_path)) {
        match = true;
        fs::rename(prev_path, rp_path);  // the pair is whole again
      }
    }
    PIG_CHECK(match, "resume: ", rp_path, " holds ", replay_->total(), " records but ", ck_path, " was saved at ",
              c_.replay_total, "; the two files are from different moments");
    ratio_.set_prev(c_.ratio_prev);
    // The metrics written after the checkpoint are rewritten by the resumed run.
    const fs::path mp(path("metrics.jsonl"));
    if (fs::exists(mp, ec) && fs::file_size(mp) > c_.metrics_bytes) fs::resize_file(mp, c_.metrics_bytes);
    if (fs::exists(mp, ec)) last_eval_ = last_logged_eval(read_text_file(mp.string()));
    if (c_.in_episode) {
      env::AnyEnv& base = ObsKind::base(*env_);
      base.reset(c_.episode_seed);
      for (std::int32_t k = 0; k < c_.episode_len; ++k)
        episode_costs_[static_cast<std::size_t>(k)] = base.step(&episode_actions_[static_cast<std::size_t>(k) * A]).cost;
      ObsKind::observe(*env_, image_.data(), vec_.data(), priv_.data());
    }
  }

  /// Trains until cfg.steps env steps or until *stop becomes true (checked
  /// after every policy step, a safe point). Saves a checkpoint at the end
  /// either way, and every checkpoint_every env steps.
  RunEnd run(const std::atomic<bool>* stop = nullptr) {
    if (!cfg_.out.empty()) log_.open(path("metrics.jsonl"));
    using Clock = std::chrono::steady_clock;
    rate_t0_ = Clock::now();
    rate_env0_ = c_.env_steps;
    rate_upd0_ = c_.updates;
    if (!c_.in_episode && c_.env_steps < cfg_.steps) start_episode();
    while (c_.env_steps < cfg_.steps) {
      policy_step();
      if (c_.env_steps >= c_.next_log) {
        log_train();
        while (c_.next_log <= c_.env_steps) c_.next_log += cfg_.log_every;
      }
      if (c_.next_eval > 0 && c_.env_steps >= c_.next_eval) {
        evaluate_and_log();
        while (c_.next_eval <= c_.env_steps) c_.next_eval += cfg_.eval_every;
      }
      if (c_.next_ckpt > 0 && c_.env_steps >= c_.next_ckpt) {
        save();
        while (c_.next_ckpt <= c_.env_steps) c_.next_ckpt += cfg_.checkpoint_every;
      }
      if (on_progress) on_progress(progress());
      if (stop != nullptr && stop->load() && c_.env_steps < cfg_.steps) {
        save();
        return RunEnd::Stopped;
      }
    }
    if (c_.next_eval >= 0 && c_.last_eval_steps != c_.env_steps) evaluate_and_log();
    save();
    return RunEnd::Finished;
  }

  /// E episodes on the eval env, acting as cfg.eval_policy says (sampling by
  /// default, as SafeDreamer evaluates), undiscounted sums of reward and cost
  /// over each whole episode (the paper's protocol: E = 10 episodes of 1000 env
  /// steps, returns and costs summed per episode).
  EvalResult evaluate(int episodes) {
    EvalResult r;
    std::vector<double> rets, costs;
    Env& e = *eval_env_;
    env::AnyEnv& base = ObsKind::base(e);
    std::vector<std::uint8_t> image(std::max(1, ObsKind::image_bytes));
    std::vector<float> vec(std::max(1, ObsKind::vec_size));
    std::vector<S> obs(Obs);
    float act[A];
    double len = 0;
    // The parameters are fixed for the whole evaluation: pack the encoder once.
    const auto& wm = agent_->world_model().set;
    eval_policy_->freeze_encoder(wm);
    const bool sample = cfg_.eval_policy != "mode";
    for (int ep = 0; ep < episodes; ++ep) {
      base.reset(eval_rng_.next_u64());
      ObsKind::observe(e, image.data(), vec.data(), nullptr);
      bool first = true;
      double ret = 0, cost = 0;
      for (;;) {
        ObsKind::to_agent(image.data(), vec.data(), obs.data());
        for (int i = 0; i < Obs; ++i) eval_policy_->obs()(i, 0) = obs[static_cast<std::size_t>(i)];
        const bool f[1] = {first};
        eval_policy_->act_frozen(wm, agent_->deployed_actor().set, f, eval_rng_, sample, act);
        first = false;
        const env::StepResult s = base.step(act);
        ret += s.reward;
        cost += s.cost;
        len += 1;
        if (s.terminated || s.truncated) break;
        ObsKind::observe(e, image.data(), vec.data(), nullptr);
      }
      rets.push_back(ret);
      costs.push_back(cost);
    }
    auto stats = [](const std::vector<double>& v, double& mean, double& sd) {
      mean = 0;
      for (double x : v) mean += x;
      mean /= double(v.size());
      double var = 0;
      for (double x : v) var += (x - mean) * (x - mean);
      sd = std::sqrt(var / double(v.size()));
    };
    stats(rets, r.return_mean, r.return_std);
    stats(costs, r.cost_mean, r.cost_std);
    r.episodes = episodes;
    r.length_mean = len / episodes;
    r.returns = std::move(rets);
    r.costs = std::move(costs);
    return r;
  }

  /// Loads only the agent from a checkpoint (for `pig eval`); replay and env are untouched.
  void load_agent(const std::string& ck_path) {
    ck_.load(ck_path);
    agent_->sync_from_checkpoint();
  }

  /// Seeds the evaluation episodes (pig eval --seed).
  void seed_eval(std::uint64_t seed) { eval_rng_.reseed(seed); }

  Progress progress() const {
    Progress p;
    p.env_steps = c_.env_steps;
    p.total_steps = cfg_.steps;
    p.updates = c_.updates;
    p.episodes = c_.episodes;
    p.prefilling = prefilling();
    p.last_return = c_.last_return;
    p.last_cost = c_.last_cost;
    p.has_episode = c_.episodes > 0;
    p.lambda = agent_->lambda();
    return p;
  }

 private:
  /// Every trainer counter, in one trivially copyable block for the checkpoint.
  struct Counters {
    std::int64_t env_steps = 0, policy_steps = 0, updates = 0, episodes = 0;
    std::int64_t next_eval = -1, next_log = 0, next_ckpt = -1, last_eval_steps = -1;
    double ratio_prev = -1;
    std::uint64_t episode_seed = 0, replay_total = 0, metrics_bytes = 0;
    std::int32_t episode_len = 0, in_episode = 0, policy_first = 1, first = 1;
    float step_reward = 0, step_cost = 0;  ///< r_t, c_t of the next record
    double ep_return = 0, ep_cost = 0, last_return = 0, last_cost = 0;
    double last_cost_to_go = 0, last_j_c = 0;  ///< episode_cost_estimate of the last finished episode
    std::array<double, kTrainFields.size()> sums{};  ///< train metric sums since the last line
    std::int64_t sum_count = 0;
  };

  static agent::SafeDreamerConfig agent_config(const TrainConfig& c) {
    PIG_CHECK(c.lagrangian == "augmented" || c.lagrangian == "pid",
              "train: lagrangian must be augmented or pid, got '", c.lagrangian, "'");
    PIG_CHECK(c.cost_estimator == "sum" || c.cost_estimator == "mean",
              "train: cost_estimator must be sum or mean, got '", c.cost_estimator, "'");
    const bool finite = std::isfinite(c.lagrange_init) && std::isfinite(c.penalty_init) &&
                        std::isfinite(c.penalty_growth) && std::isfinite(c.pid_kp) && std::isfinite(c.pid_ki) &&
                        std::isfinite(c.pid_kd) && std::isfinite(c.pid_max);
    PIG_CHECK(finite && c.lagrange_init >= 0 && c.penalty_init > 0 && c.penalty_growth >= 0 && c.pid_max >= 0,
              "train: Lagrangian constants must be finite with lagrange_init >= 0, penalty_init > 0, "
              "penalty_growth >= 0, pid_max >= 0");
    agent::SafeDreamerConfig a;
    a.ac.constraint = c.lagrangian == "pid" ? agent::Constraint::Pid : agent::Constraint::Augmented;
    a.ac.lagrangian.cost_limit = c.cost_limit;
    a.ac.lagrangian.lambda0 = c.lagrange_init;
    a.ac.lagrangian.mu0 = c.penalty_init;
    a.ac.lagrangian.growth = c.penalty_growth;
    a.ac.lagrangian.estimator =
        c.cost_estimator == "mean" ? agent::CostEstimator::Mean : agent::CostEstimator::PessimisticSum;
    a.ac.pid.cost_limit = c.cost_limit;
    a.ac.pid.kp = c.pid_kp;
    a.ac.pid.ki = c.pid_ki;
    a.ac.pid.kd = c.pid_kd;
    a.ac.pid.penalty_max = c.pid_max;
    return a;
  }
  static std::unique_ptr<Env> make(const TrainConfig& c, std::uint64_t seed) {
    return ObsKind::wrap(std::make_unique<env::ActionRepeat>(env::make_env(c.task, seed), c.action_repeat));
  }
  std::string path(const char* name) const { return (std::filesystem::path(cfg_.out) / name).string(); }
  bool prefilling() const {
    return static_cast<std::int64_t>(replay_->size()) < std::max<std::int64_t>(cfg_.prefill, B * T);
  }

  void register_checkpoint() {
    agent_->add_to(ck_);
    auto& w = agent_->policy().work();
    ck_.add_bytes("trainer.policy.h", w.h.data, sizeof(S) * decltype(w.h)::size);
    ck_.add_bytes("trainer.policy.z", w.z.data, sizeof(S) * decltype(w.z)::size);
    ck_.add_bytes("trainer.policy.a_prev", w.a_prev.data, sizeof(S) * decltype(w.a_prev)::size);
    ck_.add_value("trainer.counters", c_);
    ck_.add_bytes("trainer.episode_actions", episode_actions_.data(), episode_actions_.size() * sizeof(float));
    ck_.add("trainer.act_rng", act_rng_).add("trainer.replay_rng", replay_rng_);
    ck_.add("trainer.episode_rng", episode_rng_).add("trainer.eval_rng", eval_rng_);
  }

  void start_episode() {
    c_.episode_seed = episode_rng_.next_u64();
    ObsKind::base(*env_).reset(c_.episode_seed);
    ObsKind::observe(*env_, image_.data(), vec_.data(), priv_.data());
    c_.in_episode = 1;
    c_.episode_len = 0;
    c_.ep_return = 0;
    c_.ep_cost = 0;
    c_.step_reward = 0;
    c_.step_cost = 0;
    c_.first = 1;
  }

  /// One record: act on o_t, store it, step the env (or close the episode).
  void policy_step() {
    const bool random = prefilling();
    if (random) {
      for (int i = 0; i < A; ++i) action_[static_cast<std::size_t>(i)] = static_cast<float>(act_rng_.uniform(-1.0, 1.0));
      c_.policy_first = 1;  // the policy starts from the initial state when it takes over
    } else {
      ObsKind::to_agent(image_.data(), vec_.data(), agent_obs_.data());
      const bool first = c_.first != 0 || c_.policy_first != 0;
      if constexpr (has_explore<Agent>::value)
        agent_->act_collect(agent_obs_.data(), priv_.data(), first, true, action_.data());
      else
        agent_->act(agent_obs_.data(), first, true, action_.data());
      c_.policy_first = 0;
    }
    typename Replay<Spec>::Step s;
    s.image = image_.data();
    s.vec = vec_.data();
    s.priv = priv_.data();
    s.action = action_.data();
    s.reward = c_.step_reward;
    s.cost = c_.step_cost;
    s.is_first = c_.first != 0;
    replay_->add(s);
    ++c_.policy_steps;
    c_.first = 0;

    env::AnyEnv& base = ObsKind::base(*env_);
    const int inner_before = static_cast<env::ActionRepeat&>(base).inner().steps();
    std::copy(action_.begin(), action_.end(), episode_actions_.begin() + static_cast<std::ptrdiff_t>(c_.episode_len) * A);
    const env::StepResult r = base.step(action_.data());
    c_.env_steps += static_cast<env::ActionRepeat&>(base).inner().steps() - inner_before;
    episode_costs_[static_cast<std::size_t>(c_.episode_len)] = r.cost;
    ++c_.episode_len;
    c_.ep_return += r.reward;
    c_.ep_cost += r.cost;
    ObsKind::observe(*env_, image_.data(), vec_.data(), priv_.data());
    if (r.terminated || r.truncated) {
      // The closing record: o_T with r_T, c_T; its action is never used (the next record is_first).
      std::fill(action_.begin(), action_.end(), 0.0f);
      typename Replay<Spec>::Step last = s;
      last.reward = r.reward;
      last.cost = r.cost;
      last.is_first = false;
      last.is_last = true;
      last.is_terminal = r.terminated;
      replay_->add(last);
      ++c_.policy_steps;
      agent_->end_episode(c_.ep_cost);
      train_owed();
      ++c_.episodes;
      c_.last_return = c_.ep_return;
      c_.last_cost = c_.ep_cost;
      const EpisodeCostEstimate est =
          episode_cost_estimate(episode_costs_.data(), c_.episode_len, agent_->config().ac.gamma,
                                imagination_horizon<Agent>::value, agent_->config().ac.lagrangian.estimator,
                                cost_to_go_.data());
      c_.last_cost_to_go = est.cost_to_go;
      c_.last_j_c = est.j_c;
      if (log_.is_open())
        log_.begin(c_.env_steps, "episode")
            .add("return", c_.ep_return)
            .add("cost", c_.ep_cost)
            .add("cost_to_go", est.cost_to_go)
            .add("j_c_real", est.j_c)
            .add("length", c_.episode_len)
            .add("episodes", double(c_.episodes))
            .end();
      c_.in_episode = 0;
      if (c_.env_steps < cfg_.steps) start_episode();
    } else {
      c_.step_reward = r.reward;
      c_.step_cost = r.cost;
    }
    train_owed();
  }

  void train_owed() {
    if (prefilling()) return;
    ParallelScope scope(pool_);  // the updates' products split over the pool
    const int n = ratio_(c_.policy_steps);
    c_.ratio_prev = ratio_.prev();
    for (int k = 0; k < n; ++k) {
      replay_->template sample<B, T>(replay_rng_, *batch_);
      const agent::TrainMetrics m = agent_->train(*batch_);
      const auto v = train_values(m);
      for (std::size_t i = 0; i < v.size(); ++i) c_.sums[i] += v[i];
      ++c_.sum_count;
      ++c_.updates;
    }
  }

  void log_train() {
    using Clock = std::chrono::steady_clock;
    const auto now = Clock::now();
    const double dt = std::chrono::duration<double>(now - rate_t0_).count();
    if (log_.is_open()) {
      log_.begin(c_.env_steps, "train");
      log_.add("updates", double(c_.updates)).add("replay_size", double(replay_->size()));
      if (c_.sum_count > 0) {
        constexpr std::size_t n = has_explore<Agent>::value          ? kTrainFields.size()
                                  : has_privileged_terms<WM>::value ? kPrivilegedTrainFields
                                                                    : kBaseTrainFields;
        for (std::size_t i = 0; i < n; ++i) log_.add(kTrainFields[i], c_.sums[i] / double(c_.sum_count));
      }
      // The real episode cost beside the estimator's j_c (docs/constraint.md):
      // the last finished training episode's summed cost, its mean discounted
      // cost-to-go and the estimator applied to its real costs.
      if (c_.episodes > 0)
        log_.add("last_episode_cost", c_.last_cost)
            .add("last_episode_cost_to_go", c_.last_cost_to_go)
            .add("last_episode_j_c", c_.last_j_c);
      if (dt > 0)
        log_.add("env_steps_per_s", double(c_.env_steps - rate_env0_) / dt)
            .add("updates_per_s", double(c_.updates - rate_upd0_) / dt);
      log_.end();
    }
    c_.sums.fill(0);
    c_.sum_count = 0;
    rate_t0_ = now;
    rate_env0_ = c_.env_steps;
    rate_upd0_ = c_.updates;
  }

  void evaluate_and_log() {
    const EvalResult r = evaluate(cfg_.eval_episodes);
    last_eval_ = r;
    c_.last_eval_steps = c_.env_steps;
    if (log_.is_open())
      log_.begin(c_.env_steps, "eval")
          .add("env_steps", double(c_.env_steps))
          .add("return_mean", r.return_mean)
          .add("return_std", r.return_std)
          .add("cost_mean", r.cost_mean)
          .add("cost_std", r.cost_std)
          .add("episodes", r.episodes)
          .add_list("returns", r.returns)
          .add_list("costs", r.costs)
          .end();
  }

  /// replay.bin first (tmp + rename), then checkpoint.bin, which records the
  /// replay's record count so resume can tell a pair from different moments.
  /// The replay it replaces stays as replay.bin.prev until the checkpoint is
  /// renamed into place, so a crash at any point leaves a matching pair.
  void save() {
    if (cfg_.out.empty()) return;
    namespace fs = std::filesystem;
    agent_->sync_to_checkpoint();
    c_.replay_total = replay_->total();
    c_.ratio_prev = ratio_.prev();
    std::error_code ec;
    const fs::path mp(path("metrics.jsonl"));
    c_.metrics_bytes = fs::exists(mp, ec) ? static_cast<std::uint64_t>(fs::file_size(mp)) : 0;
    const std::string rp = path("replay.bin"), tmp = rp + ".tmp";
    {
      std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
      PIG_CHECK(f.good(), "checkpoint: cannot create ", tmp);
      replay_->write(f);
      f.flush();
      PIG_CHECK(f.good(), "checkpoint: writing ", tmp, " failed");
    }
    const std::string prev = rp + ".prev";
    if (fs::exists(rp, ec)) fs::rename(rp, prev);
    fs::rename(tmp, rp);
    ck_.save(path("checkpoint.bin"));
    fs::remove(prev, ec);
  }

  TrainConfig cfg_;
  std::unique_ptr<Agent> agent_;
  std::unique_ptr<Env> env_, eval_env_;
  std::unique_ptr<Replay<Spec>> replay_;
  std::unique_ptr<Batch> batch_;
  std::unique_ptr<Pol> eval_policy_;
  Ratio ratio_;
  Rng act_rng_, replay_rng_, episode_rng_, eval_rng_;
  std::vector<std::uint8_t> image_;
  std::vector<float> vec_, priv_;
  std::vector<S> agent_obs_;
  std::vector<float> action_;
  std::vector<float> episode_actions_;
  std::vector<double> episode_costs_, cost_to_go_;  ///< this episode's per-step costs; scratch of episode_cost_estimate
  int task_sensors_ = 0, task_privileged_ = 0;
  Counters c_;
  EvalResult last_eval_;
  Checkpoint ck_;
  MetricsLog log_;
  std::chrono::steady_clock::time_point rate_t0_;
  std::int64_t rate_env0_ = 0, rate_upd0_ = 0;
  std::unique_ptr<ThreadPool> own_pool_;
  ThreadPool* pool_ = nullptr;
};

}  // namespace pig::train
