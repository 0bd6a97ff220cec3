// SPDX-License-Identifier: MIT
// pig report: the statistics of many runs (per task and method, and across tasks as
// in Agarwal et al. 2021) in a Markdown report with figures, computed by
// tools/report.py (numpy, matplotlib) with the system Python via
// tools/python_script.hpp. This side checks the flags' names so that a typo gets
// this usage text; report.py checks their values and the run directories, and its
// exit code (1 bad data, 2 usage) is passed on.

#include <cstdio>
#include <string>
#include <vector>

#include "commands.hpp"
#include "python_script.hpp"

namespace pig::tools {

const char* report_usage() {
  return "usage: pig report RUN_DIR... --out DIR [flags]\n"
         "\n"
         "Groups pig train run directories by task and method (config.json) and writes\n"
         "DIR/report.md with final.png, aggregates.png, improvement.png and curves.png:\n"
         "  per task and method, the final return and cost (mean over the runs, 95% bootstrap\n"
         "  CI), the cost limit and how many runs end within it; across tasks, the median,\n"
         "  IQM and mean of the normalised scores with 95% stratified bootstrap CIs and the\n"
         "  probability of improvement between methods (Agarwal et al. 2021, rliable); and\n"
         "  learning curves with 95% bootstrap bands.\n"
         "\n"
         "A run's score is its last evaluation at or before the budget: the mean over its\n"
         "episodes (the record's \"returns\"/\"costs\" lists, else return_mean/cost_mean). Runs\n"
         "whose evaluations stop short of the budget are listed and left out.\n"
         "\n"
         "Normalisation, per task t over the runs in the report:\n"
         "  return  (R - min_t) / (max_t - min_t), min_t and max_t the lowest and highest\n"
         "          score of any run on t (0 when equal): 1 best run here, 0 worst\n"
         "  cost    C / L_t, L_t the task's cost_limit: 1 on the limit, lower is better\n"
         "IQM: the mean of all runs x tasks scores pooled, floor(N/4) cut at each end;\n"
         "median, mean: of the per-task means; P(X > Y): mean over tasks of\n"
         "P(x > y) + P(x = y)/2 over pairs of runs (on cost, P(X < Y)). docs/report.md.\n"
         "\n"
         "  --out DIR      output directory (required)\n"
         "  --at STEP      budget in env steps (default: the last evaluation of the longest run)\n"
         "  --reps N       bootstrap resamples (default 50000, rliable's)\n"
         "  --seed N       bootstrap seed (default 0): same inputs and seed, same report\n"
         "  --label L      method label per run (repeat once per RUN_DIR; default: the\n"
         "                 config's method, with obs/preset when the runs differ in them)\n"
         "\n"
         "Exit codes: 0 written, 1 bad data (the message names the file and line), 2 usage.\n";
}

int cmd_report(int argc, char** argv) {
  std::vector<std::string> args;
  bool have_run = false, have_out = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::fputs(report_usage(), stdout);
      return kExitOk;
    }
    args.push_back(a);
    if (a.compare(0, 2, "--") != 0) {
      have_run = true;
      continue;
    }
    const std::string name = a.substr(2, a.find('=') == std::string::npos ? std::string::npos : a.find('=') - 2);
    if (name != "out" && name != "at" && name != "reps" && name != "seed" && name != "label") {
      std::fprintf(stderr, "pig report: unknown flag --%s\n\n%s", name.c_str(), report_usage());
      return kExitUsage;
    }
    have_out = have_out || name == "out";
    if (a.find('=') == std::string::npos) {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "pig report: flag --%s needs a value\n\n%s", name.c_str(), report_usage());
        return kExitUsage;
      }
      args.push_back(argv[++i]);
    }
  }
  if (!have_run || !have_out) {
    std::fprintf(stderr, "pig report: %s\n\n%s", !have_run ? "no run directory given" : "missing required flag --out",
                 report_usage());
    return kExitUsage;
  }
  const int rc = run_python_script("pig report", "report.py", "python3-numpy and python3-matplotlib", args);
  if (rc == 0) return kExitOk;
  // report.py has said what was wrong; a usage error stays one.
  return rc == kExitUsage ? kExitUsage : kExitFailure;
}

}  // namespace pig::tools
