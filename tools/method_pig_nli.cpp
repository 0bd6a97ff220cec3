// SPDX-License-Identifier: MIT
// pig train/eval/export for --method pig_nli: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "run_job.hpp"

namespace pig::tools {

std::string compiled_pig_nli() {
  return privileged_pixels_carried<PIG_CLI_WITH_TINY_PIG_NLI, PIG_CLI_WITH_PAPER_PIG_NLI>();
}

int run_pig_nli(const Job& job) {
  return run_privileged_pixels<agent::PigNli, PIG_CLI_WITH_TINY_PIG_NLI, PIG_CLI_WITH_PAPER_PIG_NLI>(job, "pig_nli");
}

}  // namespace pig::tools
