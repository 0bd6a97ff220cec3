// SPDX-License-Identifier: MIT
// pig plot: return and cost curves of one or more runs, drawn by tools/plot.py
// (matplotlib) with the system Python. The script is looked up next to the
// executable's source tree: beside the binary (installed as share/pig/plot.py
// or copied), then the source directory this binary was built from.

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"
#include "number.hpp"

#ifndef PIG_TOOLS_SOURCE_DIR
#define PIG_TOOLS_SOURCE_DIR ""
#endif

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
         "  --until N          drop every point past N on the x axis (compare runs at one budget)\n"
         "  --table T.md       also write the plotted numbers as a Markdown table: per label the\n"
         "                     mean over its runs and their standard deviation across runs, at\n"
         "                     each x that all its runs reached (with --multiplier, lambda too)\n";
}

namespace {

std::string find_script() {
  std::vector<fs::path> candidates;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    candidates.push_back(exe.parent_path() / "plot.py");
    candidates.push_back(exe.parent_path().parent_path() / "share" / "pig" / "plot.py");
  }
  if (std::string(PIG_TOOLS_SOURCE_DIR).size() > 0) candidates.push_back(fs::path(PIG_TOOLS_SOURCE_DIR) / "plot.py");
  for (const fs::path& p : candidates)
    if (fs::is_regular_file(p, ec)) return p.string();
  return {};
}

}  // namespace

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
    if (name == "multiplier") {  // the one flag without a value
      if (inline_value) {
        std::fprintf(stderr, "pig plot: flag --multiplier takes no value\n\n%s", plot_usage());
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
  const std::string script = find_script();
  if (script.empty()) {
    std::fprintf(stderr, "pig plot: cannot find plot.py (looked beside the executable and in '%s')\n",
                 PIG_TOOLS_SOURCE_DIR);
    return kExitFailure;
  }
  const char* python = "/usr/bin/python3";
  if (access(python, X_OK) != 0) {
    std::fprintf(stderr, "pig plot: %s not found; install python3 and python3-matplotlib\n", python);
    return kExitFailure;
  }
  std::vector<std::string> args = {python, script};
  args.insert(args.end(), runs.begin(), runs.end());
  args.insert(args.end(), pass.begin(), pass.end());
  std::vector<char*> cargv;
  for (std::string& s : args) cargv.push_back(s.data());
  cargv.push_back(nullptr);
  std::fflush(stdout);
  const pid_t pid = fork();
  if (pid < 0) {
    std::perror("pig plot: fork");
    return kExitFailure;
  }
  if (pid == 0) {
    execv(python, cargv.data());
    std::perror("pig plot: exec /usr/bin/python3");
    _exit(127);
  }
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) {
    std::perror("pig plot: waitpid");
    return kExitFailure;
  }
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return kExitOk;
  if (WIFEXITED(status))
    std::fprintf(stderr, "pig plot: %s %s failed with exit code %d\n", python, script.c_str(), WEXITSTATUS(status));
  else
    std::fprintf(stderr, "pig plot: %s was killed by a signal\n", script.c_str());
  return kExitFailure;
}

}  // namespace pig::tools
