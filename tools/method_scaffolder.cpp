// SPDX-License-Identifier: MIT
// pig train/eval/export for --method scaffolder: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/scaffolder.hpp"
#include "run_job.hpp"

namespace pig::tools {

// The presets this build compiles for the method (tools/methods.hpp); a namespace of
// its own, as the method units may share one unity unit (PIG_CLI_UNITY).
namespace presets_scaffolder {
constexpr bool kSmall = PIG_CLI_WITH_SMALL_SCAFFOLDER;
constexpr bool kTiny = PIG_CLI_WITH_TINY_SCAFFOLDER;
constexpr bool kPaper = PIG_CLI_WITH_PAPER_SCAFFOLDER;
}  // namespace presets_scaffolder

std::string compiled_scaffolder() {
  using namespace presets_scaffolder;
  return privileged_pixels_carried<kSmall, kTiny, kPaper>();
}

int run_scaffolder(const Job& job) {
  using namespace presets_scaffolder;
  return run_privileged_pixels<agent::Scaffolder, kSmall, kTiny, kPaper>(job, "scaffolder");
}

}  // namespace pig::tools
