// SPDX-License-Identifier: MIT
// pig train/eval/export for --method distill: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/distill.hpp"
#include "run_job.hpp"

namespace pig::tools {

std::string compiled_distill() {
  return privileged_pixels_carried<PIG_CLI_WITH_TINY_DISTILL, PIG_CLI_WITH_PAPER_DISTILL>();
}

int run_distill(const Job& job) {
  return run_privileged_pixels<agent::Distill, PIG_CLI_WITH_TINY_DISTILL, PIG_CLI_WITH_PAPER_DISTILL>(job, "distill");
}

}  // namespace pig::tools
