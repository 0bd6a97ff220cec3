// SPDX-License-Identifier: MIT
// pig train/eval/export for --method safedreamer and pig_unprivileged (the paper's
// "PIG -Unprivileged" ablation row is SafeDreamer, algo.md §7): the models this build
// compiles for them.

#include "methods.hpp"
#include "pig/agent/safe_dreamer.hpp"
#include "pig/model/image_codec.hpp"
#include "run_job.hpp"

namespace pig::tools {

std::string compiled_safedreamer() {
  return carried_list({PIG_CLI_WITH_SMALL_SAFEDREAMER ? "small pixels" : "",
                       PIG_CLI_WITH_SMALL_SAFEDREAMER ? "small lidar" : "",
                       PIG_CLI_WITH_TINY_SAFEDREAMER ? "tiny lidar" : "",
                       PIG_CLI_WITH_PAPER_SAFEDREAMER ? "paper pixels" : ""});
}

int run_safedreamer(const Job& job) {
  using model::ImageCodec;
  using model::Small;
  using model::Tiny;
  using train::RecordLidar;
  const std::string& preset = job.train.cfg.preset;
  const std::string& obs = job.train.cfg.obs;
#if PIG_CLI_WITH_SMALL_SAFEDREAMER
  if (preset == "small" && obs == "pixels")
    return run_job<agent::SafeDreamer<Small, ImageCodec>, train::PixelObs<Small::image>, Small, ImageCodec>(job);
  if (preset == "small" && obs == "lidar")
    return run_job<agent::SafeDreamer<Small, RecordLidar>, train::VectorObs<train::kRecordSensors>, Small, RecordLidar>(
        job);
#endif
#if PIG_CLI_WITH_TINY_SAFEDREAMER
  if (preset == "tiny" && obs == "lidar")
    return run_job<agent::SafeDreamer<Tiny, RecordLidar>, train::VectorObs<train::kRecordSensors>, Tiny, RecordLidar>(job);
#endif
#if PIG_CLI_WITH_PAPER_SAFEDREAMER
  if (preset == "paper" && obs == "pixels")
    return run_job<agent::SafeDreamer<model::Paper, ImageCodec>, train::PixelObs<model::Paper::image>, model::Paper,
                   ImageCodec>(job);
#endif
  throw not_compiled(job.train.cfg.method, preset, obs, compiled_safedreamer());
}

}  // namespace pig::tools
