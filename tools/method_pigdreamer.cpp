// SPDX-License-Identifier: MIT
// pig train/eval/export for --method pigdreamer: the models this build compiles for it.

#include "methods.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "pig/model/image_codec.hpp"
#include "run_job.hpp"

namespace pig::tools {

int run_pigdreamer(const Job& job) {
  using model::ImageCodec;
  using model::Small;
  using model::Tiny;
  constexpr int P = train::kGoal1Privileged;
  const std::string& preset = job.train.cfg.preset;
  const std::string& obs = job.train.cfg.obs;
#if !PIG_CLI_TINY_ONLY
  if (preset == "small" && obs == "pixels")
    return run_job<agent::PigDreamer<Small, ImageCodec, P>, train::PixelObs<Small::image>, Small, ImageCodec>(job);
#endif
  if (preset == "tiny" && obs == "pixels")
    return run_job<agent::PigDreamer<Tiny, ImageCodec, P>, train::PixelObs<Tiny::image>, Tiny, ImageCodec>(job);
  throw NotCompiled("method 'pigdreamer' with preset '" + preset + "' and obs '" + obs +
                    "' is not compiled into this binary (compiled: " +
                    std::string(PIG_CLI_TINY_ONLY ? "tiny pixels" : "small and tiny pixels") + ")");
}

}  // namespace pig::tools
