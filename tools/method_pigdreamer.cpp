// SPDX-License-Identifier: MIT
// pig train/eval/export for --method pigdreamer: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "run_job.hpp"

namespace pig::tools {

std::string compiled_pigdreamer() {
  return privileged_pixels_carried<PIG_CLI_WITH_TINY_PIGDREAMER, PIG_CLI_WITH_PAPER_PIGDREAMER>();
}

int run_pigdreamer(const Job& job) {
  return run_privileged_pixels<agent::PigDreamer, PIG_CLI_WITH_TINY_PIGDREAMER, PIG_CLI_WITH_PAPER_PIGDREAMER>(
      job, "pigdreamer");
}

}  // namespace pig::tools
