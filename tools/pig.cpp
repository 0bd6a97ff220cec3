// SPDX-License-Identifier: MIT
// pig: the project's command-line tool. `pig <command> [flags]`; every command is
// a function declared in commands.hpp and listed in kCommands below, so adding
// train/eval/plot/export/status means one file tools/<name>.cpp and one table row.

#include <cstdio>
#include <cstring>

#include "commands.hpp"

namespace {

struct Command {
  const char* name;
  int (*run)(int argc, char** argv);
  const char* (*usage)();
  const char* summary;
};

const Command kCommands[] = {
    {"render", &pig::tools::cmd_render, &pig::tools::render_usage,
     "roll out a policy and write camera and top-down PNG frames"},
    {"train", &pig::tools::cmd_train, &pig::tools::train_usage, "train PIGDreamer or a baseline on a task into a run directory"},
    {"eval", &pig::tools::cmd_eval, &pig::tools::eval_usage, "evaluate a run's checkpoint over fresh episodes"},
    {"export", &pig::tools::cmd_export, &pig::tools::export_usage,
     "write a run's deployed controller (encoder, naive RSSM, actor) to a file"},
    {"plot", &pig::tools::cmd_plot, &pig::tools::plot_usage, "plot return and cost curves of runs (matplotlib)"},
    {"report", &pig::tools::cmd_report, &pig::tools::report_usage,
     "per-task and across-task statistics of runs with bootstrap CIs (Markdown, PNGs)"},
    {"status", &pig::tools::cmd_status, &pig::tools::status_usage,
     "where runs stand: progress, last evaluation, multiplier, checkpoint, binaries"},
};

void print_usage(std::FILE* to) {
  std::fprintf(to, "usage: pig <command> [flags]\n\ncommands:\n");
  for (const Command& c : kCommands) std::fprintf(to, "  %-10s %s\n", c.name, c.summary);
  std::fprintf(to, "\n'pig help <command>' or 'pig <command> --help' shows a command's flags.\n");
}

const Command* find(const char* name) {
  for (const Command& c : kCommands)
    if (std::strcmp(c.name, name) == 0) return &c;
  return nullptr;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    print_usage(stderr);
    return pig::tools::kExitUsage;
  }
  const char* name = argv[1];
  if (std::strcmp(name, "help") == 0 || std::strcmp(name, "--help") == 0 || std::strcmp(name, "-h") == 0) {
    if (argc >= 3) {
      const Command* c = find(argv[2]);
      if (c == nullptr) {
        std::fprintf(stderr, "pig: unknown command '%s'\n\n", argv[2]);
        print_usage(stderr);
        return pig::tools::kExitUsage;
      }
      std::fputs(c->usage(), stdout);
      return pig::tools::kExitOk;
    }
    print_usage(stdout);
    return pig::tools::kExitOk;
  }
  const Command* c = find(name);
  if (c == nullptr) {
    std::fprintf(stderr, "pig: unknown command '%s'\n\n", name);
    print_usage(stderr);
    return pig::tools::kExitUsage;
  }
  return c->run(argc - 1, argv + 1);
}
