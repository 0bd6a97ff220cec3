// SPDX-License-Identifier: MIT
// pig train/eval/export for --method distill: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/distill.hpp"
#include "run_job.hpp"

namespace pig::tools {

// The presets this build compiles for the method (tools/methods.hpp); a namespace of
// its own, as the method units may share one unity unit (PIG_CLI_UNITY).
namespace presets_distill {
constexpr bool kSmall = PIG_CLI_WITH_SMALL_DISTILL;
constexpr bool kTiny = PIG_CLI_WITH_TINY_DISTILL;
constexpr bool kPaper = PIG_CLI_WITH_PAPER_DISTILL;
}  // namespace presets_distill

std::string compiled_distill() {
  using namespace presets_distill;
  return privileged_pixels_carried<kSmall, kTiny, kPaper>();
}

int run_distill(const Job& job) {
  using namespace presets_distill;
  return run_privileged_pixels<agent::Distill, kSmall, kTiny, kPaper>(job, "distill");
}

}  // namespace pig::tools
