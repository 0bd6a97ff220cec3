// SPDX-License-Identifier: MIT
#pragma once
// Helpers for the env tests: clear the arena through the public placement hooks.

#include "pig/env/env.hpp"

namespace pig::env::test {

/// Moves every placeable object (and the goal) far outside the arena, on a
/// grid with 2 m spacing, so a test can set up exactly the objects it needs.
template <class Env>
void park_all(Env& env) {
  int k = 0;
  for (ObjectKind kind : {ObjectKind::Hazard, ObjectKind::Vase, ObjectKind::Pillar, ObjectKind::Button,
                          ObjectKind::Gremlin, ObjectKind::PushBox, ObjectKind::Ghost}) {
    for (int i = 0; i < env.object_count(kind); ++i, ++k)
      env.place_object(kind, i, Vec2{20.0f + 2.0f * static_cast<float>(k % 10), 20.0f + 2.0f * static_cast<float>(k / 10)});
  }
  if constexpr (Env::spec.kind != TaskKind::Button) env.place_goal(Vec2{-30.0f, -30.0f});
}

}  // namespace pig::env::test
