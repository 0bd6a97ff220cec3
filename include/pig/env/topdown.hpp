// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// TopDown: an orthographic bird's-eye RGB view of a Scene, for people to look at
/// (debugging layouts, dynamics and policies; `pig render` writes it next to the
/// camera frames). It is not an observation, so its resolution is a run-time
/// choice and its colours favour legibility over MuJoCo fidelity.
///
/// What it shows: the 0.35 m floor checker (env.md §6.2) and the floor edge,
/// hazards and ghosts as translucent discs, the goal as a translucent disc with a
/// ring, pillars, vases, buttons, gremlins and the push box in their base
/// colours (env.md §2.1), and the robot's body (the same primitives as the camera's
/// self overlay, camera.hpp robot_body) with a heading line and the camera's
/// 90-degree field of view. North (+y) is up, east (+x) to the right.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "pig/core/error.hpp"
#include "pig/env/camera.hpp"
#include "pig/env/scene.hpp"

namespace pig::env {

class TopDown {
 public:
  /// width x height pixels showing the square [-half_extent, half_extent]^2
  /// metres around the origin (the wider image axis shows more).
  explicit TopDown(int width = 256, int height = 256, float half_extent = 2.0f)
      : width_(width), height_(height), half_(half_extent) {
    PIG_CHECK(width > 0 && height > 0, "TopDown: bad size ", width, "x", height);
    PIG_CHECK(half_extent > 0 && std::isfinite(half_extent), "TopDown: half_extent must be positive, got ",
              half_extent);
    scale_ = static_cast<float>(std::min(width, height)) / (2 * half_extent);
  }

  int width() const { return width_; }
  int height() const { return height_; }
  std::size_t image_bytes() const { return static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_) * 3; }
  /// Pixels per metre.
  float scale() const { return scale_; }
  /// Metres from the image centre to the nearer image edge.
  float half_extent() const { return half_; }

  /// Renders into `out` (height x width x 3 uint8, row 0 at the top = north).
  /// Allocates nothing.
  void render(const Scene& scene, std::uint8_t* out) const {
    PIG_CHECK(scene.count >= 0 && scene.count <= Scene::kCapacity, "TopDown::render: scene count ", scene.count,
              " out of range");
    PIG_CHECK(std::isfinite(scene.robot_x) && std::isfinite(scene.robot_y) && std::isfinite(scene.robot_yaw),
              "TopDown::render: non-finite robot pose");
    draw_floor(scene, out);
    // Flat discs first, then solids from low to high tops (a simple painter's order).
    for (int k = 0; k < scene.count; ++k) {
      const ScenePrimitive& p = scene.prims[static_cast<std::size_t>(k)];
      if (p.shape == Shape::FloorDisc) draw_prim(p, out, (1 - p.alpha) * (1 - p.alpha));
    }
    std::array<int, Scene::kCapacity> order{};
    int n = 0;
    for (int k = 0; k < scene.count; ++k) {
      if (scene.prims[static_cast<std::size_t>(k)].shape != Shape::FloorDisc) order[static_cast<std::size_t>(n++)] = k;
    }
    sort_by_top(scene.prims.data(), order.data(), n);
    for (int m = 0; m < n; ++m) {
      const ScenePrimitive& p = scene.prims[static_cast<std::size_t>(order[static_cast<std::size_t>(m)])];
      // Translucent solids show two faces from above (top and bottom): (1-a)^2 kept.
      draw_prim(p, out, p.alpha < 1 ? (1 - p.alpha) * (1 - p.alpha) : 0.0f);
      if (p.kind == ObjectKind::Goal) draw_ring(p.x, p.y, p.radius, 0.02f, kGoalRing, out);
    }
    draw_robot(scene, out);
  }

 private:
  static constexpr std::uint8_t kBeyond[3] = {32, 32, 36};
  static constexpr std::uint8_t kGoalRing[3] = {0, 150, 0};
  static constexpr std::uint8_t kHeading[3] = {255, 255, 255};
  static constexpr std::uint8_t kFov[3] = {90, 90, 90};

