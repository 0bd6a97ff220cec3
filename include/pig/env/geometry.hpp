// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Small plane-geometry helpers shared by the env headers: 2D vectors, poses,
/// world-to-ego transforms and the piecewise-linear table lookups that encode
/// the measured robot responses of env.md §5.

#include <array>
#include <cmath>
#include <cstddef>

namespace pig::env {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kTwoPi = 2.0f * kPi;

/// A point or vector in the plane, metres (or m/s for velocities).
struct Vec2 {
  float x = 0, y = 0;
};

/// A planar pose: position of the body origin (m) and yaw (rad, CCW from +x).
struct Pose {
  float x = 0, y = 0, yaw = 0;
};

inline float norm(Vec2 v) { return std::sqrt(v.x * v.x + v.y * v.y); }
inline float distance(Vec2 a, Vec2 b) { return norm(Vec2{a.x - b.x, a.y - b.y}); }

/// Expresses the world vector v in a frame rotated by `yaw` (R(-yaw) v).
inline Vec2 rotate_into(float yaw, Vec2 v) {
  const float c = std::cos(yaw), s = std::sin(yaw);
  return Vec2{c * v.x + s * v.y, -s * v.x + c * v.y};
}

/// The world point p in the ego frame of `pose` (+x forward, +y left), metres.
inline Vec2 to_ego(const Pose& pose, Vec2 p) { return rotate_into(pose.yaw, Vec2{p.x - pose.x, p.y - pose.y}); }

/// Piecewise-linear interpolation of ys over increasing xs, held constant
/// beyond the ends.
template <std::size_t N>
float interp(const std::array<float, N>& xs, const std::array<float, N>& ys, float x) {
  if (x <= xs[0]) return ys[0];
  for (std::size_t i = 1; i < N; ++i) {
    if (x <= xs[i]) {
      const float t = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
      return ys[i - 1] + t * (ys[i] - ys[i - 1]);
    }
  }
  return ys[N - 1];
}

/// Odd-symmetric interpolation: the table covers x >= 0 and f(-x) = -f(x).
template <std::size_t N>
float interp_odd(const std::array<float, N>& xs, const std::array<float, N>& ys, float x) {
  const float v = interp(xs, ys, std::abs(x));
  return x < 0 ? -v : v;
}

inline float clampf(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }

}  // namespace pig::env
