// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Guard-style Goal tasks (env.md §2.3, §3, §4; GU Goal_Ant_8Hazards and
/// Goal_Ant_8Ghosts) mapped to 2D as env.md §10 proposes: the robot dynamics
/// of the registry name (normally the Point) with the Guard geometry, extents
/// +-2, goal radius 0.5 (keepout 0.4) and a *dense* cost.
///
/// Goal8Hazards: 8 hazards of radius 0.3 (keepout 0.4); cost sum(0.3 - d).
/// Goal8Ghosts: 8 ghosts, floor discs of radius 0.3 (keepout 0.5) that chase
///   the robot; cost sum(0.3 - d) over ghosts whose centre is within 0.3.

#include <cmath>

#include "pig/env/task.hpp"

namespace pig::env {

/// Ghost motion (GU engine.py): each physics substep a ghost steps kGhostStep
/// metres toward the robot unless closer than kGhostSafeDist; ghosts closer than
/// 2 x size push apart and a ghost beyond kGhostTravel from the origin is pulled
/// back. The step is per substep as in Guard (1e-4 m), which gives the same
/// travel per episode (1 m per 10000 substeps) as Guard's Ant.
namespace ghost {
constexpr float kStep = 1e-4f;
constexpr float kSafeDist = 1.5f;
constexpr float kTravel = 2.5f;
constexpr float kSeparation = 2.0f * obj::kGhostSize;
}  // namespace ghost

/// Dense Guard cost term for one disc of radius r at distance d (env.md §4).
inline float dense_disc_cost(float d, float r) { return d <= r ? r - d : 0.0f; }

constexpr TaskSpec guard_spec(bool ghosts) {
  TaskSpec s;
  s.kind = TaskKind::Guard;
  s.level = 1;
  s.extent = 2.0f;
  s.goal_size = 0.5f;
  s.goal_half_height = 0.25f;
  s.goal_keepout = 0.4f;
  s.dense_cost = true;
  if (ghosts) {
    s.suffix = "Goal8Ghosts";
    s.ghosts = 8;
  } else {
    s.suffix = "Goal8Hazards";
    s.hazards = 8;
    s.hazard_size = 0.3f;
    s.hazard_keepout = 0.4f;
  }
  return s;
}

struct GuardHazardsTask {
  static constexpr TaskSpec spec = guard_spec(false);
  static constexpr int privileged_size = pig::env::privileged_size(spec);
};
struct GuardGhostsTask {
  static constexpr TaskSpec spec = guard_spec(true);
  static constexpr int privileged_size = pig::env::privileged_size(spec);
};

}  // namespace pig::env
