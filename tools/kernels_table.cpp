// SPDX-License-Identifier: MIT
// pig status --kernels [--preset small|tiny|paper]: the dispatch table
// (include/pig/kernels/dispatch.hpp) for one preset on the machine at hand, as
// model::kernel_table reads it out: for each conv stage and dense GEMM, at the
// training batch and at batch 1, the form chosen at compile time, whether it
// runs on this CPU (or what it falls back to), and why.

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "commands.hpp"
#include "pig/model/kernel_table.hpp"

namespace pig::tools {

namespace {

/// The table as aligned columns; the reasons come last, unpadded.
void print_table(const model::KernelTable& t) {
  std::printf("kernels of preset %s on this machine\n", t.preset.c_str());
  std::printf("cpu: %s\n\n", t.cpu.c_str());
  const char* head[5] = {"layer", "shape", "batch", "form", "on this CPU"};
  std::size_t w[5];
  for (int c = 0; c < 5; ++c) w[c] = std::string(head[c]).size();
  for (const model::KernelRow& r : t.rows) {
    w[0] = std::max(w[0], r.layer.size());
    w[1] = std::max(w[1], r.shape.size());
    w[2] = std::max(w[2], std::to_string(r.batch).size());
    w[3] = std::max(w[3], r.form.size());
    w[4] = std::max(w[4], r.runs.size());
  }
  const auto line = [&](const std::string& a, const std::string& b, const std::string& c, const std::string& d,
                        const std::string& e, const std::string& why) {
    std::printf("%-*s  %-*s  %*s  %-*s  %-*s  %s\n", int(w[0]), a.c_str(), int(w[1]), b.c_str(), int(w[2]),
                c.c_str(), int(w[3]), d.c_str(), int(w[4]), e.c_str(), why.c_str());
  };
  line(head[0], head[1], head[2], head[3], head[4], "why");
  for (const model::KernelRow& r : t.rows) line(r.layer, r.shape, std::to_string(r.batch), r.form, r.runs, r.why);
}

}  // namespace

int status_kernels(int argc, char** argv) {
  std::string preset = "small";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--kernels") continue;
    if (a == "-h" || a == "--help") {
      std::fputs(status_usage(), stdout);
      return kExitOk;
    }
    if (a == "--preset" && i + 1 < argc) {
      preset = argv[++i];
      continue;
    }
    std::fprintf(stderr, "pig status --kernels: unexpected argument %s\n\n%s", a.c_str(), status_usage());
    return kExitUsage;
  }
  if (preset == "small")
    print_table(model::kernel_table<model::Small>("small"));
  else if (preset == "tiny")
    print_table(model::kernel_table<model::Tiny>("tiny"));
  else if (preset == "paper")
    print_table(model::kernel_table<model::Paper>("paper"));
  else {
    std::fprintf(stderr, "pig status --kernels: --preset must be small, tiny or paper, got '%s'\n", preset.c_str());
    return kExitUsage;
  }
  return kExitOk;
}

}  // namespace pig::tools
