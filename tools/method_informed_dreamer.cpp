// SPDX-License-Identifier: MIT
// pig train/eval/export for --method informed_dreamer: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "run_job.hpp"

namespace pig::tools {

std::string compiled_informed_dreamer() {
  return privileged_pixels_carried<PIG_CLI_WITH_TINY_INFORMED_DREAMER, PIG_CLI_WITH_PAPER_INFORMED_DREAMER>();
}

int run_informed_dreamer(const Job& job) {
  return run_privileged_pixels<agent::InformedDreamer, PIG_CLI_WITH_TINY_INFORMED_DREAMER,
                               PIG_CLI_WITH_PAPER_INFORMED_DREAMER>(job, "informed_dreamer");
}

}  // namespace pig::tools
