// SPDX-License-Identifier: MIT
// pig train/eval/export for --method pig_norep: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "pig/model/image_codec.hpp"
#include "run_job.hpp"

namespace pig::tools {

int run_pig_norep(const Job& job) {
  const std::string& preset = job.train.cfg.preset;
  const std::string& obs = job.train.cfg.obs;
#if !PIG_CLI_TINY_ONLY
  using model::ImageCodec;
  using model::Small;
  constexpr int P = train::kGoal1Privileged;
  if (preset == "small" && obs == "pixels")
    return run_job<agent::PigNoRep<Small, ImageCodec, P>, train::PixelObs<Small::image>, Small, ImageCodec>(job);
#endif
  throw NotCompiled("method 'pig_norep' with preset '" + preset + "' and obs '" + obs +
                    "' is not compiled into this binary (compiled: " +
                    std::string(PIG_CLI_TINY_ONLY ? "nothing" : "small pixels") + ")");
}

}  // namespace pig::tools
