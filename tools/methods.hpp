// SPDX-License-Identifier: MIT
#pragma once
// The methods `pig train --method NAME` knows, each in its own translation unit
// (tools/method_NAME.cpp) that compiles its models. A method's runner throws
// NotCompiled (tools/run_job.hpp) for a preset/observation pair it does not build.

#include <string>

// PIG_CLI_TINY_ONLY=1 (CMake option PIG_CLI_TINY_ONLY, set by tools/test.sh):
// the method runners compile only their Tiny-preset models, the ones the CLI
// smoke tests run; the default build carries every preset listed in `pig train --help`.
#ifndef PIG_CLI_TINY_ONLY
#define PIG_CLI_TINY_ONLY 0
#endif
// PIG_CLI_WITH_SMALL_<NAME>, PIG_CLI_WITH_TINY_<NAME> and PIG_CLI_WITH_PAPER_<NAME> (0 or
// 1, <NAME> the method in capitals): whether method_NAME.cpp compiles that method's
// Small-preset models (CMake list PIG_CLI_SMALL_METHODS, "all" by default, none under
// PIG_CLI_TINY_ONLY), its Tiny-preset models (PIG_CLI_TINY_METHODS) and its Paper-preset
// pixel models (PIG_CLI_PAPER_METHODS). tools/CMakeLists.txt defines all three for every
// method: on its own unit by default, for the whole tool under PIG_CLI_UNITY (the method
// units as one unity unit).

namespace pig::tools {

struct Job;

int run_safedreamer(const Job& job);
int run_pigdreamer(const Job& job);
int run_pig_norep(const Job& job);
int run_pig_nli(const Job& job);
int run_informed_dreamer(const Job& job);
int run_scaffolder(const Job& job);
int run_distill(const Job& job);

// What each method's unit carries, e.g. "small pixels, tiny pixels" ("nothing" when
// empty): the same list its NotCompiled error gives, and `pig train --help` prints.
std::string compiled_safedreamer();
std::string compiled_pigdreamer();
std::string compiled_pig_norep();
std::string compiled_pig_nli();
std::string compiled_informed_dreamer();
std::string compiled_scaffolder();
std::string compiled_distill();

struct Method {
  const char* name;
  int (*run)(const Job&);
  std::string (*compiled)();
  const char* summary;
};

inline constexpr Method kMethods[] = {
    {"pigdreamer", &run_pigdreamer, &compiled_pigdreamer,
     "PIGDreamer: privileged RSSM, oracle alignment, heads/critics on both states, Twisted Imagination"},
    {"safedreamer", &run_safedreamer, &compiled_safedreamer,
     "SafeDreamer: DreamerV3 + augmented Lagrangian, no privileged information"},
    // The paper's ablation "PIG -Unprivileged" is PIGDreamer without privileged
    // information, i.e. SafeDreamer (algo.md §7): the same runner and models,
    // its own label in config.json so that the ablation table has its row.
    {"pig_unprivileged", &run_safedreamer, &compiled_safedreamer,
     "PIG -Unprivileged (ablation): SafeDreamer under its own label"},
    {"informed_dreamer", &run_informed_dreamer, &compiled_informed_dreamer,
     "Informed-Dreamer: SafeDreamer whose decoder also reconstructs i"},
    {"pig_norep", &run_pig_norep, &compiled_pig_norep, "PIGDreamer without the oracle alignment (ablation)"},
    {"pig_nli", &run_pig_nli, &compiled_pig_nli,
     "PIGDreamer with Nested Latent Imagination instead of Twisted (ablation)"},
    {"scaffolder", &run_scaffolder, &compiled_scaffolder,
     "Scaffolder: full model on o and i, exploration actor, Nested Latent Imagination for the target actor"},
    {"distill", &run_distill, &compiled_distill,
     "Distill: a teacher on the privileged model, behaviour-cloned into the camera-only student"},
};

}  // namespace pig::tools
