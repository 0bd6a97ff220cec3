// SPDX-License-Identifier: MIT
// pig plot: return and cost curves of one or more runs, drawn by tools/plot.py
// (matplotlib) with the system Python, found and run by tools/python_script.hpp.

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"
#include "number.hpp"
#include "python_script.hpp"

namespace fs = std::filesystem;

namespace pig::tools {

const char* plot_usage() {
  return "usage: pig plot DIR... --out X.png [flags]\n"
         "\n"
         "Plots evaluation return and cost against env steps for pig train run directories\n"
         "(DIR/metrics.jsonl); runs with the same --label are averaged with a min-max band.\n"
         "\n"
         "  --out X.png        output image (required)\n"
         "  --cost-limit D     draw the cost limit as a dashed line\n"
         "  --kind K           eval (default) or episode (training episodes; use --x step)\n"
         "  --x KEY            x-axis key (default env_steps)\n"
         "  --label L          label per run (repeat once per DIR)\n"
         "  --title T          figure title\n"
         "  --multiplier       a third panel: the Lagrange multiplier (lambda, or the PID penalty)\n"
         "                     of the train lines against env steps\n"
         "  --constraint       a further panel from the train lines: j_c, the estimate the cost\n"
         "                     limit bounds, beside last_episode_j_c (the same estimator on the\n"
         "                     last training episode's real costs) and last_episode_cost (that\n"
         "                     episode's summed cost), against env steps (docs/constraint.md)\n"
         "  --until N          drop every point past N on the x axis (compare runs at one budget)\n"
         "  --table T.md       also write the plotted numbers as a Markdown table: per label the\n"
         "                     mean over its runs and their standard deviation across runs, at\n"
         "                     each x that all its runs reached (with --multiplier, lambda too)\n";
}

int cmd_plot(int argc, char** argv) {
  std::vector<std::string> runs, pass;
  bool have_out = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::fputs(plot_usage(), stdout);
      return kExitOk;
    }
    if (a.compare(0, 2, "--") != 0) {
      runs.push_back(a);
      continue;
    }
    std::string name = a.substr(2), value;
    const std::size_t eq = name.find('=');
    const bool inline_value = eq != std::string::npos;
    if (inline_value) {
      value = name.substr(eq + 1);
      name.resize(eq);
    }
    if (name == "multiplier" || name == "constraint") {  // the flags without a value
      if (inline_value) {
        std::fprintf(stderr, "pig plot: flag --%s takes no value\n\n%s", name.c_str(), plot_usage());
        return kExitUsage;
      }
      pass.push_back(a);
      continue;
    }
    if (name != "out" && name != "cost-limit" && name != "kind" && name != "x" && name != "label" && name != "title" &&
        name != "until" && name != "table") {
      std::fprintf(stderr, "pig plot: unknown flag --%s\n\n%s", name.c_str(), plot_usage());
      return kExitUsage;
    }
    if (!inline_value) {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "pig plot: flag --%s needs a value\n\n%s", name.c_str(), plot_usage());
        return kExitUsage;
      }
      value = argv[++i];
    }
    if (name == "cost-limit" || name == "until") {
      const std::optional<double> v = parse_whole<double>(value);
      if (!v) {
        std::fprintf(stderr, "pig plot: flag --%s needs a number, got '%s'\n", name.c_str(), value.c_str());
        return kExitUsage;
      }
      // A budget of zero or less would leave nothing to plot.
      if (name == "until" && !(*v > 0)) {
        std::fprintf(stderr, "pig plot: flag --until needs a positive number of env steps, got '%s'\n",
                     value.c_str());
        return kExitUsage;
      }
    }
    have_out = have_out || name == "out";
    pass.push_back("--" + name);
    pass.push_back(value);
  }
  if (runs.empty() || !have_out) {
    std::fprintf(stderr, "pig plot: %s\n\n%s", runs.empty() ? "no run directory given" : "missing required flag --out",
                 plot_usage());
    return kExitUsage;
  }
  for (const std::string& r : runs) {
    std::error_code ec;
    if (!fs::is_regular_file(fs::path(r) / "metrics.jsonl", ec)) {
      std::fprintf(stderr, "pig plot: %s has no metrics.jsonl (is it a pig train run directory?)\n", r.c_str());
      return kExitFailure;
    }
  }
  std::vector<std::string> args = runs;
  args.insert(args.end(), pass.begin(), pass.end());
  const int rc = run_python_script("pig plot", "plot.py", "python3-matplotlib", args);
  if (rc == 0) return kExitOk;
  if (rc > 0) std::fprintf(stderr, "pig plot: plot.py failed with exit code %d\n", rc);
  return kExitFailure;
}

}  // namespace pig::tools