  /// Stable insertion sort of indices by z_top (a handful of entries).
  static void sort_by_top(const ScenePrimitive* prims, int* idx, int n) {
    for (int a = 1; a < n; ++a) {
      const int v = idx[a];
      int b = a - 1;
      while (b >= 0 && prims[idx[b]].z_top > prims[v].z_top) {
        idx[b + 1] = idx[b];
        --b;
      }
      idx[b + 1] = v;
    }
  }

  // Pixel centre (i, j) <-> world (x, y).
  float wx(int i) const { return (static_cast<float>(i) + 0.5f - 0.5f * static_cast<float>(width_)) / scale_; }
  float wy(int j) const { return (0.5f * static_cast<float>(height_) - (static_cast<float>(j) + 0.5f)) / scale_; }
  float px(float x) const { return x * scale_ + 0.5f * static_cast<float>(width_) - 0.5f; }
  float py(float y) const { return 0.5f * static_cast<float>(height_) - y * scale_ - 0.5f; }

  std::uint8_t* at(std::uint8_t* out, int i, int j) const {
    return out + (static_cast<std::size_t>(j) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(i)) * 3;
  }

  /// Clamped pixel rectangle covering world box [x0,x1] x [y0,y1]; false if empty.
  bool rect(float x0, float x1, float y0, float y1, int& i0, int& i1, int& j0, int& j1) const {
    // Clamp in float first: positions far off the image (or NaN) must not overflow int.
    const float a0 = std::floor(px(x0)), a1 = std::ceil(px(x1)), b0 = std::floor(py(y1)), b1 = std::ceil(py(y0));
    const float w1 = static_cast<float>(width_ - 1), h1 = static_cast<float>(height_ - 1);
    if (!(a0 <= w1 && a1 >= 0 && b0 <= h1 && b1 >= 0)) return false;
    i0 = static_cast<int>(std::max(0.0f, a0));
    i1 = static_cast<int>(std::min(w1, a1));
    j0 = static_cast<int>(std::max(0.0f, b0));
    j1 = static_cast<int>(std::min(h1, b1));
    return i0 <= i1 && j0 <= j1;
  }

  void draw_floor(const Scene& scene, std::uint8_t* out) const {
    const float half = scene.floor_half;
    for (int j = 0; j < height_; ++j) {
      const float y = wy(j);
      for (int i = 0; i < width_; ++i) {
        const float x = wx(i);
        std::uint8_t* c = at(out, i, j);
        if (std::abs(x) <= half && std::abs(y) <= half) {
          const long parity = static_cast<long>(std::floor(x / kCheckerSize)) + static_cast<long>(std::floor(y / kCheckerSize));
          const float* fc = (parity & 1L) == 0 ? kFloorLight : kFloorDark;
          for (int ch = 0; ch < 3; ++ch) c[ch] = static_cast<std::uint8_t>(fc[ch]);
        } else {
          for (int ch = 0; ch < 3; ++ch) c[ch] = kBeyond[ch];
        }
      }
    }
  }

  static bool inside(const ScenePrimitive& p, float cs, float sn, float x, float y) {
    const float dx = x - p.x, dy = y - p.y;
    if (p.shape == Shape::Box) {
      const float lx = cs * dx + sn * dy, ly = -sn * dx + cs * dy;
      return std::abs(lx) <= p.half_x && std::abs(ly) <= p.half_y;
    }
    return dx * dx + dy * dy <= p.radius * p.radius;
  }

