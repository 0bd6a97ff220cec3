// SPDX-License-Identifier: MIT
// pig train/eval/export for --method informed_dreamer: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "run_job.hpp"

namespace pig::tools {

// The presets this build compiles for the method (tools/methods.hpp); a namespace of
// its own, as the method units may share one unity unit (PIG_CLI_UNITY).
namespace presets_informed_dreamer {
constexpr bool kSmall = PIG_CLI_WITH_SMALL_INFORMED_DREAMER;
constexpr bool kTiny = PIG_CLI_WITH_TINY_INFORMED_DREAMER;
constexpr bool kPaper = PIG_CLI_WITH_PAPER_INFORMED_DREAMER;
}  // namespace presets_informed_dreamer

std::string compiled_informed_dreamer() {
  using namespace presets_informed_dreamer;
  return privileged_pixels_carried<kSmall, kTiny, kPaper>();
}

int run_informed_dreamer(const Job& job) {
  using namespace presets_informed_dreamer;
  return run_privileged_pixels<agent::InformedDreamer, kSmall, kTiny, kPaper>(job, "informed_dreamer");
}

}  // namespace pig::tools
