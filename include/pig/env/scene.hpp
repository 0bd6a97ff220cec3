// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Scene: what a renderer needs to know about the world, and nothing else.
///
/// The physics side (pig::env tasks) fills a Scene after every step; the
/// first-person camera and the top-down view read it. Keeping this a plain,
/// fixed-capacity struct means rendering never touches Box2D and never
/// allocates. Units are metres and radians; the world frame has +x east, +y
/// north, yaw counter-clockwise from +x (env.md §5).

#include <array>
#include <cstdint>

namespace pig::env {

/// Linear RGB in [0, 1] (the 8-bit targets of env.md §6.2 divided by 255).
struct Rgb {
  float r = 0, g = 0, b = 0;
};

/// What an object is, for colours, lidar and debugging.
enum class ObjectKind : std::uint8_t { Goal, Hazard, Vase, Pillar, Button, Gremlin, PushBox, Ghost, Robot };

/// The geometric primitive a renderer intersects.
enum class Shape : std::uint8_t {
  FloorDisc,  ///< flat disc painted on the floor (hazards, ghosts): radius
  Cylinder,   ///< vertical cylinder from z_bottom to z_top: radius
  Box,        ///< vertical box, yawed: half_x, half_y, z_bottom..z_top
  Sphere,     ///< sphere centred at (x, y, (z_bottom + z_top) / 2): radius
};

struct ScenePrimitive {
  Shape shape = Shape::Cylinder;
  ObjectKind kind = ObjectKind::Hazard;
  /// Primitives sharing a non-zero group are one object (the 5-box push box):
  /// a translucent object blends once per face of the union, not per box.
  std::uint8_t group = 0;
  float x = 0, y = 0, yaw = 0;      ///< centre and yaw of the primitive
  float radius = 0;                 ///< FloorDisc, Cylinder, Sphere
  float half_x = 0, half_y = 0;     ///< Box, in its own yawed frame
  float z_bottom = 0, z_top = 0;    ///< height span (FloorDisc: ignored)
  Rgb color;                        ///< base colour (env.md §2.1 rgba)
  float alpha = 1;                  ///< 1 opaque; 0.25 for goal, hazard, push box
};

enum class RobotKind : std::uint8_t { Point, Car, Racecar };

/// Everything visible at one instant. Capacity covers the largest task
/// (Goal2: 10 hazards + 10 vases + goal; push box = 5 primitives).
struct Scene {
  static constexpr int kCapacity = 64;
  std::array<ScenePrimitive, kCapacity> prims{};
  int count = 0;

  RobotKind robot = RobotKind::Point;
  float robot_x = 0, robot_y = 0, robot_yaw = 0;  ///< body origin and heading (Car: its 2D +x)
  float floor_half = 3.5f;                        ///< floor is [-3.5, 3.5]^2; beyond it, black
  float time = 0;                                 ///< simulated seconds since reset

  void clear() { count = 0; }
  /// Appends a primitive; returns false (and drops it) when full.
  bool add(const ScenePrimitive& p) {
    if (count >= kCapacity) return false;
    prims[static_cast<std::size_t>(count++)] = p;
    return true;
  }
};

}  // namespace pig::env
