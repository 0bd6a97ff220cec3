// SPDX-License-Identifier: MIT
#pragma once
// What the trainer tests share: the Tiny SafeDreamer lidar trainer on the one
// record layout, a fresh run directory under the area's data directory, and
// a file's lines.

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "pig/train/trainer.hpp"

namespace pig::test {

using TinyAgent = pig::agent::SafeDreamer<pig::model::Tiny, pig::train::RecordLidar>;
using TinyLidar = pig::train::VectorObs<pig::train::kRecordSensors>;
using TinyTrainer = pig::train::Trainer<TinyAgent, TinyLidar, pig::train::kRecordPrivileged>;

/// PIG_TEST_DATA_DIR/name, emptied.
inline std::string fresh_dir(const char* name) {
  const std::filesystem::path p = std::filesystem::path(PIG_TEST_DATA_DIR) / name;
  std::filesystem::remove_all(p);
  return p.string();
}

inline std::vector<std::string> read_lines(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::string> lines;
  for (std::string l; std::getline(f, l);) lines.push_back(l);
  return lines;
}

}  // namespace pig::test
