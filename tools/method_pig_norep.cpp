// SPDX-License-Identifier: MIT
// pig train/eval/export for --method pig_norep: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "run_job.hpp"

namespace pig::tools {

std::string compiled_pig_norep() {
  return privileged_pixels_carried<PIG_CLI_WITH_TINY_PIG_NOREP, PIG_CLI_WITH_PAPER_PIG_NOREP>();
}

int run_pig_norep(const Job& job) {
  return run_privileged_pixels<agent::PigNoRep, PIG_CLI_WITH_TINY_PIG_NOREP, PIG_CLI_WITH_PAPER_PIG_NOREP>(
      job, "pig_norep");
}

}  // namespace pig::tools
