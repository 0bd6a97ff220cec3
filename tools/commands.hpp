// SPDX-License-Identifier: MIT
#pragma once
// The pig tool's subcommands. Each lives in tools/<name>.cpp and is listed in the
// table of tools/pig.cpp. A command gets argv with argv[0] = its own name and
// returns the process exit code: 0 success, 1 runtime failure, 2 usage error.

#include <cstdint>
#include <string>

namespace pig::tools {

/// Exit codes shared by every command.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

/// `pig render`: camera and top-down PNG frames of one rollout (tools/render.cpp).
int cmd_render(int argc, char** argv);
/// Usage text of `pig render`, for `pig help render` and errors.
const char* render_usage();

/// `pig train`: one method's training into a run directory (tools/train.cpp).
int cmd_train(int argc, char** argv);
const char* train_usage();
/// `pig eval`: episodes with a run's checkpoint (tools/eval.cpp).
int cmd_eval(int argc, char** argv);
const char* eval_usage();
/// Shared with tools/train.cpp, which holds the compiled models: evaluates the run in `dir`.
int eval_run(const std::string& dir, int episodes, bool has_seed, std::uint64_t seed);
/// Shared with tools/export.cpp: writes the controller of the run in `dir` to `out`.
int export_run(const std::string& dir, const std::string& out);
/// `pig export`: the deployed controller file of a run (tools/export.cpp).
int cmd_export(int argc, char** argv);
const char* export_usage();
/// `pig plot`: return and cost curves via tools/plot.py (tools/plot.cpp).
int cmd_plot(int argc, char** argv);
const char* plot_usage();
/// `pig report`: per-task and across-task statistics of runs via tools/report.py (tools/report.cpp).
int cmd_report(int argc, char** argv);
const char* report_usage();
/// `pig status`: where runs stand, from their run directories (tools/status.cpp).
int cmd_status(int argc, char** argv);
const char* status_usage();
/// `pig status --kernels [--preset P]`: the kernel dispatch table for a preset on
/// this machine (tools/kernels_table.cpp); cmd_status hands it its argv.
int status_kernels(int argc, char** argv);

}  // namespace pig::tools
