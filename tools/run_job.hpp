// SPDX-License-Identifier: MIT
#pragma once
// What `pig train`, `pig eval` and `pig export` do with one compiled agent type:
// train_with / eval_with / export_with, and run_job, which the per-method
// translation units (tools/method_*.cpp) instantiate for the models they compile.
// One TU per method keeps each under a few minutes of compile time and lets
// the two CI cores build them in parallel.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <initializer_list>
#include <string>
#include <utility>

#include <unistd.h>

#include "commands.hpp"
#include "methods.hpp"
#include "segments.hpp"
#include "pig/deploy/controller.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/model/config.hpp"
#include "pig/train/trainer.hpp"

namespace pig::tools {

/// Set by SIGINT/SIGTERM during training (tools/train.cpp installs the handler).
extern std::atomic<bool> g_stop;
extern "C" void pig_on_signal(int);

struct TrainOptions {
  train::TrainConfig cfg;
  bool resume = false, quiet = false, help = false;
};

/// One request for a compiled model: train a run, evaluate it, or export its controller.
struct Job {
  enum Kind { Train, Eval, Export } kind = Train;
  TrainOptions train;       ///< Train: options; Eval/Export: train.cfg is the run's config.json
  int episodes = 10;        ///< Eval
  bool has_seed = false;    ///< Eval
  std::uint64_t seed = 0;   ///< Eval
  std::string export_path;  ///< Export
};

/// Thrown when a method has no model compiled for the preset and observation kind.
struct NotCompiled : std::runtime_error {
  using std::runtime_error::runtime_error;
};

inline std::string clock_text(double s) {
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
  using Tr = train::Trainer<Agent, ObsKind, train::kRecordPrivileged>;
  const train::TrainConfig& c = o.cfg;
  Tr tr(c);  // validates the task's layout against the model before DIR is touched
  train::prepare_run_dir(c, Agent::WM::BT, o.resume);
  if (o.resume) tr.resume();
  append_segment(c.out, tr.env_steps(), tr.updates(), o.resume, c.threads);
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const std::int64_t start_steps = tr.env_steps();
  const std::int64_t start_updates = tr.updates();  // the rates below are this process's, also after --resume
  // On a terminal the line is redrawn in place twice a second; into a file or a
  // pipe (nohup, CI logs) carriage returns would pile a whole run onto one line,
  // so there each update is a line of its own, every 30 s.
  const bool terminal = isatty(fileno(stderr)) == 1;
  const auto print_every = terminal ? std::chrono::milliseconds(500) : std::chrono::milliseconds(30000);
  auto last_print = t0 - print_every;
  std::deque<std::pair<Clock::time_point, std::int64_t>> window{{t0, start_steps}};
  bool in_prefill = true;
  const bool live = !o.quiet;
  std::fprintf(stderr, "pig train: %s on %s, preset %s, obs %s, %lld env steps, seed %llu, %d thread%s -> %s%s\n",
               c.method.c_str(), c.task.c_str(), c.preset.c_str(), c.obs.c_str(), static_cast<long long>(c.steps),
               static_cast<unsigned long long>(c.seed), c.threads, c.threads == 1 ? "" : "s", c.out.c_str(),
               o.resume ? (" (resumed at " + std::to_string(start_steps) + ")").c_str() : "");
  // The record layout (trainer.hpp): the task's vectors, zero-padded to the record's.
  if (ObsKind::vec_size > 0)
    std::fprintf(stderr, "  record: %d of %d sensor values, %d of %d privileged values (zero-padded)\n",
                 tr.task_sensors(), ObsKind::vec_size, tr.task_privileged(), train::kRecordPrivileged);
  else
    std::fprintf(stderr, "  record: image, %d of %d privileged values (zero-padded)\n", tr.task_privileged(),
                 train::kRecordPrivileged);
  tr.on_progress = [&](const train::Progress& p) {
    if (!live) return;
    const auto now = Clock::now();
    if (now - last_print < print_every && p.env_steps < p.total_steps) return;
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
    char rate_text[32] = "--";  // one sample (the first line of a phase) has no rate yet
    if (rate > 0) std::snprintf(rate_text, sizeof rate_text, "%.1f", rate);
    char ep[96] = "no episode yet";
    if (p.has_episode) std::snprintf(ep, sizeof ep, "last ep return %.2f cost %.0f", p.last_return, p.last_cost);
    std::fprintf(stderr,
                 "%s  %lld/%lld env steps %5.1f%%  %s steps/s  ETA %s  %s%lld updates  %s  lambda %.3g  threads %d%s",
                 terminal ? "\r" : "", static_cast<long long>(p.env_steps), static_cast<long long>(p.total_steps),
                 100.0 * double(p.env_steps) / double(p.total_steps), rate_text, clock_text(eta).c_str(),
                 p.prefilling ? "prefill  " : "", static_cast<long long>(p.updates), ep, p.lambda, c.threads,
                 terminal ? "   " : "\n");
    std::fflush(stderr);
  };
  std::signal(SIGINT, pig_on_signal);
  std::signal(SIGTERM, pig_on_signal);
  const train::RunEnd end = tr.run(&g_stop);
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  const double el = std::chrono::duration<double>(Clock::now() - t0).count();
  if (live && terminal) std::fputc('\n', stderr);
  const train::Progress p = tr.progress();
  std::printf("pig train: %s at %lld/%lld env steps after %s (%.1f env steps/s, %lld updates, %.2f updates/s)\n",
              end == train::RunEnd::Stopped ? "stopped by signal, checkpoint saved" : "finished",
              static_cast<long long>(p.env_steps), static_cast<long long>(p.total_steps), clock_text(el).c_str(),
              el > 0 ? double(p.env_steps - start_steps) / el : 0.0, static_cast<long long>(p.updates),
              el > 0 ? double(p.updates - start_updates) / el : 0.0);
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
  using Tr = train::Trainer<Agent, ObsKind, train::kRecordPrivileged>;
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
  std::printf("pig eval: %s (%s, %s %s, %d episodes, policy %s, %.1f s)\n", dir.c_str(), c.task.c_str(),
              c.preset.c_str(), c.obs.c_str(), r.episodes, c.eval_policy.c_str(), el);
  std::printf("  return %.3f +- %.3f\n  cost   %.3f +- %.3f\n  (mean +- std over episodes; cost limit %g)\n",
              r.return_mean, r.return_std, r.cost_mean, r.cost_std, c.cost_limit);
  // Each episode's undiscounted sums, the values the paper averages (E episodes of 1000 env steps).
  for (int i = 0; i < r.episodes; ++i)
    std::printf("  episode %d: return %.3f, cost %.1f\n", i + 1, r.returns[static_cast<std::size_t>(i)],
                r.costs[static_cast<std::size_t>(i)]);
  return kExitOk;
}

/// Writes the deployed parts (encoder, naive RSSM, actor) of the run's
/// checkpoint into a controller file (deploy/controller.hpp).
template <class Agent, class ObsKind, class Cfg, template <class, int> class CodecT>
int export_with(const train::TrainConfig& c, const std::string& out) {
  using Tr = train::Trainer<Agent, ObsKind, train::kRecordPrivileged>;
  using Ctl = deploy::Controller<Cfg, CodecT>;
  static_assert(std::is_same_v<typename Ctl::Actor, typename Agent::Actor>, "the controller's actor is the agent's");
  train::TrainConfig e = c;
  e.replay_capacity = std::max<std::int64_t>(c.prefill, Agent::WM::B * Agent::WM::T);
  const std::string dir = e.out;
  e.out.clear();
  Tr tr(e);
  tr.load_agent((std::filesystem::path(dir) / "checkpoint.bin").string());
  auto& wm = tr.agent().world_model().set;
  Ctl::save(out, wm.codec.enc, wm.rssm, tr.agent().deployed_actor().set);
  Ctl check(out);  // read back: the file loads and its first action is finite
  const std::size_t bytes = static_cast<std::size_t>(std::filesystem::file_size(out));
  std::printf("pig export: %s (%s, %s %s) -> %s (%zu bytes: encoder, naive RSSM, actor)\n", dir.c_str(),
              c.method.c_str(), c.preset.c_str(), c.obs.c_str(), out.c_str(), bytes);
  return kExitOk;
}

template <class Agent, class ObsKind, class Cfg, template <class, int> class CodecT>
int run_job(const Job& job) {
  switch (job.kind) {
    case Job::Train:
      return train_with<Agent, ObsKind>(job.train);
    case Job::Eval:
      return eval_with<Agent, ObsKind>(job.train.cfg, job.episodes, job.has_seed, job.seed);
    case Job::Export:
      return export_with<Agent, ObsKind, Cfg, CodecT>(job.train.cfg, job.export_path);
  }
  return kExitFailure;
}

/// What a unit carries for its method: the non-empty `entries` ("small pixels", ...)
/// joined by ", ", or "nothing".
inline std::string carried_list(std::initializer_list<const char*> entries) {
  std::string list;
  for (const char* e : entries)
    if (e && *e) list += (list.empty() ? "" : ", ") + std::string(e);
  return list.empty() ? "nothing" : list;
}

/// The NotCompiled error of a method: names what this binary carries for it
/// (`list`, from carried_list) and, when the opt-in Paper preset is missing, the
/// CMake list that adds it.
inline NotCompiled not_compiled(const std::string& method, const std::string& preset, const std::string& obs,
                                const std::string& list) {
  std::string msg = "method '" + method + "' with preset '" + preset + "' and obs '" + obs +
                    "' is not compiled into this binary (compiled: " + list + ")";
  if (preset == "paper" && obs != "pixels")
    msg += "; the Paper preset is built for pixels only";
  else if (preset == "paper" && list.find("paper") == std::string::npos)
    msg += "; the Paper preset is opt-in: configure with -DPIG_CLI_PAPER_METHODS=" + method + " and rebuild";
  return NotCompiled(msg);
}

/// What run_privileged_pixels<AgentT, WithSmall, WithTiny, WithPaper> carries.
template <bool WithSmall, bool WithTiny, bool WithPaper>
std::string privileged_pixels_carried() {
  return carried_list(
      {WithSmall ? "small pixels" : "", WithTiny ? "tiny pixels" : "", WithPaper ? "paper pixels" : ""});
}

/// The runner of a privileged method on pixels: its agent template takes
/// (Cfg, CodecT, PrivN) (PigDreamer, Scaffolder, ...); the Small preset is
/// compiled when `WithSmall` (PIG_CLI_WITH_SMALL_<NAME>), the Tiny one when
/// `WithTiny` (PIG_CLI_WITH_TINY_<NAME>), the Paper one when `WithPaper`
/// (PIG_CLI_WITH_PAPER_<NAME>).
template <template <class, template <class, int> class, int> class AgentT, bool WithSmall, bool WithTiny,
          bool WithPaper>
int run_privileged_pixels(const Job& job, const char* method) {
  [[maybe_unused]] constexpr int P = train::kRecordPrivileged;
  using model::ImageCodec;
  const std::string& preset = job.train.cfg.preset;
  const std::string& obs = job.train.cfg.obs;
  if constexpr (WithSmall) {
    if (preset == "small" && obs == "pixels")
      return run_job<AgentT<model::Small, ImageCodec, P>, train::PixelObs<model::Small::image>, model::Small,
                     ImageCodec>(job);
  }
  if constexpr (WithTiny) {
    if (preset == "tiny" && obs == "pixels")
      return run_job<AgentT<model::Tiny, ImageCodec, P>, train::PixelObs<model::Tiny::image>, model::Tiny,
                     ImageCodec>(job);
  }
  if constexpr (WithPaper) {
    if (preset == "paper" && obs == "pixels")
      return run_job<AgentT<model::Paper, ImageCodec, P>, train::PixelObs<model::Paper::image>, model::Paper,
                     ImageCodec>(job);
  }
  throw not_compiled(method, preset, obs, privileged_pixels_carried<WithSmall, WithTiny, WithPaper>());
}

}  // namespace pig::tools
