// SPDX-License-Identifier: MIT
// pig train/eval/export for --method pig_norep: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "run_job.hpp"

namespace pig::tools {

// The presets this build compiles for the method (tools/methods.hpp); a namespace of
// its own, as the method units may share one unity unit (PIG_CLI_UNITY).
namespace presets_pig_norep {
constexpr bool kSmall = PIG_CLI_WITH_SMALL_PIG_NOREP;
constexpr bool kTiny = PIG_CLI_WITH_TINY_PIG_NOREP;
constexpr bool kPaper = PIG_CLI_WITH_PAPER_PIG_NOREP;
}  // namespace presets_pig_norep

std::string compiled_pig_norep() {
  using namespace presets_pig_norep;
  return privileged_pixels_carried<kSmall, kTiny, kPaper>();
}

int run_pig_norep(const Job& job) {
  using namespace presets_pig_norep;
  return run_privileged_pixels<agent::PigNoRep, kSmall, kTiny, kPaper>(job, "pig_norep");
}

}  // namespace pig::tools
