// SPDX-License-Identifier: MIT
// pig train: SafeDreamer on one task (pig::train::Trainer, algo.md §10), and the
// model dispatch `pig eval` shares.
//
//   DIR/config.json      the run's identity, written first; a reused DIR must match
//   DIR/metrics.jsonl    "train", "episode" and "eval" lines (tools/plot.py reads them)
//   DIR/checkpoint.bin   agent + trainer state, every --checkpoint-every steps, at the end and on SIGINT/SIGTERM
//   DIR/replay.bin       the replay ring, saved with every checkpoint
//
// Compiled models (each preset x observation kind is one template instantiation,
// minutes of compile time on 2 cores, so only these four are built):
// pixels and lidar on the small and tiny presets, sized for the SafetyPointGoal1
// record layout.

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
#include <string>
#include <utility>

#include "args.hpp"
#include "commands.hpp"
#include "pig/agent/safe_dreamer.hpp"
#include "pig/model/config.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/train/trainer.hpp"

namespace pig::tools {

const char* train_usage() {
  return "usage: pig train --out DIR [flags]\n"
         "\n"
         "Trains a safe model-based agent on one task and writes DIR/config.json,\n"
         "DIR/metrics.jsonl, DIR/checkpoint.bin and DIR/replay.bin.\n"
         "\n"
         "  --method M          safedreamer (default; pigdreamer and the privileged baselines are not implemented yet)\n"
         "  --task NAME         task (default SafetyPointGoal1; the SafetyPointGoal1 record layout)\n"
         "  --preset P          small (CPU default) | tiny (tests)\n"
         "  --obs O             pixels (64x64 camera on small, 16x16 on tiny) | lidar (default pixels)\n"
         "  --steps N           env steps (default 100000; 4 env steps per policy step)\n"
         "  --seed S            seed of everything (default 0)\n"
         "  --out DIR           run directory (required; refused if it holds another run)\n"
         "  --resume            continue the run in DIR from its checkpoint\n"
         "  --train-ratio R     replayed steps per policy step (default 512; updates/step = R/(B*T))\n"
         "  --prefill N         random-policy records before training (default and minimum B*T)\n"
         "  --action-repeat K   env steps per policy step (default 4)\n"
         "  --eval-every N      env steps between evaluations (default 10000; 0: none)\n"
         "  --eval-episodes E   episodes per evaluation (default 10)\n"
         "  --log-every N       env steps between train metric lines (default 1000)\n"
         "  --checkpoint-every N env steps between checkpoints (default 10000; 0: only at the end)\n"
         "  --replay-capacity N records (default: the whole run, at most 1e6)\n"
         "  --cost-limit D      episode cost budget of the Lagrangian (default 2)\n"
         "  --quiet             no progress line\n";
}

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

double parse_double(const Args& a, const std::string& name, double fallback, double lo, double hi) {
  if (!a.has(name)) return fallback;
  const std::string s = a.str(name, "");
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || !(v >= lo && v <= hi))
    throw UsageError("flag --" + name + " needs a number in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                     "], got '" + s + "'");
  return v;
}

struct TrainOptions {
  train::TrainConfig cfg;
  bool resume = false, quiet = false, help = false;
};

TrainOptions parse_train(int argc, char** argv) {
  const Args a(argc, argv,
               {"method", "task", "preset", "obs", "steps", "seed", "out", "train-ratio", "prefill", "action-repeat",
                "eval-every", "eval-episodes", "log-every", "checkpoint-every", "replay-capacity", "cost-limit"},
               {"resume", "quiet"});
  TrainOptions o;
  if (a.help()) {
    o.help = true;
    return o;
  }
  train::TrainConfig& c = o.cfg;
  c.method = a.str("method", "safedreamer");
  if (c.method != "safedreamer")
    throw UsageError("method '" + c.method + "' is not implemented yet (only safedreamer trains so far)");
  c.task = a.str("task", "SafetyPointGoal1");
  c.preset = a.str("preset", "small");
  if (c.preset != "small" && c.preset != "tiny")
    throw UsageError(c.preset == "paper" ? std::string("preset 'paper' is not compiled into this binary (small, tiny)")
                                         : "flag --preset must be small or tiny, got '" + c.preset + "'");
  c.obs = a.str("obs", "pixels");
  if (c.obs != "pixels" && c.obs != "lidar") throw UsageError("flag --obs must be pixels or lidar, got '" + c.obs + "'");
  c.out = a.required("out");
  c.steps = a.integer("steps", 100000, 1, 1000000000LL);
  c.seed = static_cast<std::uint64_t>(a.integer("seed", 0, 0, (1LL << 62)));
  c.train_ratio = parse_double(a, "train-ratio", 512, 0, 1e6);
  c.prefill = a.integer("prefill", 0, 0, 100000000LL);
  c.action_repeat = static_cast<int>(a.integer("action-repeat", env::kDefaultActionRepeat, 1, 1000));
  c.eval_every = a.integer("eval-every", 10000, 0, 1000000000LL);
  c.eval_episodes = static_cast<int>(a.integer("eval-episodes", 10, 1, 100000));
  c.log_every = a.integer("log-every", 1000, 1, 1000000000LL);
  c.checkpoint_every = a.integer("checkpoint-every", 10000, 0, 1000000000LL);
  c.replay_capacity = a.integer("replay-capacity", 0, 0, 100000000LL);
  c.cost_limit = parse_double(a, "cost-limit", 2.0, 0, 1e9);
  o.resume = a.flag("resume");
  o.quiet = a.flag("quiet");
  return o;
}

