// SPDX-License-Identifier: MIT
// pig status: where one or more pig train runs stand, read from their run
// directories alone (config.json, metrics.jsonl, segments.jsonl, the checkpoint's
// presence), so a run that outlasts a session can be checked without loading a
// model or the replay, also while it trains. Writes nothing.

#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "number.hpp"
#include "pig/train/trainer.hpp"

namespace pig::tools {

const char* status_usage() {
  return "usage: pig status DIR...\n"
         "       pig status --kernels [--preset small|tiny|paper]\n"
         "\n"
         "For each pig train run directory: the method, task, preset, observation kind and\n"
         "seed; how far it got against its budget (the latest step its files record); its\n"
         "last train line's env steps and updates, Lagrange multiplier and model cost\n"
         "estimate beside the last training episode's real cost; its last evaluation;\n"
         "whether a checkpoint is there to resume from; and,\n"
         "from segments.jsonl, how many processes trained it and the SHA-256 prefix of each\n"
         "one's binary.\n"
         "\n"
         "With --kernels: the kernel dispatch table of a preset (default small) on this\n"
         "machine: for each conv stage and dense GEMM, at the training batch and at batch 1,\n"
         "the form chosen, whether it runs on this CPU (or what it falls back to), and why.\n";
}

namespace {

using Record = std::map<std::string, std::string>;

/// The value of `key` in a record, or "" when the record lacks it.
std::string get(const Record& r, const char* key) {
  const auto it = r.find(key);
  return it == r.end() ? std::string() : it->second;
}

/// A number of a record printed with %.*g, or "?" when absent, null or no number.
std::string num(const Record& r, const char* key, int digits = 4) {
  const std::optional<double> x = parse_whole<double>(get(r, key));
  if (!x) return "?";  // absent, null or not a number
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*g", digits, *x);
  return buf;
}

/// The lines of a JSON-lines file as flat records; a line that does not parse
/// (a torn last line of a run being written, say) is counted in *bad and skipped.
std::vector<Record> read_records(const std::filesystem::path& p, int* bad) {
  std::vector<Record> out;
  std::istringstream in(train::read_text_file(p.string()));
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    try {
      out.push_back(train::parse_flat_json(line));
    } catch (const std::exception&) {
      ++*bad;
    }
  }
  return out;
}

/// Raises the latest step seen, *at, to an integer field of a record; a field that
/// is missing or not an integer leaves it.
void raise_to(const Record& r, const char* key, long long* at) {
  if (const std::optional<long long> x = parse_whole<long long>(get(r, key))) *at = std::max(*at, *x);
}

int status_of(const std::string& dir) {
  namespace fs = std::filesystem;
  const fs::path d(dir);
  std::error_code ec;
  if (!fs::is_regular_file(d / "config.json", ec)) {
    std::fprintf(stderr, "pig status: %s has no config.json; is it a pig train run directory?\n", dir.c_str());
    return kExitFailure;
  }
  const Record cfg = train::parse_flat_json(train::read_text_file((d / "config.json").string()));
  std::printf("%s: %s on %s, preset %s, obs %s, seed %s\n", dir.c_str(), get(cfg, "method").c_str(),
              get(cfg, "task").c_str(), get(cfg, "preset").c_str(), get(cfg, "obs").c_str(),
              get(cfg, "seed").c_str());
  int bad = 0;
  const std::vector<Record> recs =
      fs::is_regular_file(d / "metrics.jsonl", ec) ? read_records(d / "metrics.jsonl", &bad) : std::vector<Record>{};
  const Record* train = nullptr;
  const Record* eval = nullptr;
  for (const Record& r : recs) {
    const std::string kind = get(r, "kind");
    if (kind == "train") train = &r;
    if (kind == "eval") eval = &r;
  }
  // The run's progress is at least the step of its latest line: train lines come
  // every --log-every steps, so a later episode or eval line, or a later process's
  // start (segments.jsonl), may be nearer the truth.
  long long at = 0;
  for (const Record& r : recs) raise_to(r, "step", &at);
  std::vector<Record> segs;
  const bool have_segs = fs::is_regular_file(d / "segments.jsonl", ec);
  if (have_segs) segs = read_records(d / "segments.jsonl", &bad);
  for (const Record& s : segs) raise_to(s, "from_step", &at);
  const std::optional<long long> steps = parse_whole<long long>(get(cfg, "steps"));
  if (!steps || *steps <= 0)
    pig::detail::raise((d / "config.json").string(), ": \"steps\" is missing or not a positive integer, not '",
                       get(cfg, "steps"), "'");
  const long long total = *steps;
  std::printf("  progress    %lld / %lld env steps (%.1f%%)%s\n", at, total, 100.0 * double(at) / double(total),
              at >= total ? ", finished" : ", as far as its files tell");
  if (train) {
    std::printf("  last train  at %s env steps, %s updates\n", get(*train, "step").c_str(),
                get(*train, "updates").c_str());
    // The augmented Lagrangian logs j_c (the model's cost estimate); the PID one does not.
    std::printf("  multiplier  lambda %s", num(*train, "lambda").c_str());
    if (!get(*train, "j_c").empty()) std::printf(", model cost estimate J_c %s", num(*train, "j_c").c_str());
    std::printf(" (cost limit %s)\n", get(cfg, "cost_limit").c_str());
    // The real episode beside the estimate (trainer.hpp, docs/constraint.md).
    if (!get(*train, "last_episode_cost").empty())
      std::printf("  last episode cost %s (summed), J_c from its real costs %s (%s estimator)\n",
                  num(*train, "last_episode_cost").c_str(), num(*train, "last_episode_j_c").c_str(),
                  get(cfg, "cost_estimator").c_str());
  } else {
    std::printf("  last train  none yet\n");
  }
  if (eval)
    std::printf("  last eval   at %s env steps: return %s +- %s, cost %s +- %s (episodes: %s)\n",
                get(*eval, "env_steps").c_str(), num(*eval, "return_mean").c_str(), num(*eval, "return_std").c_str(),
                num(*eval, "cost_mean").c_str(), num(*eval, "cost_std").c_str(), get(*eval, "episodes").c_str());
  else
    std::printf("  last eval   none yet\n");
  const bool ck = fs::is_regular_file(d / "checkpoint.bin", ec);
  std::printf("  checkpoint  %s\n", ck ? "checkpoint.bin present (pig train ... --resume continues the run)"
                                      : "none (the run has not saved one yet)");
  if (have_segs) {
    std::printf("  processes   %zu (segments.jsonl)", segs.size());
    for (const Record& s : segs) {
      const std::string sha = get(s, "binary_sha256");
      std::printf("%s from %s: %s", &s == &segs.front() ? ";" : ",", get(s, "from_step").c_str(),
                  sha.empty() || sha == "null" ? "unknown binary" : sha.substr(0, 12).c_str());
    }
    std::printf("\n");
  } else {
    std::printf("  processes   not recorded (no segments.jsonl: the builds that trained it predate the file)\n");
  }
  if (bad > 0) std::printf("  warning     %d line(s) could not be read and were skipped\n", bad);
  return kExitOk;
}

}  // namespace

int cmd_status(int argc, char** argv) {
  // The kernel dispatch table instead of run directories (tools/kernels_table.cpp).
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--kernels") return status_kernels(argc, argv);
  std::vector<std::string> dirs;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::fputs(status_usage(), stdout);
      return kExitOk;
    }
    if (a.compare(0, 2, "--") == 0) {
      std::fprintf(stderr, "pig status: unknown flag %s\n\n%s", a.c_str(), status_usage());
      return kExitUsage;
    }
    dirs.push_back(a);
  }
  if (dirs.empty()) {
    std::fprintf(stderr, "pig status: no run directory given\n\n%s", status_usage());
    return kExitUsage;
  }
  int rc = kExitOk;
  for (const std::string& d : dirs) {
    try {
      if (status_of(d) != kExitOk) rc = kExitFailure;
    } catch (const std::exception& err) {
      std::fprintf(stderr, "pig status: %s: %s\n", d.c_str(), err.what());
      rc = kExitFailure;
    }
  }
  return rc;
}

}  // namespace pig::tools