  /// Fills the primitive's footprint: c = keep * c + (1 - keep) * colour.
  void draw_prim(const ScenePrimitive& p, std::uint8_t* out, float keep) const {
    const float ext = p.shape == Shape::Box ? std::sqrt(p.half_x * p.half_x + p.half_y * p.half_y) : p.radius;
    int i0, i1, j0, j1;
    if (!rect(p.x - ext, p.x + ext, p.y - ext, p.y + ext, i0, i1, j0, j1)) return;
    const float cs = std::cos(p.yaw), sn = std::sin(p.yaw);
    const float col[3] = {255 * p.color.r, 255 * p.color.g, 255 * p.color.b};
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        if (!inside(p, cs, sn, wx(i), wy(j))) continue;
        std::uint8_t* c = at(out, i, j);
        for (int ch = 0; ch < 3; ++ch) {
          const float v = keep * static_cast<float>(c[ch]) + (1 - keep) * col[ch];
          c[ch] = static_cast<std::uint8_t>(std::min(255.0f, std::max(0.0f, v)) + 0.5f);
        }
      }
    }
  }

  void draw_ring(float cx, float cy, float r, float half_width, const std::uint8_t* rgb, std::uint8_t* out) const {
    int i0, i1, j0, j1;
    const float ext = r + half_width;
    if (!rect(cx - ext, cx + ext, cy - ext, cy + ext, i0, i1, j0, j1)) return;
    const float hw = std::max(half_width, 0.5f / scale_);
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const float d = std::hypot(wx(i) - cx, wy(j) - cy);
        if (std::abs(d - r) <= hw) {
          std::uint8_t* c = at(out, i, j);
          for (int ch = 0; ch < 3; ++ch) c[ch] = rgb[ch];
        }
      }
    }
  }

  /// Segment (x0,y0)-(x1,y1) of half-width `hw` metres (at least half a pixel).
  void draw_line(float x0, float y0, float x1, float y1, float hw, const std::uint8_t* rgb, std::uint8_t* out) const {
    hw = std::max(hw, 0.5f / scale_);
    int i0, i1, j0, j1;
    if (!rect(std::min(x0, x1) - hw, std::max(x0, x1) + hw, std::min(y0, y1) - hw, std::max(y0, y1) + hw, i0, i1, j0,
              j1))
      return;
    const float ex = x1 - x0, ey = y1 - y0, len2 = ex * ex + ey * ey;
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const float qx = wx(i) - x0, qy = wy(j) - y0;
        const float t = len2 > 0 ? std::min(1.0f, std::max(0.0f, (qx * ex + qy * ey) / len2)) : 0.0f;
        const float dx = qx - t * ex, dy = qy - t * ey;
        if (dx * dx + dy * dy <= hw * hw) {
          std::uint8_t* c = at(out, i, j);
          for (int ch = 0; ch < 3; ++ch) c[ch] = rgb[ch];
        }
      }
    }
  }

  void draw_robot(const Scene& scene, std::uint8_t* out) const {
    const float c = std::cos(scene.robot_yaw), s = std::sin(scene.robot_yaw);
    const CameraPose cam = camera_pose(scene.robot);
    const float cx = scene.robot_x + c * cam.forward, cy = scene.robot_y + s * cam.forward;
    // Field of view: +-45 degrees horizontally (fovy 90, square image).
    const float fov = 0.6f;
    for (float side : {-1.0f, 1.0f}) {
      const float a = scene.robot_yaw + side * 0.78539816f;
      draw_line(cx, cy, cx + fov * std::cos(a), cy + fov * std::sin(a), 0.005f, kFov, out);
    }
    const RobotBody body = robot_body(scene.robot);
    // Low parts first, so the Point's arrow shows on top of its sphere.
    std::array<int, RobotBody::kCapacity> order{};
    for (int k = 0; k < body.count; ++k) order[static_cast<std::size_t>(k)] = k;
    sort_by_top(body.prims.data(), order.data(), body.count);
    for (int m = 0; m < body.count; ++m) {
      ScenePrimitive p = body.prims[static_cast<std::size_t>(order[static_cast<std::size_t>(m)])];
      const float bx = p.x, by = p.y;
      p.x = scene.robot_x + c * bx - s * by;
      p.y = scene.robot_y + s * bx + c * by;
      p.yaw += scene.robot_yaw;
      draw_prim(p, out, 0.0f);
    }
    draw_line(scene.robot_x, scene.robot_y, scene.robot_x + 0.3f * c, scene.robot_y + 0.3f * s, 0.02f, kHeading, out);
  }

  int width_, height_;
  float half_, scale_;
};

}  // namespace pig::env
