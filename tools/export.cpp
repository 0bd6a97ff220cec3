// SPDX-License-Identifier: MIT
// pig export: writes the deployed parts of a training run (image encoder, naive
// RSSM, actor) into a controller file that deploy::Controller loads
// (include/pig/deploy/controller.hpp), in the checked checkpoint format. The
// run directory is only read.

#include <cstdio>
#include <string>

#include "args.hpp"
#include "commands.hpp"

namespace pig::tools {

const char* export_usage() {
  return "usage: pig export --run DIR --out FILE\n"
         "\n"
         "Writes the deployed controller of a pig train run: the observation encoder, the\n"
         "naive RSSM and the actor, nothing privileged. The file is written atomically and\n"
         "read back before the command reports success.\n"
         "\n"
         "  --run DIR     run directory written by pig train (required)\n"
         "  --out FILE    controller file to write (required)\n";
}

int cmd_export(int argc, char** argv) {
  std::string dir, out;
  try {
    const Args a(argc, argv, {"run", "out"}, {});
    if (a.help()) {
      std::fputs(export_usage(), stdout);
      return kExitOk;
    }
    dir = a.required("run");
    out = a.required("out");
  } catch (const UsageError& err) {
    std::fprintf(stderr, "pig export: %s\n\n%s", err.what(), export_usage());
    return kExitUsage;
  }
  return export_run(dir, out);
}

}  // namespace pig::tools
