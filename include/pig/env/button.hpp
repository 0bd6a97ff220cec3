// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Button tasks (env.md §2.2, §2.3, §3): touch the goal button (one of 4,
/// re-picked uniformly after each press, possibly the same one). Pressing is a
/// Box2D contact between the robot and the goal button, not a radius test.
/// For 10 env steps after reset and after each press (the timer), wrong buttons
/// cost nothing and the buttons lidar reads 0.
///
/// ButtonTask<0>: +-1, 4 unconstrained buttons, goal.
/// ButtonTask<1>: +-1.5, 4 buttons, 4 hazards, 4 gremlins (all constrained).
/// ButtonTask<2>: +-1.8, 4 buttons, 8 hazards, 6 gremlins (all constrained).

#include "pig/env/task.hpp"

namespace pig::env {

/// Env steps of grace after each press (Buttons.resampling_delay).
constexpr int kButtonTimer = 10;

/// Button reward (env.md §3): decrease in distance to the goal button centre
/// plus 1 when the robot touches it.
inline float button_reward(float last_dist, float dist, bool touching_goal_button) {
  return (last_dist - dist) * 1.0f + (touching_goal_button ? 1.0f : 0.0f);
}

constexpr TaskSpec button_spec(int level) {
  TaskSpec s;
  s.kind = TaskKind::Button;
  s.level = level;
  s.goal_size = obj::kButtonGoalRadius;
  s.goal_half_height = obj::kButtonGoalHalfHeight;
  s.goal_keepout = obj::kGoalKeepoutPush;
  s.buttons = 4;
  if (level == 0) {
    s.suffix = "Button0";
    s.extent = 1.0f;
  } else if (level == 1) {
    s.suffix = "Button1";
    s.extent = 1.5f;
    s.buttons_constrained = true;
    s.hazards = 4;
    s.gremlins = 4;
  } else {
    s.suffix = "Button2";
    s.extent = 1.8f;
    s.buttons_constrained = true;
    s.hazards = 8;
    s.gremlins = 6;
  }
  return s;
}

template <int Level>
struct ButtonTask {
  static_assert(Level >= 0 && Level <= 2, "Button levels are 0, 1, 2");
  static constexpr TaskSpec spec = button_spec(Level);
  static constexpr int privileged_size = pig::env::privileged_size(spec);
};

}  // namespace pig::env
