// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// AnyEnv: the run-time interface every task of the suite implements, so tools
/// and trainers can pick a task by name (see registry.hpp). Typed task classes
/// also expose their privileged-vector size at compile time.
///
/// Gymnasium / Safety-Gymnasium terms: reset(seed) starts an episode; step(action)
/// returns reward, cost, terminated and truncated, and the caller reads the new
/// observation parts into buffers it owns. step() allocates nothing after reset().

#include <cstdint>
#include <string>
#include <vector>

#include "pig/env/scene.hpp"

namespace pig::env {

struct StepResult {
  float reward = 0;         ///< env.md §3
  float cost = 0;           ///< env.md §4 (indicator per env step for Safety-Gym tasks)
  bool terminated = false;  ///< true terminal (Safety-Gym nav tasks never terminate)
  bool truncated = false;   ///< time limit reached (1000 env steps)
  bool goal_achieved = false;
};

/// Static facts about a task instance.
struct TaskInfo {
  std::string name;                         ///< registry name, e.g. "SafetyPointGoal1"
  RobotKind robot = RobotKind::Point;
  int action_size = 2;
  int max_steps = 1000;
  float dt = 0.02f;                         ///< simulated seconds per env step
  std::vector<std::string> privileged_names;  ///< one documented name per privileged entry
  std::vector<std::string> sensor_names;      ///< lidar + IMU entries, in order
};

class AnyEnv {
 public:
  virtual ~AnyEnv() = default;
  virtual const TaskInfo& info() const = 0;
  /// New episode with a new layout drawn from `seed` (same seed, same layout).
  virtual void reset(std::uint64_t seed) = 0;
  /// New episode continuing the env's own RNG stream.
  virtual void reset() = 0;
  /// action: info().action_size values; clipped to [-1, 1]; throws pig::Error on NaN/Inf.
  virtual StepResult step(const float* action) = 0;
  /// The current scene, for the cameras and the top-down view.
  virtual const Scene& scene() const = 0;
  /// Writes info().privileged_names.size() values (env.md §7).
  virtual void privileged(float* out) const = 0;
  /// Writes info().sensor_names.size() values: lidars then IMU (env.md §6.1).
  virtual void sensors(float* out) const = 0;
  /// Env steps since reset.
  virtual int steps() const = 0;
};

}  // namespace pig::env
