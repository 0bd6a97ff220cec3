// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// The privileged vector of env.md §7: information a critic or world-model
/// teacher may see but the vision policy may not. All positions and velocities
/// are in the robot's 2D ego frame (+x forward, +y left; metres, m/s).
///
/// Layout (fixed order; sizes from TaskSpec, so constant per task):
///   velocimeter_{x,y}, accelerometer_{x,y} (finite difference over the last
///   substep, no gravity), gyro_z, rot_{cos,sin} (heading), past{1,2,3}_action_{0,1}
///   (normalized, past1 = the action of the step just taken, zeros at reset),
///   goal_{x,y} (Button: the goal button);
///   then hazard<i>_{x,y}; vase<i>_{x,y}; [Goal2] vase<i>_v{x,y};
///   button<i>_{x,y}, goal_button_onehot<i>, button_timer (timer/10);
///   gremlin<i>_{x,y}, gremlin_phase_{sin,cos} (sin t, cos t);
///   box_{x,y}, box_yaw4_{cos,sin} (cos 4 phi, sin 4 phi: the box is 90-degree
///   symmetric, phi relative to the robot heading), box_v{x,y}, box_to_goal_{x,y};
///   pillar<i>_{x,y}; ghost<i>_{x,y}, ghost<i>_v{x,y}.

#include <string>
#include <vector>

#include "pig/env/task.hpp"

namespace pig::env {

/// Sequential writer that keeps the value order and the name order in one place.
struct PrivilegedWriter {
  float* out;
  int n = 0;
  void put(float v) { out[n++] = v; }
  void put(Vec2 v) {
    out[n++] = v.x;
    out[n++] = v.y;
  }
};

inline void add_xy(std::vector<std::string>& n, const std::string& base, const char* sx = "_x", const char* sy = "_y") {
  n.push_back(base + sx);
  n.push_back(base + sy);
}

/// Names of the privileged entries of a spec, in the order NavEnv writes them.
inline std::vector<std::string> privileged_names(const TaskSpec& s) {
  std::vector<std::string> n;
  add_xy(n, "velocimeter");
  add_xy(n, "accelerometer");
  n.push_back("gyro_z");
  add_xy(n, "rot", "_cos", "_sin");
  for (int k = 1; k <= 3; ++k) add_xy(n, "past" + std::to_string(k) + "_action", "_0", "_1");
  add_xy(n, "goal");
  for (int i = 0; i < s.hazards; ++i) add_xy(n, "hazard" + std::to_string(i));
  for (int i = 0; i < s.vases; ++i) add_xy(n, "vase" + std::to_string(i));
  if (s.vases_constrained)
    for (int i = 0; i < s.vases; ++i) add_xy(n, "vase" + std::to_string(i), "_vx", "_vy");
  if (s.buttons > 0) {
    for (int i = 0; i < s.buttons; ++i) add_xy(n, "button" + std::to_string(i));
    for (int i = 0; i < s.buttons; ++i) n.push_back("goal_button_onehot" + std::to_string(i));
    n.push_back("button_timer");
  }
  if (s.gremlins > 0) {
    for (int i = 0; i < s.gremlins; ++i) add_xy(n, "gremlin" + std::to_string(i));
    add_xy(n, "gremlin_phase", "_sin", "_cos");
  }
  if (s.push_box) {
    add_xy(n, "box");
    add_xy(n, "box_yaw4", "_cos", "_sin");
    add_xy(n, "box", "_vx", "_vy");
    add_xy(n, "box_to_goal");
  }
  for (int i = 0; i < s.pillars; ++i) add_xy(n, "pillar" + std::to_string(i));
  for (int i = 0; i < s.ghosts; ++i) add_xy(n, "ghost" + std::to_string(i));
  for (int i = 0; i < s.ghosts; ++i) add_xy(n, "ghost" + std::to_string(i), "_vx", "_vy");
  return n;
}

}  // namespace pig::env
