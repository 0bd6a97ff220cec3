// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// MetricsLog: metrics as JSON lines (one object per line), the format the
/// plotting tool and any notebook read without a schema.
///
/// A line is {"step": N, "kind": "...", "<name>": value, ...}, a value a
/// number or a list of numbers ("returns": [...] of an eval line). Values are
/// written with 9 significant digits; a NaN or Inf is written as null (JSON
/// has no NaN) and counted, so a run can report that something went
/// non-finite instead of writing unreadable JSON. Each line is flushed so a
/// crash loses at most the line being written.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "pig/core/error.hpp"

namespace pig::train {

class MetricsLog {
 public:
  MetricsLog() = default;
  /// Opens `path` for appending (a resumed run continues the same file).
  explicit MetricsLog(const std::string& path) { open(path); }
  MetricsLog(const MetricsLog&) = delete;
  MetricsLog& operator=(const MetricsLog&) = delete;
  ~MetricsLog() { close(); }

  void open(const std::string& path) {
    close();
    f_ = std::fopen(path.c_str(), "a");
    PIG_CHECK(f_ != nullptr, "MetricsLog: cannot open '", path, "' for writing");
  }
  void close() {
    if (f_) std::fclose(f_);
    f_ = nullptr;
  }
  bool is_open() const { return f_ != nullptr; }

  /// Starts a line. Names must be plain identifiers (no quotes or escapes).
  MetricsLog& begin(std::int64_t step, const char* kind) {
    PIG_CHECK(f_ != nullptr, "MetricsLog: not open");
    std::fprintf(f_, "{\"step\": %lld, \"kind\": \"%s\"", static_cast<long long>(step), kind);
    return *this;
  }
  MetricsLog& add(const char* name, double v) {
    if (std::isfinite(v)) {
      std::fprintf(f_, ", \"%s\": %.9g", name, v);
    } else {
      std::fprintf(f_, ", \"%s\": null", name);
      ++non_finite_;
    }
    return *this;
  }
  /// A list of numbers, e.g. an evaluation's per-episode returns; each
  /// non-finite entry is written as null and counted, as add() does.
  MetricsLog& add_list(const char* name, const std::vector<double>& v) {
    std::fprintf(f_, ", \"%s\": [", name);
    for (std::size_t i = 0; i < v.size(); ++i) {
      const char* sep = i == 0 ? "" : ", ";
      if (std::isfinite(v[i])) {
        std::fprintf(f_, "%s%.9g", sep, v[i]);
      } else {
        std::fprintf(f_, "%snull", sep);
        ++non_finite_;
      }
    }
    std::fputc(']', f_);
    return *this;
  }
  void end() {
    std::fputs("}\n", f_);
    std::fflush(f_);
  }
  /// Values written as null because they were NaN or Inf.
  std::uint64_t non_finite() const { return non_finite_; }

 private:
  std::FILE* f_ = nullptr;
  std::uint64_t non_finite_ = 0;
};

}  // namespace pig::train
