// SPDX-License-Identifier: MIT
// pig eval: loads a training run's checkpoint (model and settings from
// DIR/config.json) and reports the mean and standard deviation of episode return
// and cost over fresh episodes, and each episode's, acting as the run's
// evaluations do (its --eval-policy, in config.json; algo.md §10). Writes nothing
// into the run directory.

#include <cstdint>
#include <cstdio>
#include <string>

#include "args.hpp"
#include "commands.hpp"

namespace pig::tools {

const char* eval_usage() {
  return "usage: pig eval --run DIR [flags]\n"
         "\n"
         "Evaluates the checkpoint of a pig train run on fresh episodes, acting as the run's\n"
         "evaluations do (its --eval-policy: sample or mode), and prints each episode's\n"
         "undiscounted return and cost and their mean and standard deviation.\n"
         "\n"
         "  --run DIR        run directory written by pig train (required)\n"
         "  --episodes N     episodes (default 10)\n"
         "  --seed S         seed of the episodes and the policy's sampling (default: the run's\n"
         "                   evaluation stream as saved in the checkpoint)\n";
}

int cmd_eval(int argc, char** argv) {
  std::string dir;
  int episodes = 10;
  bool has_seed = false;
  std::uint64_t seed = 0;
  try {
    const Args a(argc, argv, {"run", "episodes", "seed"}, {});
    if (a.help()) {
      std::fputs(eval_usage(), stdout);
      return kExitOk;
    }
    dir = a.required("run");
    episodes = static_cast<int>(a.integer("episodes", 10, 1, 100000));
    has_seed = a.has("seed");
    seed = static_cast<std::uint64_t>(a.integer("seed", 0, 0, (1LL << 62)));
  } catch (const UsageError& err) {
    std::fprintf(stderr, "pig eval: %s\n\n%s", err.what(), eval_usage());
    return kExitUsage;
  }
  return eval_run(dir, episodes, has_seed, seed);
}

}  // namespace pig::tools
