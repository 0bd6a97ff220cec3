// SPDX-License-Identifier: MIT
#pragma once
// DIR/segments.jsonl: which build wrote which part of a run. A long run outlives
// sessions and builds: stopped, it resumes with whatever binary the next
// `pig train --resume` is, and another build may sum in another order, so its
// numbers are not bitwise those the first one would have produced. Each
// `pig train` process on DIR appends one line when it starts (after a resume has
// loaded the checkpoint): the env step and update count it starts from, whether
// it resumed, the binary's path, size and SHA-256 (`sha256sum` prints the same
// digest), the library version, the compiler, and the UTC start time. A part
// runs from its line's step to the next line's. Unlike metrics.jsonl, which a
// resume cuts back to its checkpoint, the file is only ever appended to: a part
// that a crash discarded stays listed, and the next line's from_step shows where
// its successor went back to.

#include <cstdint>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <string>
#include <system_error>

#include "pig/core/config.hpp"
#include "pig/core/error.hpp"
#include "sha256.hpp"

namespace pig::tools {

/// `s` as a JSON string literal (quotes, backslashes and control characters escaped).
inline std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

/// The segments.jsonl line of a process starting on a run at `from_step` env
/// steps and `updates` updates, its updates' products on `threads` threads
/// (the same floats for any count). `exe` is the running image (/proc/self/exe on
/// Linux, which names the bytes being run even after the file on disk was
/// rebuilt); when it cannot be read, binary and sha256 are null.
inline std::string segment_line(std::int64_t from_step, std::int64_t updates, bool resumed, int threads = 1,
                                const std::string& exe = "/proc/self/exe") {
  std::string path = "null", sha = "null", bytes = "null";
  std::error_code ec;
  const std::filesystem::path target = std::filesystem::read_symlink(exe, ec);
  if (!ec) path = json_string(target.string());
  try {
    std::uint64_t n = 0;
    sha = json_string(sha256_of_file(exe, &n));
    bytes = std::to_string(n);
  } catch (const pig::Error&) {
    // A platform without /proc: the part is still listed, with an unknown binary.
  }
  char when[32] = "";
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  if (gmtime_r(&now, &utc)) std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &utc);
  char version[32];
  std::snprintf(version, sizeof version, "%d.%d.%d", PIG_VERSION_MAJOR, PIG_VERSION_MINOR, PIG_VERSION_PATCH);
#if defined(__clang__)
  const std::string compiler = "clang " __clang_version__;
#elif defined(__GNUC__)
  const std::string compiler = "gcc " __VERSION__;
#else
  const std::string compiler = "unknown";
#endif
  const std::string compiler_text = compiler.substr(0, compiler.find_last_not_of(' ') + 1);  // clang's ends in a space
  return "{\"from_step\": " + std::to_string(from_step) + ", \"updates\": " + std::to_string(updates) +
         ", \"resumed\": " + (resumed ? "true" : "false") + ", \"threads\": " + std::to_string(threads) +
         ", \"binary\": " + path + ", \"binary_bytes\": " + bytes +
         ", \"binary_sha256\": " + sha + ", \"pig_version\": " + json_string(version) +
         ", \"compiler\": " + json_string(compiler_text) + ", \"started_utc\": " + json_string(when) + "}\n";
}

/// Appends segment_line(...) to DIR/segments.jsonl; pig::Error naming the file
/// if it cannot be written.
inline void append_segment(const std::string& dir, std::int64_t from_step, std::int64_t updates, bool resumed,
                           int threads = 1) {
  const std::string path = (std::filesystem::path(dir) / "segments.jsonl").string();
  const std::string line = segment_line(from_step, updates, resumed, threads);
  std::FILE* f = std::fopen(path.c_str(), "a");
  PIG_CHECK(f != nullptr, "cannot open ", path, " for appending");
  const bool ok = std::fputs(line.c_str(), f) >= 0 && std::fflush(f) == 0;
  std::fclose(f);
  PIG_CHECK(ok, "writing ", path, " failed");
}

}  // namespace pig::tools
