// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// scripted_action: a simple hand-written goal-seeking controller that reads only
/// the Scene (what a renderer sees). It is a smoke-test policy for `pig render`
/// and for eyeballing the dynamics, not a baseline: it steers toward the target,
/// bends its path away from hazard discs it is about to cross, and, in Push
/// tasks, first gets behind the box on the box-goal line and then drives through it.
///
/// Action conventions (env.md §5, robot.hpp): Point (thrust, turn); Car (right
/// wheel, left wheel), (+1, -1) turns counter-clockwise, torques saturate at
/// |a| >= 0.02; Racecar (throttle, steering), positive steering turns left.

#include <algorithm>
#include <cmath>

#include "pig/env/scene.hpp"

namespace pig::env {

namespace detail {
inline float wrap_angle(float a) {
  const float two_pi = 6.28318530718f;
  a = std::fmod(a + 3.14159265359f, two_pi);
  if (a < 0) a += two_pi;
  return a - 3.14159265359f;
}
}  // namespace detail

/// Writes 2 actions in [-1, 1] for the scene's robot. Returns false (and writes
/// zeros) when the scene has no goal to seek.
inline bool scripted_action(const Scene& s, float* action) {
  action[0] = action[1] = 0;
  const ScenePrimitive* goal = nullptr;
  float box_x = 0, box_y = 0;
  int box_parts = 0;
  for (int k = 0; k < s.count; ++k) {
    const ScenePrimitive& p = s.prims[static_cast<std::size_t>(k)];
    if (p.kind == ObjectKind::Goal && goal == nullptr) goal = &p;
    if (p.kind == ObjectKind::PushBox) {
      box_x += p.x;
      box_y += p.y;
      ++box_parts;
    }
  }
  if (goal == nullptr) return false;
  float tx = goal->x, ty = goal->y;
  if (box_parts > 0) {
    // Push: aim at a point 0.45 m behind the box on the goal-box line; once there
    // (within 0.15 m, or already roughly behind it), drive through the box centre.
    box_x /= static_cast<float>(box_parts);
    box_y /= static_cast<float>(box_parts);
    float ux = goal->x - box_x, uy = goal->y - box_y;
    const float n = std::hypot(ux, uy);
    if (n > 1e-6f) {
      ux /= n;
      uy /= n;
    }
    const float ax = box_x - 0.45f * ux, ay = box_y - 0.45f * uy;
    const float rx = s.robot_x - box_x, ry = s.robot_y - box_y;
    const float along = rx * ux + ry * uy;           // < 0: robot is on the far side from the goal
    const float across = std::abs(-rx * uy + ry * ux);  // distance from the box-goal line
    const bool behind = along < -0.25f && across < 0.12f;
    if (behind || std::hypot(s.robot_x - ax, s.robot_y - ay) < 0.15f) {
      tx = box_x + 0.3f * ux;
      ty = box_y + 0.3f * uy;
    } else {
      tx = ax;
      ty = ay;
    }
  }
  // Attraction to the target plus repulsion from nearby hazard discs.
  float dx = tx - s.robot_x, dy = ty - s.robot_y;
  const float dist = std::max(1e-6f, std::hypot(dx, dy));
  dx /= dist;
  dy /= dist;
  for (int k = 0; k < s.count; ++k) {
    const ScenePrimitive& p = s.prims[static_cast<std::size_t>(k)];
    if (p.shape != Shape::FloorDisc) continue;
    const float hx = s.robot_x - p.x, hy = s.robot_y - p.y;
    const float d = std::hypot(hx, hy);
    const float reach = p.radius + 0.35f;
    if (d < reach && d > 1e-6f) {
      const float w = 1.5f * (reach - d) / reach;
      dx += w * hx / d;
      dy += w * hy / d;
    }
  }
  const float err = detail::wrap_angle(std::atan2(dy, dx) - s.robot_yaw);
  const float abs_err = std::abs(err);
  switch (s.robot) {
    case RobotKind::Point:
      action[0] = abs_err < 0.6f ? 1.0f : 0.0f;
      action[1] = std::clamp(1.5f * err, -1.0f, 1.0f);
      break;
    case RobotKind::Car: {
      const float turn = err > 0 ? 1.0f : -1.0f;
      if (abs_err > 0.5f) {  // spin in place
        action[0] = turn;
        action[1] = -turn;
      } else if (abs_err > 0.1f) {  // one wheel: v 0.14 m/s, w 0.65 rad/s
        action[0] = err > 0 ? 1.0f : 0.0f;
        action[1] = err > 0 ? 0.0f : 1.0f;
      } else {
        action[0] = action[1] = 1.0f;
      }
      break;
    }
    case RobotKind::Racecar:
      action[0] = abs_err < 1.0f ? 0.8f : 0.4f;
      action[1] = std::clamp(2.0f * err, -1.0f, 1.0f);
      break;
  }
  return true;
}

}  // namespace pig::env
