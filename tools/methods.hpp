// SPDX-License-Identifier: MIT
#pragma once
// The methods `pig train --method NAME` knows, each in its own translation unit
// (tools/method_NAME.cpp) that compiles its models. A method's runner throws
// NotCompiled (tools/run_job.hpp) for a preset/observation pair it does not build.

#include <string>

namespace pig::tools {

struct Job;

int run_safedreamer(const Job& job);
int run_pigdreamer(const Job& job);
int run_pig_norep(const Job& job);
int run_pig_nli(const Job& job);
int run_informed_dreamer(const Job& job);

struct Method {
  const char* name;
  int (*run)(const Job&);
  const char* summary;
};

inline constexpr Method kMethods[] = {
    {"pigdreamer", &run_pigdreamer,
     "PIGDreamer: privileged RSSM, oracle alignment, heads/critics on both states, Twisted Imagination"},
    {"safedreamer", &run_safedreamer, "SafeDreamer: DreamerV3 + augmented Lagrangian, no privileged information"},
    {"informed_dreamer", &run_informed_dreamer, "Informed-Dreamer: SafeDreamer whose decoder also reconstructs i"},
    {"pig_norep", &run_pig_norep, "PIGDreamer without the oracle alignment (ablation)"},
    {"pig_nli", &run_pig_nli, "PIGDreamer with Nested Latent Imagination instead of Twisted (ablation)"},
};

/// Methods of the paper this build does not implement yet (named in errors).
inline constexpr const char* kMethodsNotImplemented[] = {"scaffolder", "distill"};

}  // namespace pig::tools
