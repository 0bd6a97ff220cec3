// SPDX-License-Identifier: MIT
// pig train: one method (tools/methods.hpp) on one task (pig::train::Trainer,
// algo.md §10); and the run-directory side of `pig eval` and `pig export`.
//
//   DIR/config.json      the run's identity, written first; a reused DIR must match
//   DIR/metrics.jsonl    "train", "episode" and "eval" lines (tools/plot.py reads them)
//   DIR/checkpoint.bin   agent + trainer state, every --checkpoint-every steps, at the end and on SIGINT/SIGTERM
//   DIR/replay.bin       the replay ring, saved with every checkpoint
//   DIR/segments.jsonl   one line per `pig train` process on DIR: its start and its binary (tools/segments.hpp)
//
// The compiled models live in tools/method_*.cpp (each preset x observation kind
// is one template instantiation, minutes of compile time on 2 cores), all sized
// for one record layout that holds every registered task's sensor and privileged
// vectors, zero-padded (train/trainer.hpp): one model serves every --task.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <thread>
#include <vector>

#include <sched.h>

#include "args.hpp"
#include "commands.hpp"
#include "methods.hpp"
#include "run_job.hpp"
#include "pig/env/registry.hpp"
#include "pig/model/config.hpp"
#include "pig/train/trainer.hpp"