std::string clock_text(double s) {
  if (!(s >= 0) || s > 1e8) return "--";
  const long long t = static_cast<long long>(s + 0.5);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%lldh%02lldm", t / 3600, (t / 60) % 60);
  else
    std::snprintf(buf, sizeof buf, "%lldm%02llds", t / 60, t % 60);
  return buf;
}

template <class Agent, class ObsKind>
int train_with(const TrainOptions& o) {
  using Tr = train::Trainer<Agent, ObsKind, train::kGoal1Privileged>;
  const train::TrainConfig& c = o.cfg;
  Tr tr(c);  // validates the task's layout against the model before DIR is touched
  train::prepare_run_dir(c, Agent::WM::BT, o.resume);
  if (o.resume) tr.resume();
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const std::int64_t start_steps = tr.env_steps();
  auto last_print = t0 - std::chrono::seconds(10);
  std::deque<std::pair<Clock::time_point, std::int64_t>> window{{t0, start_steps}};
  bool in_prefill = true;
  const bool live = !o.quiet;
  std::fprintf(stderr, "pig train: %s on %s, preset %s, obs %s, %lld env steps, seed %llu -> %s%s\n", c.method.c_str(),
               c.task.c_str(), c.preset.c_str(), c.obs.c_str(), static_cast<long long>(c.steps),
               static_cast<unsigned long long>(c.seed), c.out.c_str(),
               o.resume ? (" (resumed at " + std::to_string(start_steps) + ")").c_str() : "");
  tr.on_progress = [&](const train::Progress& p) {
    if (!live) return;
    const auto now = Clock::now();
    if (now - last_print < std::chrono::milliseconds(500) && p.env_steps < p.total_steps) return;
    last_print = now;
    // Rate over the last ~30 s of the current phase: the prefill runs thousands
    // of times faster than training, so the run's average would promise far too
    // early an end.
    if (p.prefilling != in_prefill) {
      in_prefill = p.prefilling;
      window.clear();
    }
    window.push_back({now, p.env_steps});
    while (window.size() > 2 && now - window.front().first > std::chrono::seconds(30)) window.pop_front();
    const double span = std::chrono::duration<double>(now - window.front().first).count();
    const double rate = span > 0 ? double(p.env_steps - window.front().second) / span : 0;  // 0 until two samples
    const double eta = rate > 0 ? double(p.total_steps - p.env_steps) / rate : -1;
    char ep[96] = "no episode yet";
    if (p.has_episode) std::snprintf(ep, sizeof ep, "last ep return %.2f cost %.0f", p.last_return, p.last_cost);
    std::fprintf(stderr, "\r  %lld/%lld env steps %5.1f%%  %.1f steps/s  ETA %s  %s%lld updates  %s  lambda %.3g   ",
                 static_cast<long long>(p.env_steps), static_cast<long long>(p.total_steps),
                 100.0 * double(p.env_steps) / double(p.total_steps), rate, clock_text(eta).c_str(),
                 p.prefilling ? "prefill  " : "", static_cast<long long>(p.updates), ep, p.lambda);
    std::fflush(stderr);
  };
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const train::RunEnd end = tr.run(&g_stop);
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  const double el = std::chrono::duration<double>(Clock::now() - t0).count();
  if (live) std::fputc('\n', stderr);
  const train::Progress p = tr.progress();
  std::printf("pig train: %s at %lld/%lld env steps after %s (%.1f env steps/s, %lld updates, %.2f updates/s)\n",
              end == train::RunEnd::Stopped ? "stopped by signal, checkpoint saved" : "finished",
              static_cast<long long>(p.env_steps), static_cast<long long>(p.total_steps), clock_text(el).c_str(),
              el > 0 ? double(p.env_steps - start_steps) / el : 0.0, static_cast<long long>(p.updates),
              el > 0 ? double(p.updates) / el : 0.0);
  if (p.has_episode) std::printf("  last episode: return %.3f, cost %.1f\n", p.last_return, p.last_cost);
  const train::EvalResult& ev = tr.last_eval();
  if (ev.episodes > 0)
    std::printf("  last eval (%d episodes): return %.3f +- %.3f, cost %.2f +- %.2f\n", ev.episodes, ev.return_mean,
                ev.return_std, ev.cost_mean, ev.cost_std);
  if (tr.non_finite() > 0) {
    std::printf("  warning: %llu metric values were NaN or Inf (written as null)\n",
                static_cast<unsigned long long>(tr.non_finite()));
    return kExitFailure;
  }
  if (end == train::RunEnd::Stopped) std::printf("  continue with the same flags and --resume\n");
  return kExitOk;
}

