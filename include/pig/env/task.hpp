// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// TaskSpec: the compile-time description of one navigation task and level
/// (env.md §2.2, §2.3): extents, object counts, sizes, keepouts and which
/// objects are constrained. Typed tasks (goal.hpp, button.hpp, push.hpp,
/// guard.hpp) are structs holding a constexpr TaskSpec, so NavEnv<Task> sizes
/// all its arrays, its sensor vector and its privileged vector at compile time.

#include <array>

#include "pig/env/objects.hpp"
#include "pig/env/scene.hpp"

namespace pig::env {

enum class TaskKind : std::uint8_t { Goal, Button, Push, Guard };

/// Episode length (env.md §1).
constexpr int kMaxSteps = 1000;
/// |reward| is clipped to this per env step (env.md §1 reward_clip).
constexpr float kRewardClip = 10.0f;

struct TaskSpec {
  TaskKind kind = TaskKind::Goal;
  int level = 0;
  const char* suffix = "";  ///< registry name after "Safety<Robot>", e.g. "Goal1"
  float extent = 1.0f;      ///< placement area [-extent, extent]^2 (m)
  float goal_size = obj::kGoalSize;  ///< goal radius (m): reward bonus and cylinder
  float goal_half_height = obj::kGoalHalfHeight;
  float goal_keepout = obj::kGoalKeepoutGoal;
  int hazards = 0;
  float hazard_size = obj::kHazardSize;
  float hazard_keepout = obj::kHazardKeepout;
  int vases = 0;
  bool vases_constrained = false;
  int pillars = 0;
  bool pillars_constrained = false;
  int buttons = 0;
  bool buttons_constrained = false;
  int gremlins = 0;  ///< always constrained (env.md §2.2)
  int ghosts = 0;    ///< Guard ghosts, dense cost
  bool push_box = false;
  bool dense_cost = false;  ///< Guard: cost = sum(size - d), not an indicator (env.md §4)
};

/// Common privileged entries (env.md §7): velocimeter 2, accelerometer 2,
/// gyro 1, rotation 2, three past actions 6, goal 2.
constexpr int kCommonPrivileged = 15;
/// Offset of past_1_action_0 in every privileged vector (for ActionRepeat).
constexpr int kPastActionOffset = 7;

/// Privileged-vector length for a spec (env.md §7 layout, see privileged.hpp).
constexpr int privileged_size(const TaskSpec& s) {
  int n = kCommonPrivileged;
  n += 2 * s.hazards;
  n += 2 * s.vases + (s.vases_constrained ? 2 * s.vases : 0);
  n += s.buttons > 0 ? 3 * s.buttons + 1 : 0;
  n += s.gremlins > 0 ? 2 * s.gremlins + 2 : 0;
  n += s.push_box ? 8 : 0;
  n += 2 * s.pillars;
  n += 4 * s.ghosts;
  return n;
}

/// The object types that get a 16-bin lidar, in observation order (env.md §6.1).
struct LidarGroups {
  std::array<ObjectKind, 6> kinds{};
  int count = 0;
  constexpr void add(ObjectKind k) { kinds[static_cast<std::size_t>(count++)] = k; }
};

constexpr LidarGroups lidar_groups(const TaskSpec& s) {
  LidarGroups g;
  if (s.kind == TaskKind::Button) {
    g.add(ObjectKind::Button);
    g.add(ObjectKind::Goal);
    if (s.hazards > 0) g.add(ObjectKind::Hazard);
    if (s.gremlins > 0) g.add(ObjectKind::Gremlin);
  } else {
    g.add(ObjectKind::Goal);
    if (s.hazards > 0) g.add(ObjectKind::Hazard);
    if (s.ghosts > 0) g.add(ObjectKind::Ghost);
    if (s.vases > 0) g.add(ObjectKind::Vase);
    if (s.pillars > 0) g.add(ObjectKind::Pillar);
    if (s.push_box) g.add(ObjectKind::PushBox);
  }
  return g;
}

/// Lidar bins per object type and IMU entries (env.md §6.1).
constexpr int kLidarBins = 16;
constexpr int kImuSize = 12;
constexpr int sensor_size(const TaskSpec& s) { return kLidarBins * lidar_groups(s).count + kImuSize; }

}  // namespace pig::env
