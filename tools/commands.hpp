// SPDX-License-Identifier: MIT
#pragma once
// The pig tool's subcommands. Each lives in tools/<name>.cpp and is listed in the
// table of tools/pig.cpp. A command gets argv with argv[0] = its own name and
// returns the process exit code: 0 success, 1 runtime failure, 2 usage error.

namespace pig::tools {

/// Exit codes shared by every command.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

/// `pig render`: camera and top-down PNG frames of one rollout (tools/render.cpp).
int cmd_render(int argc, char** argv);
/// Usage text of `pig render`, for `pig help render` and errors.
const char* render_usage();

}  // namespace pig::tools