template <class Agent, class ObsKind>
int eval_with(const train::TrainConfig& c, int episodes, bool has_seed, std::uint64_t seed) {
  using Tr = train::Trainer<Agent, ObsKind, train::kGoal1Privileged>;
  train::TrainConfig e = c;
  e.replay_capacity = std::max<std::int64_t>(c.prefill, Agent::WM::B * Agent::WM::T);  // eval stores nothing
  const std::string dir = e.out;
  e.out.clear();  // writes nothing into the run
  Tr tr(e);
  tr.load_agent((std::filesystem::path(dir) / "checkpoint.bin").string());
  if (has_seed) tr.seed_eval(seed);
  const auto t0 = std::chrono::steady_clock::now();
  const train::EvalResult r = tr.evaluate(episodes);
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("pig eval: %s (%s, %s %s, %d episodes, %.1f s)\n", dir.c_str(), c.task.c_str(), c.preset.c_str(),
              c.obs.c_str(), r.episodes, el);
  std::printf("  return %.3f +- %.3f\n  cost   %.3f +- %.3f\n  (mean +- std over episodes; cost limit %g)\n",
              r.return_mean, r.return_std, r.cost_mean, r.cost_std, c.cost_limit);
  return kExitOk;
}

template <class T>
struct Tag {
  using type = T;
};

/// The four compiled models; `v` calls train_with or eval_with on one of them.
template <class Visit>
int dispatch(const std::string& preset, const std::string& obs, Visit&& v) {
  using model::Small;
  using model::Tiny;
  if (preset == "small" && obs == "pixels")
    return v(Tag<agent::SafeDreamer<Small, model::ImageCodec>>{}, Tag<train::PixelObs<Small::image>>{});
  if (preset == "tiny" && obs == "pixels")
    return v(Tag<agent::SafeDreamer<Tiny, model::ImageCodec>>{}, Tag<train::PixelObs<Tiny::image>>{});
  if (preset == "small" && obs == "lidar")
    return v(Tag<agent::SafeDreamer<Small, train::Goal1Lidar>>{}, Tag<train::VectorObs<train::kGoal1Sensors>>{});
  if (preset == "tiny" && obs == "lidar")
    return v(Tag<agent::SafeDreamer<Tiny, train::Goal1Lidar>>{}, Tag<train::VectorObs<train::kGoal1Sensors>>{});
  throw UsageError("preset '" + preset + "' with obs '" + obs + "' is not compiled into this binary");
}

}  // namespace

int cmd_train(int argc, char** argv) {
  TrainOptions o;
  try {
    o = parse_train(argc, argv);
    if (!o.help) env::make_env(o.cfg.task, 0);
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
    return dispatch(o.cfg.preset, o.cfg.obs, [&](auto agent_tag, auto obs_tag) {
      return train_with<typename decltype(agent_tag)::type, typename decltype(obs_tag)::type>(o);
    });
  } catch (const std::exception& err) {
    std::fprintf(stderr, "\npig train: %s\n", err.what());
    return kExitFailure;
  }
}

int eval_run(const std::string& dir, int episodes, bool has_seed, std::uint64_t seed) {
  const std::string path = (std::filesystem::path(dir) / "config.json").string();
  if (!std::filesystem::exists(path)) {
    std::fprintf(stderr, "pig eval: %s has no config.json; is it a pig train run directory?\n", dir.c_str());
    return kExitFailure;
  }
  try {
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
    c.steps = std::stoll(get("steps"));
    c.seed = std::stoull(get("seed"));
    c.prefill = std::stoll(get("prefill"));
    c.train_ratio = std::stod(get("train_ratio"));
    c.action_repeat = std::stoi(get("action_repeat"));
    c.cost_limit = std::stod(get("cost_limit"));
    c.out = dir;
    if (c.method != "safedreamer") pig::detail::raise(path, ": method '", c.method, "' is not implemented yet");
    return dispatch(c.preset, c.obs, [&](auto agent_tag, auto obs_tag) {
      return eval_with<typename decltype(agent_tag)::type, typename decltype(obs_tag)::type>(c, episodes, has_seed, seed);
    });
  } catch (const std::exception& err) {
    std::fprintf(stderr, "pig eval: %s\n", err.what());
    return kExitFailure;
  }
}

}  // namespace pig::tools
