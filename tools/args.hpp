// SPDX-License-Identifier: MIT
#pragma once
// A small flag parser shared by the pig subcommands: "--name value",
// "--name=value" and boolean "--name". Anything else (a positional word, an
// unknown flag, a missing or malformed value) raises UsageError, which the
// commands turn into a message, the usage text and exit code 2.

#include <cstdint>
#include <map>
#include <set>
#include <stdexcept>
#include <string>

#include "number.hpp"

namespace pig::tools {

class UsageError : public std::runtime_error {
 public:
  explicit UsageError(const std::string& what) : std::runtime_error(what) {}
};

class Args {
 public:
  /// value_flags take a value; bool_flags do not. argv[0] (the command) is skipped.
  Args(int argc, char** argv, const std::set<std::string>& value_flags, const std::set<std::string>& bool_flags) {
    for (int i = 1; i < argc; ++i) {
      std::string a = argv[i];
      if (a == "-h" || a == "--help") {
        help_ = true;
        continue;
      }
      if (a.size() < 3 || a.compare(0, 2, "--") != 0) throw UsageError("unexpected argument '" + a + "'");
      std::string name = a.substr(2), value;
      bool has_value = false;
      const std::size_t eq = name.find('=');
      if (eq != std::string::npos) {
        value = name.substr(eq + 1);
        name.resize(eq);
        has_value = true;
      }
      if (bool_flags.count(name) != 0) {
        if (has_value) throw UsageError("flag --" + name + " takes no value");
        bools_.insert(name);
      } else if (value_flags.count(name) != 0) {
        if (!has_value) {
          if (i + 1 >= argc) throw UsageError("flag --" + name + " needs a value");
          value = argv[++i];
        }
        if (values_.count(name) != 0) throw UsageError("flag --" + name + " given twice");
        values_[name] = value;
      } else {
        throw UsageError("unknown flag --" + name);
      }
    }
  }

  bool help() const { return help_; }
  bool flag(const std::string& name) const { return bools_.count(name) != 0; }
  bool has(const std::string& name) const { return values_.count(name) != 0; }

  std::string str(const std::string& name, const std::string& fallback) const {
    auto it = values_.find(name);
    return it == values_.end() ? fallback : it->second;
  }
  std::string required(const std::string& name) const {
    auto it = values_.find(name);
    if (it == values_.end()) throw UsageError("missing required flag --" + name);
    return it->second;
  }
  /// Integer in [lo, hi].
  long long integer(const std::string& name, long long fallback, long long lo, long long hi) const {
    auto it = values_.find(name);
    if (it == values_.end()) return fallback;
    const std::optional<long long> v = parse_whole<long long>(it->second);
    if (!v) throw UsageError("flag --" + name + " needs an integer, got '" + it->second + "'");
    if (*v < lo || *v > hi)
      throw UsageError("flag --" + name + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                       it->second);
    return *v;
  }
  /// Finite number in [lo, hi].
  double number(const std::string& name, double fallback, double lo, double hi) const {
    auto it = values_.find(name);
    if (it == values_.end()) return fallback;
    const std::optional<double> v = parse_whole<double>(it->second);
    if (!v || *v < lo || *v > hi)
      throw UsageError("flag --" + name + " needs a number in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                       "], got '" + it->second + "'");
    return *v;
  }

 private:
  bool help_ = false;
  std::map<std::string, std::string> values_;
  std::set<std::string> bools_;
};

}  // namespace pig::tools
