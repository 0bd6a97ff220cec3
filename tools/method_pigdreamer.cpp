// SPDX-License-Identifier: MIT
// pig train/eval/export for --method pigdreamer: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "run_job.hpp"

namespace pig::tools {

// The presets this build compiles for the method (tools/methods.hpp); a namespace of
// its own, as the method units may share one unity unit (PIG_CLI_UNITY).
namespace presets_pigdreamer {
constexpr bool kSmall = PIG_CLI_WITH_SMALL_PIGDREAMER;
constexpr bool kTiny = PIG_CLI_WITH_TINY_PIGDREAMER;
constexpr bool kPaper = PIG_CLI_WITH_PAPER_PIGDREAMER;
}  // namespace presets_pigdreamer

std::string compiled_pigdreamer() {
  using namespace presets_pigdreamer;
  return privileged_pixels_carried<kSmall, kTiny, kPaper>();
}

int run_pigdreamer(const Job& job) {
  using namespace presets_pigdreamer;
  return run_privileged_pixels<agent::PigDreamer, kSmall, kTiny, kPaper>(job, "pigdreamer");
}

}  // namespace pig::tools
