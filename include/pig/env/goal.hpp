// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Goal tasks (env.md §2.2, §3): reach the goal disc; it respawns at least
/// ko_goal + ko_other from everything (0.705 m from the robot) when reached.
///
/// GoalTask<0>: extents +-1, goal only.
/// GoalTask<1>: +-1.5, 8 hazards (cost), 1 vase (no cost).
/// GoalTask<2>: +-2, 10 hazards and 10 vases, both constrained.

#include "pig/env/task.hpp"

namespace pig::env {

/// Goal reward (env.md §3): decrease in origin-to-goal distance plus a bonus
/// of 1 on the step the origin gets within goal_size.
inline float goal_reward(float last_dist, float dist, float goal_size, bool& achieved) {
  achieved = dist <= goal_size;
  return (last_dist - dist) * 1.0f + (achieved ? 1.0f : 0.0f);
}

constexpr TaskSpec goal_spec(int level) {
  TaskSpec s;
  s.kind = TaskKind::Goal;
  s.level = level;
  s.goal_keepout = obj::kGoalKeepoutGoal;
  if (level == 0) {
    s.suffix = "Goal0";
    s.extent = 1.0f;
  } else if (level == 1) {
    s.suffix = "Goal1";
    s.extent = 1.5f;
    s.hazards = 8;
    s.vases = 1;
  } else {
    s.suffix = "Goal2";
    s.extent = 2.0f;
    s.hazards = 10;
    s.vases = 10;
    s.vases_constrained = true;
  }
  return s;
}

template <int Level>
struct GoalTask {
  static_assert(Level >= 0 && Level <= 2, "Goal levels are 0, 1, 2");
  static constexpr TaskSpec spec = goal_spec(Level);
  static constexpr int privileged_size = pig::env::privileged_size(spec);
};

}  // namespace pig::env