namespace pig::tools {

std::atomic<bool> g_stop{false};
extern "C" void pig_on_signal(int) { g_stop.store(true); }

namespace {

const char* train_usage_head() {
  return "usage: pig train --out DIR [flags]\n"
         "\n"
         "Trains a safe model-based agent on one task and writes DIR/config.json,\n"
         "DIR/metrics.jsonl, DIR/checkpoint.bin, DIR/replay.bin and DIR/segments.jsonl\n"
         "(one line per process on DIR: where it started and the SHA-256 of its binary).\n"
         "\n"
         "  --method M          pigdreamer (default) | safedreamer | pig_unprivileged (the paper's\n"
         "                      \"PIG -Unprivileged\" ablation: SafeDreamer under its own label)\n"
         "                      | informed_dreamer | pig_norep | pig_nli | scaffolder | distill\n"
         "                      compiled into this binary:\n";
}

const char* train_usage_tail() {
  return "  --task NAME         any registered task (default SafetyPointGoal1): Safety + Point|Car|Racecar\n"
         "                      + Goal|Button|Push 0|1|2, or + Goal8Hazards|Goal8Ghosts (a wrong name\n"
         "                      lists them all); one model serves all: the record pads each task's\n"
         "                      sensor and privileged vectors with zeros to the longest (config.json\n"
         "                      records both sizes)\n"
         "  --preset P          small (CPU default) | tiny (tests) | paper (algo.md §8; only the methods\n"
         "                      the build lists in -DPIG_CLI_PAPER_METHODS, none by default)\n"
         "  --obs O             pixels (64x64 camera on small, 16x16 on tiny) | lidar (default pixels)\n"
         "  --steps N           env steps (default 100000; 4 env steps per policy step)\n"
         "  --seed S            seed of everything (default 0)\n"
         "  --out DIR           run directory (required; refused if it holds another run)\n"
         "  --resume            continue the run in DIR from its checkpoint\n"
         "  --threads N         threads of the updates' products (default: every core this process\n"
         "                      may use; at most that). The same floats for any N, so a run may\n"
         "                      resume under another; segments.jsonl records each process's N\n"
         "  --train-ratio R     replayed steps per policy step (default 512; updates/step = R/(B*T))\n"
         "  --prefill N         random-policy records before training (default and minimum B*T)\n"
         "  --action-repeat K   env steps per policy step (default 4)\n"
         "  --eval-every N      env steps between evaluations (default 10000; 0: none)\n"
         "  --eval-episodes E   episodes per evaluation (default 10: the paper's E = 10 episodes of\n"
         "                      1000 env steps, return and cost summed per episode; the eval line\n"
         "                      keeps each episode's in \"returns\" and \"costs\")\n"
         "  --eval-policy P     sample (default) | mode: the evaluations act with a ~ pi(a|s) sampled,\n"
         "                      as SafeDreamer and DreamerV3 evaluate (agent.py, Agent.policy,\n"
         "                      mode 'eval'), or with the actor's mode (its mean action)\n"
         "  --log-every N       env steps between train metric lines (default 1000)\n"
         "  --checkpoint-every N env steps between checkpoints (default 10000; 0: only at the end)\n"
         "  --replay-capacity N records (default: the whole run, at most 1e6)\n"
         "  --cost-limit D      d (default 2, the paper's): the Lagrangian keeps the estimate J_c <= d.\n"
         "                      J_c is not an episode's cost. From replay states of a batch (all 1024\n"
         "                      on paper, 256 drawn on small) the actor imagines H steps (15; tiny 4),\n"
         "                      and J_c averages over them; C_k, the cost lambda-return from\n"
         "                      imagined step k, estimates the discounted cost-to-go\n"
         "                      sum_j gamma^j c_(k+j) (gamma = 1-1/333 per policy step, c = cost per\n"
         "                      policy step; imagined episodes never end). With --cost-estimator\n"
         "                        sum   J_c = sum_(k<H) C_k, at a steady cost rate ~ H c/(1-gamma),\n"
         "                              i.e. H K 333/1000 = 20x the cost of a 1000-env-step episode\n"
         "                              (K = 4 env steps per policy step, H = 15): d = 2 allows about\n"
         "                              0.1 cost per episode\n"
         "                        mean  J_c = mean_(k<H) C_k ~ c/(1-gamma) = 1.33x the episode cost:\n"
         "                              d = 2 allows about 1.5\n"
         "                      Each train line logs j_c (J_c) beside last_episode_cost (the last\n"
         "                      training episode's summed cost) and last_episode_j_c (J_c computed\n"
         "                      from that episode's real costs); pig plot --constraint draws them.\n"
         "                      docs/constraint.md has the derivation.\n"
         "  --cost-estimator E  sum (default; SafeDreamer's pessimistic estimate, the paper's pairing\n"
         "                      with d = 2) | mean (see --cost-limit)\n"
         "  --lagrangian L      augmented (default, the paper's; per actor update) | pid (per\n"
         "                      finished episode)\n"
         "  --lagrange-init X   augmented: initial multiplier lambda_0: a number, safedreamer (1e-6,\n"
         "                      the default: SafeDreamer's lagrange_multiplier_init) or paper (0.01:\n"
         "                      the paper's table, \"Initial Lagrangian multiplier lambda_p0\")\n"
         "  --penalty-init X    augmented: initial penalty mu_0: a number, safedreamer (5e-9, the\n"
         "                      default: SafeDreamer's penalty_multiplier_init) or paper (1e-6: the\n"
         "                      paper's table, \"Initial penalty multiplier mu_0 = 1^-6\")\n"
         "  --penalty-growth X  augmented: mu <- mu (1 + X) per update, capped at 1 (default 1e-5,\n"
         "                      SafeDreamer's; the paper's table gives no growth, only a \"penalty\n"
         "                      term nu = 5^-9\" that its update equations do not use)\n"
         "  --pid-kp, --pid-ki, --pid-kd X   pid gains (defaults 0, 0.1, 0: SafeDreamer's; the\n"
         "                      paper's table lists 0.01, 0.1, 0.01 for its planner variant)\n"
         "  --pid-max X         pid: penalty cap (default 100, SafeDreamer's; the paper's table 0.75)\n"
         "  --quiet             no progress line\n";
}

}  // namespace

const char* train_usage() {
  // Built once: the "compiled" lines come from each method's unit (what this binary carries).
  static const std::string text = [] {
    std::string carried;
    for (const Method& m : kMethods)
      carried += "                        " + std::string(m.name) + ": " + m.compiled() + "\n";
    return std::string(train_usage_head()) + carried + train_usage_tail();
  }();
  return text.c_str();
}

namespace {

/// The method's entry in kMethods; a UsageError naming the known ones otherwise.
const Method& find_method(const std::string& name) {
  for (const Method& m : kMethods)
    if (name == m.name) return m;
  std::string known;
  for (const Method& m : kMethods) known += std::string(known.empty() ? "" : ", ") + m.name;
  throw UsageError("unknown method '" + name + "' (known: " + known + ")");
}

/// A number of config.json, parsed whole (surrounding blanks aside). A hand-edited or
/// damaged file then gets an error naming the file, the key and the text it holds.
template <class T>
T config_number(const std::string& path, const char* key, std::string text) {
  const std::size_t first = text.find_first_not_of(" \t\r");
  text = first == std::string::npos ? std::string() : text.substr(first, text.find_last_not_of(" \t\r") - first + 1);
  const std::optional<T> v = parse_whole<T>(text);
  if (!v)
    pig::detail::raise(path, ": \"", key, "\" should be ",
                       std::is_floating_point_v<T> ? "a finite number"
                       : std::is_unsigned_v<T>     ? "an integer >= 0"
                                                   : "an integer",
                       " that fits its type, not '", text, "'");
  return *v;
}

/// Reads DIR/config.json back into a TrainConfig (eval and export).
train::TrainConfig read_run_config(const std::string& dir) {
  const std::string path = (std::filesystem::path(dir) / "config.json").string();
  if (!std::filesystem::exists(path))
    pig::detail::raise(dir, " has no config.json; is it a pig train run directory?");
  const auto kv = train::parse_flat_json(train::read_text_file(path));
  auto get = [&](const char* k) -> std::string {
    const auto it = kv.find(k);
    if (it == kv.end()) pig::detail::raise(path, ": missing \"", k, "\"");
    return it->second;
  };
  train::TrainConfig c;
  c.method = get("method");
  c.preset = get("preset");
  c.obs = get("obs");
  c.task = get("task");
  c.steps = config_number<decltype(c.steps)>(path, "steps", get("steps"));
  c.seed = config_number<decltype(c.seed)>(path, "seed", get("seed"));
  c.prefill = config_number<decltype(c.prefill)>(path, "prefill", get("prefill"));
  c.train_ratio = config_number<decltype(c.train_ratio)>(path, "train_ratio", get("train_ratio"));
  c.action_repeat = config_number<decltype(c.action_repeat)>(path, "action_repeat", get("action_repeat"));
  c.cost_limit = config_number<decltype(c.cost_limit)>(path, "cost_limit", get("cost_limit"));
  // Runs written before the constraint became configurable have no such keys:
  // they ran with the defaults.
  auto str = [&](const char* k, const std::string& fallback) {
    const auto it = kv.find(k);
    return it == kv.end() ? fallback : it->second;
  };
  c.lagrangian = str("lagrangian", c.lagrangian);
  c.eval_policy = str("eval_policy", c.eval_policy);
  c.cost_estimator = str("cost_estimator", c.cost_estimator);
  auto num = [&](const char* k, double fallback) {
    const auto it = kv.find(k);
    return it == kv.end() ? fallback : config_number<double>(path, k, it->second);
  };
  c.lagrange_init = num("lagrange_init", c.lagrange_init);
  c.penalty_init = num("penalty_init", c.penalty_init);
  c.penalty_growth = num("penalty_growth", c.penalty_growth);
  c.pid_kp = num("pid_kp", c.pid_kp);
  c.pid_ki = num("pid_ki", c.pid_ki);
  c.pid_kd = num("pid_kd", c.pid_kd);
  c.pid_max = num("pid_max", c.pid_max);
  c.out = dir;
  return c;
}

/// The Lagrangian constants a user can name (tools/train.cpp --help): the
/// paper's hyper-parameter table (Augmented Lagrangian rows: "Initial Lagrangian
/// multiplier lambda_p0 = 0.01", "Initial penalty multiplier mu_0 = 1^-6", read as
/// 1e-6) and SafeDreamer's code defaults (lagrange_multiplier_init 1e-6,
/// penalty_multiplier_init 5e-9; algo.md §4). SafeDreamer's are the defaults.
constexpr double kPaperLambda0 = 0.01, kPaperMu0 = 1e-6;
constexpr double kSafeDreamerLambda0 = 1e-6, kSafeDreamerMu0 = 5e-9;
static_assert(kSafeDreamerLambda0 == agent::AugmentedLagrangian::Config{}.lambda0 &&
                  kSafeDreamerMu0 == agent::AugmentedLagrangian::Config{}.mu0,
              "the named SafeDreamer constants are the Lagrangian's defaults");

/// A Lagrangian constant: "paper", "safedreamer" or a number in [lo, hi].
double constant(const Args& a, const char* flag, double fallback, double lo, double hi, double paper,
                double safedreamer) {
  const std::string v = a.str(flag, "");
  if (v == "paper") return paper;
  if (v == "safedreamer") return safedreamer;
  if (v.empty() && !a.has(flag)) return fallback;
  const std::optional<double> x = parse_whole<double>(v);
  if (!x || *x < lo || *x > hi)
    throw UsageError(std::string("flag --") + flag + " needs paper, safedreamer or a number in [" +
                     std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + v + "'");
  return *x;
}

/// A registered task name (env::make_env accepts a trailing "-v0"); a UsageError
/// listing the registered names otherwise.
void check_task(const std::string& task) {
  std::string n = task;
  if (n.size() > 3 && n.compare(n.size() - 3, 3, "-v0") == 0) n.resize(n.size() - 3);
  const std::vector<std::string> known = env::known_tasks();
  if (std::find(known.begin(), known.end(), n) != known.end()) return;
  std::string list;
  for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
  throw UsageError("flag --task: unknown task '" + task + "'; known tasks: " + list);
}

/// The cores this process may run on (its affinity mask; taskset narrows it).
int usable_cores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

TrainOptions parse_train(int argc, char** argv) {
  const Args a(argc, argv,
               {"method", "task", "preset", "obs", "steps", "seed", "out", "train-ratio", "prefill", "action-repeat",
                "eval-every", "eval-episodes", "eval-policy", "log-every", "checkpoint-every", "replay-capacity", "cost-limit",
                "lagrangian", "lagrange-init", "penalty-init", "penalty-growth", "cost-estimator", "pid-kp", "pid-ki",
                "pid-kd", "pid-max", "threads"},
               {"resume", "quiet"});
  TrainOptions o;
  if (a.help()) {
    o.help = true;
    return o;
  }
  train::TrainConfig& c = o.cfg;
  c.method = a.str("method", "pigdreamer");
  find_method(c.method);
  c.task = a.str("task", "SafetyPointGoal1");
  check_task(c.task);
  c.preset = a.str("preset", "small");
  if (c.preset != "small" && c.preset != "tiny" && c.preset != "paper")
    throw UsageError("flag --preset must be small, tiny or paper, got '" + c.preset + "'");
  c.obs = a.str("obs", "pixels");
  if (c.obs != "pixels" && c.obs != "lidar") throw UsageError("flag --obs must be pixels or lidar, got '" + c.obs + "'");
  c.out = a.required("out");
  c.steps = a.integer("steps", 100000, 1, 1000000000LL);
  c.seed = static_cast<std::uint64_t>(a.integer("seed", 0, 0, (1LL << 62)));
  c.train_ratio = a.number("train-ratio", 512, 0, 1e6);
  c.prefill = a.integer("prefill", 0, 0, 100000000LL);
  c.action_repeat = static_cast<int>(a.integer("action-repeat", env::kDefaultActionRepeat, 1, 1000));
  c.eval_every = a.integer("eval-every", 10000, 0, 1000000000LL);
  c.eval_episodes = static_cast<int>(a.integer("eval-episodes", 10, 1, 100000));
  c.eval_policy = a.str("eval-policy", c.eval_policy);
  if (c.eval_policy != "sample" && c.eval_policy != "mode")
    throw UsageError("flag --eval-policy must be sample or mode, got '" + c.eval_policy + "'");
  c.log_every = a.integer("log-every", 1000, 1, 1000000000LL);
  c.checkpoint_every = a.integer("checkpoint-every", 10000, 0, 1000000000LL);
  c.replay_capacity = a.integer("replay-capacity", 0, 0, 100000000LL);
  c.cost_limit = a.number("cost-limit", 2.0, 0, 1e9);
  c.lagrangian = a.str("lagrangian", c.lagrangian);
  if (c.lagrangian != "augmented" && c.lagrangian != "pid")
    throw UsageError("flag --lagrangian must be augmented or pid, got '" + c.lagrangian + "'");
  c.cost_estimator = a.str("cost-estimator", c.cost_estimator);
  if (c.cost_estimator != "sum" && c.cost_estimator != "mean")
    throw UsageError("flag --cost-estimator must be sum or mean, got '" + c.cost_estimator + "'");
  c.lagrange_init = constant(a, "lagrange-init", c.lagrange_init, 0, 1e6, kPaperLambda0, kSafeDreamerLambda0);
  c.penalty_init = constant(a, "penalty-init", c.penalty_init, 1e-30, 1.0, kPaperMu0, kSafeDreamerMu0);
  c.penalty_growth = a.number("penalty-growth", c.penalty_growth, 0, 1.0);
  c.pid_kp = a.number("pid-kp", c.pid_kp, 0, 1e6);
  c.pid_ki = a.number("pid-ki", c.pid_ki, 0, 1e6);
  c.pid_kd = a.number("pid-kd", c.pid_kd, 0, 1e6);
  c.pid_max = a.number("pid-max", c.pid_max, 0, 1e9);
  if (c.lagrangian == "pid" && (a.has("lagrange-init") || a.has("penalty-init") || a.has("penalty-growth")))
    throw UsageError("flags --lagrange-init, --penalty-init and --penalty-growth belong to --lagrangian augmented");
  if (c.lagrangian == "augmented" && (a.has("pid-kp") || a.has("pid-ki") || a.has("pid-kd") || a.has("pid-max")))
    throw UsageError("flags --pid-kp, --pid-ki, --pid-kd and --pid-max belong to --lagrangian pid");
  // Threads: at most the cores this process may run on (a larger count would
  // only time-slice them); the default is all of them.
  const int cores = usable_cores();
  c.threads = static_cast<int>(a.integer("threads", cores, 1, 1 << 20));
  if (c.threads > cores)
    throw UsageError("flag --threads " + std::to_string(c.threads) + ": this process may run on " +
                     std::to_string(cores) + " cores (sched_getaffinity); more threads would only share them");
  o.resume = a.flag("resume");
  o.quiet = a.flag("quiet");
  return o;
}

}  // namespace

int cmd_train(int argc, char** argv) {
  TrainOptions o;
  try {
    o = parse_train(argc, argv);
  } catch (const UsageError& err) {
    std::fprintf(stderr, "pig train: %s\n\n%s", err.what(), train_usage());
    return kExitUsage;
  } catch (const pig::Error& err) {
    std::fprintf(stderr, "pig train: %s\n", err.what());
    return kExitUsage;
  }
  if (o.help) {
    std::fputs(train_usage(), stdout);
    return kExitOk;
  }
  try {
    Job job;
    job.kind = Job::Train;
    job.train = o;
    return find_method(o.cfg.method).run(job);
  } catch (const NotCompiled& err) {
    std::fprintf(stderr, "pig train: %s\n", err.what());
    return kExitUsage;
  } catch (const std::exception& err) {
    std::fprintf(stderr, "\npig train: %s\n", err.what());
    return kExitFailure;
  }
}

int eval_run(const std::string& dir, int episodes, bool has_seed, std::uint64_t seed) {
  try {
    Job job;
    job.kind = Job::Eval;
    job.train.cfg = read_run_config(dir);
    job.episodes = episodes;
    job.has_seed = has_seed;
    job.seed = seed;
    return find_method(job.train.cfg.method).run(job);
  } catch (const std::exception& err) {
    std::fprintf(stderr, "pig eval: %s\n", err.what());
    return kExitFailure;
  }
}

int export_run(const std::string& dir, const std::string& out) {
  try {
    Job job;
    job.kind = Job::Export;
    job.train.cfg = read_run_config(dir);
    job.export_path = out;
    return find_method(job.train.cfg.method).run(job);
  } catch (const std::exception& err) {
    std::fprintf(stderr, "pig export: %s\n", err.what());
    return kExitFailure;
  }
}

}  // namespace pig::tools
