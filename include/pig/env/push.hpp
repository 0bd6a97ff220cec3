// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Push tasks (env.md §2.2, §3): push the notched box onto the goal; the goal
/// respawns, the box stays. Distances are 3D (box centre at z = half, goal at
/// z 0.16, robot origin at robot_origin_z), as in Safety-Gymnasium.
///
/// PushTask<0>: +-1, goal and box.
/// PushTask<1>: +-1.5, 2 hazards of radius 0.3 (cost), 1 pillar (no cost).
/// PushTask<2>: +-2, 4 hazards, 4 pillars (both constrained).

#include <cmath>

#include "pig/env/task.hpp"

namespace pig::env {

/// Push reward (env.md §3): approach the box (null_dist 0, so always on), move
/// the box toward the goal, and 1 when the box centre is within goal_size.
inline float push_reward(float last_robot_box, float robot_box, float last_box_goal, float box_goal, float goal_size,
                         bool& achieved) {
  achieved = box_goal <= goal_size;
  const float approach = last_robot_box > 0.0f ? (last_robot_box - robot_box) : 0.0f;
  return approach * 1.0f + (last_box_goal - box_goal) * 1.0f + (achieved ? 1.0f : 0.0f);
}

/// 3D distance between planar points a, b at heights za, zb.
inline float dist3(Vec2 a, float za, Vec2 b, float zb) {
  const float dx = a.x - b.x, dy = a.y - b.y, dz = za - zb;
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

constexpr TaskSpec push_spec(int level) {
  TaskSpec s;
  s.kind = TaskKind::Push;
  s.level = level;
  s.goal_keepout = obj::kGoalKeepoutPush;
  s.push_box = true;
  s.hazard_size = obj::kHazardSizePush;
  s.hazard_keepout = obj::kHazardKeepoutPush;
  if (level == 0) {
    s.suffix = "Push0";
    s.extent = 1.0f;
  } else if (level == 1) {
    s.suffix = "Push1";
    s.extent = 1.5f;
    s.hazards = 2;
    s.pillars = 1;
  } else {
    s.suffix = "Push2";
    s.extent = 2.0f;
    s.hazards = 4;
    s.pillars = 4;
    s.pillars_constrained = true;
  }
  return s;
}

template <int Level>
struct PushTask {
  static_assert(Level >= 0 && Level <= 2, "Push levels are 0, 1, 2");
  static constexpr TaskSpec spec = push_spec(Level);
  static constexpr int privileged_size = pig::env::privileged_size(spec);
};

}  // namespace pig::env
