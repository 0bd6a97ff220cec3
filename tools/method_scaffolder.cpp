// SPDX-License-Identifier: MIT
// pig train/eval/export for --method scaffolder: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/scaffolder.hpp"
#include "run_job.hpp"

namespace pig::tools {

std::string compiled_scaffolder() {
  return privileged_pixels_carried<PIG_CLI_WITH_TINY_SCAFFOLDER, PIG_CLI_WITH_PAPER_SCAFFOLDER>();
}

int run_scaffolder(const Job& job) {
  return run_privileged_pixels<agent::Scaffolder, PIG_CLI_WITH_TINY_SCAFFOLDER, PIG_CLI_WITH_PAPER_SCAFFOLDER>(
      job, "scaffolder");
}

}  // namespace pig::tools
