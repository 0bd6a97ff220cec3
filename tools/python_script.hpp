// SPDX-License-Identifier: MIT
#pragma once
// The tool's Python scripts (tools/plot.py for pig plot, tools/report.py for pig
// report), found and run with the system Python in one place. A script is looked up
// beside the binary (copied there), in ../share/pig (installed), then in the source
// directory this binary was built from, so that a build tree works without an install.

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#ifndef PIG_TOOLS_SOURCE_DIR
#define PIG_TOOLS_SOURCE_DIR ""
#endif

namespace pig::tools {

/// The script file `name` (e.g. "plot.py") in the places above, or "" when none holds it.
inline std::string find_python_script(const std::string& name) {
  namespace fs = std::filesystem;
  std::vector<fs::path> candidates;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    candidates.push_back(exe.parent_path() / name);
    candidates.push_back(exe.parent_path().parent_path() / "share" / "pig" / name);
  }
  if (std::string(PIG_TOOLS_SOURCE_DIR).size() > 0) candidates.push_back(fs::path(PIG_TOOLS_SOURCE_DIR) / name);
  for (const fs::path& p : candidates)
    if (fs::is_regular_file(p, ec)) return p.string();
  return {};
}

/// Runs `/usr/bin/python3 <script> args...` and waits for it. Returns the script's
/// exit code, or -1 when it could not be found or started or was killed, after a
/// message on stderr that starts with `who` (e.g. "pig plot") and, where Python is
/// missing, names the Debian packages in `packages` that the script imports.
inline int run_python_script(const char* who, const std::string& name, const char* packages,
                             const std::vector<std::string>& args) {
  const std::string script = find_python_script(name);
  if (script.empty()) {
    std::fprintf(stderr, "%s: cannot find %s (looked beside the executable and in '%s')\n", who, name.c_str(),
                 PIG_TOOLS_SOURCE_DIR);
    return -1;
  }
  // The system Python, not the first python3 on PATH: the Debian packages the scripts
  // import (tools/setup.sh) are installed for it.
  const char* python = "/usr/bin/python3";
  if (access(python, X_OK) != 0) {
    std::fprintf(stderr, "%s: %s not found; install python3 and %s\n", who, python, packages);
    return -1;
  }
  std::vector<std::string> argv_s = {python, script};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> cargv;
  for (std::string& s : argv_s) cargv.push_back(s.data());
  cargv.push_back(nullptr);
  std::fflush(stdout);  // the child's output must come after ours, not before our buffered lines
  const pid_t pid = fork();
  if (pid < 0) {
    std::fprintf(stderr, "%s: ", who);
    std::perror("fork");
    return -1;
  }
  if (pid == 0) {
    execv(python, cargv.data());
    std::fprintf(stderr, "%s: ", who);
    std::perror("exec /usr/bin/python3");
    _exit(127);
  }
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) {
    std::fprintf(stderr, "%s: ", who);
    std::perror("waitpid");
    return -1;
  }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  std::fprintf(stderr, "%s: %s was killed by a signal\n", who, script.c_str());
  return -1;
}

}  // namespace pig::tools
