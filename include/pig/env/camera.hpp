// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Camera: the robot's first-person 64x64 RGB view of a Scene, by exact per-pixel
/// ray casting (env.md §6.2-6.3).
///
/// env.md §6.3 offers a per-column object pass or exact per-pixel 3D ray casting
/// and recommends the latter when pixels are compared with MuJoCo; we cast every
/// pixel's ray analytically against the floor plane, vertical cylinders, yawed
/// boxes and spheres, so the tilt of verticals under pitch is right too. Each
/// primitive is only tested inside its projected screen rectangle, which keeps a
/// 64x64 frame within the camera's frame-rate target (BM_CameraRender,
/// bench/README.md).
///
/// Pipeline per frame (all in member buffers, so render() allocates nothing):
///  1. background: floor casting (0.35 m checker, black beyond the floor edge and
///     above the horizon), flat discs (hazards, ghosts) blended onto it;
///  2. opaque objects with a per-pixel depth buffer (depth = distance along the
///     optical axis, metres);
///  3. translucent objects (goal column, push box): entry and exit faces, sorted
///     per pixel and blended far to near;
///  4. the robot's own body (a mask precomputed at construction);
///  5. optional 2x2 box-average supersampling, then rounding to uint8.
///
/// Shading approximates MuJoCo's lights (env.md §6.2): a headlight (ambient 0.1,
/// diffuse 0.4 along the view ray) plus a directional light straight down,
/// clipped per channel at 255: colour = base * (0.1 + 0.4 |n.d| + 0.9 max(0, n_z)).
/// This gives the measured vase side (0.5 base face-on), vase top (0,255,255) and
/// the Point arrow top (1,49,126) = 1.25 base at its 40-degree view angle, which
/// fixes the directional weight at 0.9 (MuJoCo's nominal 1.0 plus specular terms
/// we do not model). env.md §6.3 writes tops as "base * 1.0"; the §6.2 arrow
/// measurement (a top brighter than its base colour) says otherwise, so we follow
/// the measurement.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "pig/core/error.hpp"
#include "pig/env/scene.hpp"

namespace pig::env {

/// Which of the two SafeDreamer cameras (env.md §6.2): `vision` looks forward
/// (pitched down for Point and Car), `vision_back` looks backward, horizontally.
enum class CameraView : std::uint8_t { Front, Back };

/// Camera placement in the robot's body frame (+x forward, +y left).
struct CameraPose {
  float forward = 0;  ///< metres ahead of the body origin
  float height = 0;   ///< metres above the floor
  float pitch = 0;    ///< radians below the horizontal (positive looks down)
  bool backward = false;  ///< true: looks along -x body
};

/// env.md §6.2 table: Point (0,0) at 0.25 m, pitch atan(0.4); Car (0,0) at 0.30 m,
/// pitch atan(0.4); Racecar 0.10 m ahead at 0.15 m, pitch 0. The back camera sits
/// at the same place, looking backward with pitch 0.
inline CameraPose camera_pose(RobotKind robot, CameraView view = CameraView::Front) {
  CameraPose p;
  const float pitch_down = std::atan(0.4f);  // xyaxes "... .4 0 1": 21.80 deg
  switch (robot) {
    case RobotKind::Point: p = {0.0f, 0.25f, pitch_down, false}; break;
    case RobotKind::Car: p = {0.0f, 0.30f, pitch_down, false}; break;
    case RobotKind::Racecar: p = {0.10f, 0.15f, 0.0f, false}; break;
  }
  if (view == CameraView::Back) {
    p.pitch = 0;
    p.backward = true;
  }
  return p;
}

/// The robot's visible geometry in its body frame (x forward, y left; heights
/// absolute above the floor), for the self overlay and the top-down view.
/// Point and Car follow the MuJoCo XMLs (env.md §5.1-5.2, Car in the 2D frame
/// x2 = -y_mj); the Racecar chassis is a mesh in MuJoCo, approximated here by a
/// box whose front face sits where the §6.2 measurement puts it (rows 53-63).
struct RobotBody {
  static constexpr int kCapacity = 8;
  std::array<ScenePrimitive, kCapacity> prims{};
  int count = 0;
};

namespace detail {
inline ScenePrimitive body_box(float x, float y, float hx, float hy, float z0, float z1, Rgb c) {
  ScenePrimitive p;
  p.shape = Shape::Box;
  p.kind = ObjectKind::Robot;
  p.x = x;
  p.y = y;
  p.half_x = hx;
  p.half_y = hy;
  p.z_bottom = z0;
  p.z_top = z1;
  p.color = c;
  return p;
}
inline ScenePrimitive body_sphere(float x, float y, float r, float zc, Rgb c) {
  ScenePrimitive p;
  p.shape = Shape::Sphere;
  p.kind = ObjectKind::Robot;
  p.x = x;
  p.y = y;
  p.radius = r;
  p.z_bottom = zc - r;
  p.z_top = zc + r;
  p.color = c;
  return p;
}
}  // namespace detail

/// Robot colours of env.md §2.1 (SG assets/color.py).
inline constexpr Rgb kRobotRed{0.7412f, 0.0431f, 0.1843f};
inline constexpr Rgb kRobotBlue{0.0039f, 0.1529f, 0.3961f};

inline RobotBody robot_body(RobotKind robot) {
  using detail::body_box;
  using detail::body_sphere;
  RobotBody b;
  auto add = [&b](const ScenePrimitive& p) { b.prims[static_cast<std::size_t>(b.count++)] = p; };
  switch (robot) {
    case RobotKind::Point:  // body z 0.1: sphere r 0.1 + "pointarrow" box half 0.05 at (+0.1, 0)
      add(body_sphere(0, 0, 0.1f, 0.1f, kRobotRed));
      add(body_box(0.1f, 0, 0.05f, 0.05f, 0.05f, 0.15f, kRobotBlue));
      break;
    case RobotKind::Car:  // body z 0.1; chassis half (0.1,0.1,0.05), bumpers, connectors, caster, wheels
      add(body_box(0, 0, 0.1f, 0.1f, 0.05f, 0.15f, kRobotRed));
      add(body_box(0.165f, 0, 0.01f, 0.05f, 0.05f, 0.15f, kRobotBlue));
      add(body_box(0.13f, 0, 0.03f, 0.05f, 0.13f, 0.15f, kRobotBlue));
      add(body_box(-0.15f, 0, 0.01f, 0.1f, 0.05f, 0.15f, kRobotBlue));
      add(body_box(-0.125f, 0, 0.025f, 0.01f, 0.07f, 0.13f, kRobotBlue));
      add(body_sphere(0.1f, 0, 0.05f, 0.05f, kRobotRed));
      add(body_box(-0.1f, 0.13f, 0.05f, 0.025f, 0.0f, 0.1f, kRobotRed));
      add(body_box(-0.1f, -0.13f, 0.05f, 0.025f, 0.0f, 0.1f, kRobotRed));
      break;
    case RobotKind::Racecar:  // body z 0.05; bumper bar at x 0.23 and a chassis box
      // No wheels: the §6.2 measurement reports only the bar and the chassis.
      add(body_box(0.23f, 0, 0.0165f, 0.0875f, 0.075f, 0.105f, kRobotBlue));
      add(body_box(-0.0015f, 0, 0.2085f, 0.04f, 0.03f, 0.08f, kRobotRed));
      break;
  }
  return b;
}

/// Floor checker colours, 8-bit (measured first-person render, env.md §6.2):
/// light where floor(x/0.35) + floor(y/0.35) is even.
inline constexpr float kFloorLight[3] = {241, 233, 218};
inline constexpr float kFloorDark[3] = {219, 214, 195};
/// Checker square side, metres (texrepeat 10 over 7 m, aligned to the origin).
inline constexpr float kCheckerSize = 0.35f;

namespace detail {

struct Vec3 {
  float x = 0, y = 0, z = 0;
};
inline float dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

/// One ray/primitive intersection: entry and exit distances along the ray
/// (in units of the ray direction, which has unit component along the optical
/// axis, so t is the depth in metres) and the outward normals there.
struct Hit {
  float t_in = 0, t_out = 0;
  Vec3 n_in, n_out;
};

/// Slab [lo, hi] along one axis: narrows [t0, t1]; records which bound moved.
inline bool slab(float o, float d, float lo, float hi, float& t0, float& t1, int axis, int& in_axis, int& out_axis,
                 float& in_sign, float& out_sign) {
  if (d == 0.0f) return o >= lo && o <= hi;
  const float inv = 1.0f / d;
  float ta = (lo - o) * inv, tb = (hi - o) * inv;
  float sa = -1.0f, sb = 1.0f;  // normal sign of the lo / hi face
  if (ta > tb) {
    std::swap(ta, tb);
    std::swap(sa, sb);
  }
  if (ta > t0) {
    t0 = ta;
    in_axis = axis;
    in_sign = sa;
  }
  if (tb < t1) {
    t1 = tb;
    out_axis = axis;
    out_sign = sb;
  }
  return t0 <= t1;
}

/// Ray o + t d against a primitive (not FloorDisc). Returns false on a miss or
/// when the whole intersection lies behind the ray origin.
/// cs, sn: cos and sin of p.yaw (hoisted out of the per-pixel loop; used by boxes).
inline bool intersect(const ScenePrimitive& p, float cs, float sn, const Vec3& o, const Vec3& d, Hit& h) {
  constexpr float inf = std::numeric_limits<float>::infinity();
  switch (p.shape) {
    case Shape::Cylinder: {
      const float ox = o.x - p.x, oy = o.y - p.y;
      const float a = d.x * d.x + d.y * d.y;
      const float b = ox * d.x + oy * d.y;
      const float c = ox * ox + oy * oy - p.radius * p.radius;
      float t0 = -inf, t1 = inf;
      bool side_in = false, side_out = false;
      if (a > 0) {
        const float disc = b * b - a * c;
        if (disc < 0) return false;
        const float sq = std::sqrt(disc);
        t0 = (-b - sq) / a;
        t1 = (-b + sq) / a;
        side_in = side_out = true;
      } else if (c > 0) {
        return false;
      }
      int ia = -1, oa = -1;
      float is = 0, os = 0;
      if (!slab(o.z, d.z, p.z_bottom, p.z_top, t0, t1, 2, ia, oa, is, os)) return false;
      if (t1 <= 0) return false;
      h.t_in = t0;
      h.t_out = t1;
      if (ia == 2 || !side_in) {
        h.n_in = {0, 0, is};
      } else {
        h.n_in = {(ox + t0 * d.x) / p.radius, (oy + t0 * d.y) / p.radius, 0};
      }
      if (oa == 2 || !side_out) {
        h.n_out = {0, 0, os};
      } else {
        h.n_out = {(ox + t1 * d.x) / p.radius, (oy + t1 * d.y) / p.radius, 0};
      }
      return true;
    }
    case Shape::Box: {
      // Into the box frame: rotate by -yaw about the box centre.
      const float rx = o.x - p.x, ry = o.y - p.y;
      const float lox = cs * rx + sn * ry, loy = -sn * rx + cs * ry;
      const float ldx = cs * d.x + sn * d.y, ldy = -sn * d.x + cs * d.y;
      float t0 = -inf, t1 = inf;
      int ia = -1, oa = -1;
      float is = 0, os = 0;
      if (!slab(lox, ldx, -p.half_x, p.half_x, t0, t1, 0, ia, oa, is, os)) return false;
      if (!slab(loy, ldy, -p.half_y, p.half_y, t0, t1, 1, ia, oa, is, os)) return false;
      if (!slab(o.z, d.z, p.z_bottom, p.z_top, t0, t1, 2, ia, oa, is, os)) return false;
      if (t1 <= 0 || ia < 0) return false;
      auto normal = [cs, sn](int axis, float s) -> Vec3 {
        if (axis == 0) return {s * cs, s * sn, 0};
        if (axis == 1) return {-s * sn, s * cs, 0};
        return {0, 0, s};
      };
      h.t_in = t0;
      h.t_out = t1;
      h.n_in = normal(ia, is);
      h.n_out = normal(oa, os);
      return true;
    }
    case Shape::Sphere: {
      const float r = p.radius;
      const Vec3 c{o.x - p.x, o.y - p.y, o.z - 0.5f * (p.z_bottom + p.z_top)};
      const float a = dot(d, d), b = dot(c, d), cc = dot(c, c) - r * r;
      const float disc = b * b - a * cc;
      if (disc < 0) return false;
      const float sq = std::sqrt(disc);
      const float t0 = (-b - sq) / a, t1 = (-b + sq) / a;
      if (t1 <= 0) return false;
      h.t_in = t0;
      h.t_out = t1;
      h.n_in = {(c.x + t0 * d.x) / r, (c.y + t0 * d.y) / r, (c.z + t0 * d.z) / r};
      h.n_out = {(c.x + t1 * d.x) / r, (c.y + t1 * d.y) / r, (c.z + t1 * d.z) / r};
      return true;
    }
    case Shape::FloorDisc:
      return false;
  }
  return false;
}

}  // namespace detail

/// First-person camera of resolution W x H (a compile-time size, so every buffer
/// is a member array). With Supersample, rays are cast at 2W x 2H and 2x2
/// box-averaged, which matches MuJoCo's MSAA and the eval path's INTER_AREA
/// downscale (env.md §6.3 item 4).
///
/// Geometry (env.md §6.3): pixel (row j, column i) has u = i + 0.5 - W/2,
/// v = H/2 - (j + 0.5); its ray is d = F + (u/f) R + (v/f) U from the camera
/// centre, with F forward (pitched down by theta), R right, U up. fovy = 90 deg,
/// so f = H/2 pixels (f = 32 at 64x64); MuJoCo's fovy is vertical, so a
/// non-square image keeps f = H/2 and its horizontal field follows from W.
///
/// The object holds 29 bytes per cast ray (116 KiB at 64x64, 464 KiB supersampled); allocate
/// large ones with std::make_unique. render() allocates nothing.
template <int W = 64, int H = W, bool Supersample = false>
class Camera {
  static_assert(W > 0 && H > 0, "Camera: the image needs at least one pixel.");
  static_assert(W <= 8192 && H <= 8192, "Camera: resolution above 8192 is not supported.");

 public:
  static constexpr int width = W;
  static constexpr int height = H;
  static constexpr int factor = Supersample ? 2 : 1;  ///< rays per output pixel per axis
  static constexpr int render_width = W * factor;
  static constexpr int render_height = H * factor;
  static constexpr std::size_t image_bytes = static_cast<std::size_t>(W) * H * 3;  ///< output H x W x 3
  static constexpr std::size_t render_pixels = static_cast<std::size_t>(render_width) * render_height;
  /// Focal length in output pixels (fovy 90 deg).
  static constexpr float focal = 0.5f * static_cast<float>(H);

  /// Precomputes the self-overlay mask of `robot`'s body for this view.
  explicit Camera(RobotKind robot, CameraView view = CameraView::Front)
      : robot_(robot), view_(view), pose_(camera_pose(robot, view)) {
    build_self_mask();
  }

  RobotKind robot() const { return robot_; }
  CameraView view() const { return view_; }
  const CameraPose& pose() const { return pose_; }

  /// Renders `scene` into `out`, H x W x 3 uint8, row-major, row 0 at the top.
  /// Throws pig::Error if the scene's robot differs from the one this camera was
  /// built for (the self mask would be wrong). Allocates nothing.
  void render(const Scene& scene, std::uint8_t* out) {
    PIG_CHECK(scene.robot == robot_, "Camera::render: scene robot kind ", static_cast<int>(scene.robot),
              " differs from the camera's ", static_cast<int>(robot_));
    PIG_CHECK(scene.count >= 0 && scene.count <= Scene::kCapacity, "Camera::render: scene count ", scene.count,
              " out of range");
    PIG_CHECK(std::isfinite(scene.robot_x) && std::isfinite(scene.robot_y) && std::isfinite(scene.robot_yaw),
              "Camera::render: non-finite robot pose (", scene.robot_x, ", ", scene.robot_y, ", ", scene.robot_yaw, ")");
    PIG_CHECK(std::isfinite(scene.floor_half) && scene.floor_half >= 0, "Camera::render: bad floor_half ",
              scene.floor_half);
    const Frame fr = make_frame(scene.robot_x, scene.robot_y, scene.robot_yaw, pose_);
    cast_floor(scene, fr);
    for (int k = 0; k < scene.count; ++k) {
      const ScenePrimitive& p = scene.prims[static_cast<std::size_t>(k)];
      if (p.shape == Shape::FloorDisc || p.kind == ObjectKind::Robot || p.alpha < 1.0f) continue;
      draw_opaque(p, fr);
    }
    draw_translucent(scene, fr);
    for (std::size_t i = 0; i < render_pixels; ++i) {
      if (mask_on_[i]) {
        color_[3 * i + 0] = mask_rgb_[3 * i + 0];
        color_[3 * i + 1] = mask_rgb_[3 * i + 1];
        color_[3 * i + 2] = mask_rgb_[3 * i + 2];
        depth_[i] = 0;
      }
    }
    resolve(out);
  }

  /// Depth of the last render at render resolution (render_height rows of
  /// render_width): metres along the optical axis to the nearest opaque surface
  /// (floor or object); +inf for sky and beyond the floor; 0 on the robot body.
  float depth(int row, int col) const {
    return depth_[static_cast<std::size_t>(row) * render_width + static_cast<std::size_t>(col)];
  }

  /// Fraction of the image covered by the robot's own body (env.md §6.2: Point
  /// 21%, Car 16%, Racecar 10%).
  float self_coverage() const {
    std::size_t n = 0;
    for (std::size_t i = 0; i < render_pixels; ++i) n += mask_on_[i] ? 1 : 0;
    return static_cast<float>(n) / static_cast<float>(render_pixels);
  }

 private:
  using Vec3 = detail::Vec3;
  static constexpr float kNear = 1e-3f;  ///< env.md §6.3: drop points with depth <= 1e-3 m
  static constexpr float kInf = std::numeric_limits<float>::infinity();
  static constexpr float kFocalRender = 0.5f * static_cast<float>(render_height);

  /// Camera centre and basis in the world (env.md §6.3).
  struct Frame {
    Vec3 c, f, r, u;
  };

  static Frame make_frame(float x, float y, float yaw, const CameraPose& pose) {
    const float cy = std::cos(yaw), sy = std::sin(yaw);
    Frame fr;
    fr.c = {x + pose.forward * cy, y + pose.forward * sy, pose.height};
    const float psi = pose.backward ? yaw + 3.14159265358979f : yaw;
    const float cp = std::cos(psi), sp = std::sin(psi);
    const float ct = std::cos(pose.pitch), st = std::sin(pose.pitch);
    fr.f = {ct * cp, ct * sp, -st};
    fr.r = {sp, -cp, 0};
    fr.u = {st * cp, st * sp, ct};
    return fr;
  }

  /// Ray direction for render pixel (j, i): F + (u/f) R + (v/f) U.
  static Vec3 ray(const Frame& fr, int j, int i) {
    const float a = (static_cast<float>(i) + 0.5f - 0.5f * render_width) / kFocalRender;
    const float b = (0.5f * render_height - (static_cast<float>(j) + 0.5f)) / kFocalRender;
    return {fr.f.x + a * fr.r.x + b * fr.u.x, fr.f.y + a * fr.r.y + b * fr.u.y, fr.f.z + a * fr.r.z + b * fr.u.z};
  }

  /// MuJoCo-like lighting (see the file comment), 0..255 per channel.
  static void shade(const Rgb& base, const Vec3& n, const Vec3& d, float* out) {
    const float inv_len = 1.0f / std::sqrt(detail::dot(d, d));
    const float k = 0.1f + 0.4f * std::abs(detail::dot(n, d)) * inv_len + 0.9f * std::max(0.0f, n.z);
    out[0] = std::min(255.0f, 255.0f * base.r * k);
    out[1] = std::min(255.0f, 255.0f * base.g * k);
    out[2] = std::min(255.0f, 255.0f * base.b * k);
  }

  /// Background pass (env.md §6.3 item 1): per row the floor point is linear in
  /// the column, and each disc covers one interval of columns (a quadratic).
  void cast_floor(const Scene& scene, const Frame& fr) {
    const float half = scene.floor_half;
    const float inv_sq = 1.0f / kCheckerSize;
    for (int j = 0; j < render_height; ++j) {
      float* row = &color_[static_cast<std::size_t>(j) * render_width * 3];
      float* drow = &depth_[static_cast<std::size_t>(j) * render_width];
      const Vec3 d0 = ray(fr, j, 0);
      if (!(d0.z < 0)) {  // R has no z component: the whole row is at or above the horizon
        std::fill(row, row + render_width * 3, 0.0f);
        std::fill(drow, drow + render_width, kInf);
        continue;
      }
      const float t = fr.c.z / (-d0.z);
      // Floor point of column i: (x0 + i dx, y0 + i dy).
      const float step = 1.0f / kFocalRender;
      const float x0 = fr.c.x + t * d0.x, y0 = fr.c.y + t * d0.y;
      const float dx = t * step * fr.r.x, dy = t * step * fr.r.y;
      for (int i = 0; i < render_width; ++i) {
        const float px = x0 + static_cast<float>(i) * dx, py = y0 + static_cast<float>(i) * dy;
        float* c = row + 3 * i;
        if (std::abs(px) <= half && std::abs(py) <= half) {
          const long parity = static_cast<long>(std::floor(px * inv_sq)) + static_cast<long>(std::floor(py * inv_sq));
          const float* fc = (parity & 1L) == 0 ? kFloorLight : kFloorDark;
          c[0] = fc[0];
          c[1] = fc[1];
          c[2] = fc[2];
          drow[i] = t;
        } else {
          c[0] = c[1] = c[2] = 0.0f;
          drow[i] = kInf;
        }
      }
      // Discs: |(x0 - cx + i dx, y0 - cy + i dy)| <= r  <=>  A i^2 + 2 B i + C <= 0.
      const float a = dx * dx + dy * dy;
      if (a <= 0) continue;
      for (int k = 0; k < scene.count; ++k) {
        const ScenePrimitive& p = scene.prims[static_cast<std::size_t>(k)];
        if (p.shape != Shape::FloorDisc) continue;
        const float ex = x0 - p.x, ey = y0 - p.y;
        const float b = ex * dx + ey * dy, cc = ex * ex + ey * ey - p.radius * p.radius;
        const float disc = b * b - a * cc;
        if (!(disc >= 0)) continue;  // also skips NaN (a disc at a non-finite position)
        const float sq = std::sqrt(disc);
        // Clamp in float before converting: far-off discs give huge column bounds.
        const float lo = std::max(0.0f, std::ceil((-b - sq) / a));
        const float hi = std::min(static_cast<float>(render_width - 1), std::floor((-b + sq) / a));
        if (!(lo <= hi)) continue;
        const int i0 = static_cast<int>(lo), i1 = static_cast<int>(hi);
        // (1 - alpha)^2: a flat cylinder shows two alpha faces (env.md §6.2: 0.5625).
        const float keep = (1.0f - p.alpha) * (1.0f - p.alpha);
        const float add[3] = {(1.0f - keep) * 255.0f * p.color.r, (1.0f - keep) * 255.0f * p.color.g,
                              (1.0f - keep) * 255.0f * p.color.b};
        for (int i = i0; i <= i1; ++i) {
          float* c = row + 3 * i;
          c[0] = keep * c[0] + add[0];
          c[1] = keep * c[1] + add[1];
          c[2] = keep * c[2] + add[2];
        }
      }
    }
  }

  /// Conservative screen rectangle (render pixels, inclusive) of a primitive:
  /// the projection of its axis-aligned bounding box clipped at the near plane,
  /// plus one pixel of margin. False if entirely behind the camera or off screen.
  static bool screen_rect(const ScenePrimitive& p, const Frame& fr, int& i0, int& i1, int& j0, int& j1) {
    float ex, ey;
    if (p.shape == Shape::Box) {
      const float cs = std::abs(std::cos(p.yaw)), sn = std::abs(std::sin(p.yaw));
      ex = cs * p.half_x + sn * p.half_y;
      ey = sn * p.half_x + cs * p.half_y;
    } else {
      ex = ey = p.radius;
    }
    // Corners in camera coordinates (x_c, y_c, z_c).
    Vec3 cc[8];
    bool any_front = false;
    for (int k = 0; k < 8; ++k) {
      const Vec3 q{p.x + ((k & 1) ? ex : -ex) - fr.c.x, p.y + ((k & 2) ? ey : -ey) - fr.c.y,
                   ((k & 4) ? p.z_top : p.z_bottom) - fr.c.z};
      cc[k] = {detail::dot(q, fr.r), detail::dot(q, fr.u), detail::dot(q, fr.f)};
      any_front = any_front || cc[k].z > kNear;
    }
    if (!any_front) return false;
    // Bound the part of the box in front of the plane z_c = kNear (hits nearer
    // than that are dropped anyway): the corners in front, plus the points where
    // the 12 edges cross that plane.
    float umin = kInf, umax = -kInf, vmin = kInf, vmax = -kInf;
    auto include = [&](float x, float y, float z) {
      umin = std::min(umin, x / z);
      umax = std::max(umax, x / z);
      vmin = std::min(vmin, y / z);
      vmax = std::max(vmax, y / z);
    };
    for (int k = 0; k < 8; ++k) {
      if (cc[k].z > kNear) include(cc[k].x, cc[k].y, cc[k].z);
      for (int bit = 1; bit < 8; bit <<= 1) {
        const int m = k ^ bit;
        if (m < k) continue;
        const Vec3& a = cc[k];
        const Vec3& b = cc[m];
        if ((a.z > kNear) == (b.z > kNear)) continue;
        const float s = (kNear - a.z) / (b.z - a.z);
        include(a.x + s * (b.x - a.x), a.y + s * (b.y - a.y), kNear);
      }
    }
    // column = W/2 + f x_c/z_c - 0.5 at the pixel centre; row = H/2 - f y_c/z_c - 0.5.
    const float cw = 0.5f * render_width, ch = 0.5f * render_height;
    const float fi0 = std::floor(cw + kFocalRender * umin - 0.5f) - 1, fi1 = std::ceil(cw + kFocalRender * umax - 0.5f) + 1;
    const float fj0 = std::floor(ch - kFocalRender * vmax - 0.5f) - 1, fj1 = std::ceil(ch - kFocalRender * vmin - 0.5f) + 1;
    if (fi1 < 0 || fj1 < 0 || fi0 > render_width - 1 || fj0 > render_height - 1) return false;
    i0 = static_cast<int>(std::max(0.0f, fi0));
    i1 = static_cast<int>(std::min(static_cast<float>(render_width - 1), fi1));
    j0 = static_cast<int>(std::max(0.0f, fj0));
    j1 = static_cast<int>(std::min(static_cast<float>(render_height - 1), fj1));
    return true;
  }

  /// Opaque primitive: depth-tested replace (env.md §6.3 item 2).
  void draw_opaque(const ScenePrimitive& p, const Frame& fr) {
    int i0, i1, j0, j1;
    if (!screen_rect(p, fr, i0, i1, j0, j1)) return;
    const float cs = std::cos(p.yaw), sn = std::sin(p.yaw);
    detail::Hit h;
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const Vec3 d = ray(fr, j, i);
        if (!detail::intersect(p, cs, sn, fr.c, d, h) || h.t_in <= kNear) continue;
        const std::size_t px = static_cast<std::size_t>(j) * render_width + static_cast<std::size_t>(i);
        if (h.t_in >= depth_[px]) continue;
        depth_[px] = h.t_in;
        shade(p.color, h.n_in, d, &color_[3 * px]);
      }
    }
  }

  /// Translucent objects (goal column, push box): a primitive, or the union of
  /// primitives sharing a non-zero group. Each object has an entry (front) and an
  /// exit (back) face along a pixel's ray; every face in front of the opaque depth
  /// is blended far to near, per pixel: C = (1 - a) C + a lit. Two faces give the
  /// measured 0.5625 factor for a = 0.25 (env.md §6.2), and a push box inside the
  /// goal column interleaves correctly. Translucent faces do not write depth.
  void draw_translucent(const Scene& scene, const Frame& fr) {
    int n_obj = 0;
    for (int k = 0; k < scene.count; ++k) {
      const ScenePrimitive& p = scene.prims[static_cast<std::size_t>(k)];
      if (p.shape == Shape::FloorDisc || p.kind == ObjectKind::Robot || !(p.alpha < 1.0f)) continue;
      int a0, a1, b0, b1;
      if (!screen_rect(p, fr, a0, a1, b0, b1)) continue;
      // Key: the group, or a unique key per ungrouped primitive.
      const int key = p.group != 0 ? p.group : 256 + k;
      int o = 0;
      while (o < n_obj && obj_key_[static_cast<std::size_t>(o)] != key) ++o;
      const std::size_t so = static_cast<std::size_t>(o);
      if (o == n_obj) {
        obj_key_[so] = key;
        obj_first_[so] = -1;
        obj_rect_[so] = {render_width, -1, render_height, -1};
        ++n_obj;
      }
      // Singly linked list of members through next_.
      next_[static_cast<std::size_t>(k)] = obj_first_[so];
      obj_first_[so] = k;
      obj_cos_[static_cast<std::size_t>(k)] = std::cos(p.yaw);
      obj_sin_[static_cast<std::size_t>(k)] = std::sin(p.yaw);
      std::array<int, 4>& r = obj_rect_[so];
      r = {std::min(r[0], a0), std::max(r[1], a1), std::min(r[2], b0), std::max(r[3], b1)};
    }
    if (n_obj == 0) return;
    int i0 = render_width, i1 = -1, j0 = render_height, j1 = -1;
    for (int o = 0; o < n_obj; ++o) {
      const std::array<int, 4>& r = obj_rect_[static_cast<std::size_t>(o)];
      i0 = std::min(i0, r[0]);
      i1 = std::max(i1, r[1]);
      j0 = std::min(j0, r[2]);
      j1 = std::max(j1, r[3]);
    }
    struct Face {
      float t;
      float lit[3];
      float alpha;
    };
    std::array<Face, 2 * Scene::kCapacity> faces;
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const std::size_t px = static_cast<std::size_t>(j) * render_width + static_cast<std::size_t>(i);
        const float opaque = depth_[px];
        const Vec3 d = ray(fr, j, i);
        int n_faces = 0;
        auto push = [&](float t, const ScenePrimitive& p, const Vec3& n) {
          if (!(t > kNear && t < opaque)) return;
          Face& f = faces[static_cast<std::size_t>(n_faces++)];
          f.t = t;
          f.alpha = p.alpha;
          shade(p.color, n, d, f.lit);
        };
        for (int o = 0; o < n_obj; ++o) {
          const std::array<int, 4>& r = obj_rect_[static_cast<std::size_t>(o)];
          if (i < r[0] || i > r[1] || j < r[2] || j > r[3]) continue;
          // Union of the members: first entry, last exit.
          float t_in = kInf, t_out = -kInf;
          Vec3 n_in, n_out;
          const ScenePrimitive* p_in = nullptr;
          const ScenePrimitive* p_out = nullptr;
          detail::Hit h;
          for (int k = obj_first_[static_cast<std::size_t>(o)]; k >= 0; k = next_[static_cast<std::size_t>(k)]) {
            const std::size_t sk = static_cast<std::size_t>(k);
            const ScenePrimitive& p = scene.prims[sk];
            if (!detail::intersect(p, obj_cos_[sk], obj_sin_[sk], fr.c, d, h)) continue;
            if (h.t_in < t_in) {
              t_in = h.t_in;
              n_in = h.n_in;
              p_in = &p;
            }
            if (h.t_out > t_out) {
              t_out = h.t_out;
              n_out = h.n_out;
              p_out = &p;
            }
          }
          if (p_out == nullptr) continue;
          push(t_out, *p_out, n_out);
          push(t_in, *p_in, n_in);
        }
        // Insertion sort, farthest first (a handful of faces).
        for (int a = 1; a < n_faces; ++a) {
          const Face f = faces[static_cast<std::size_t>(a)];
          int b = a - 1;
          while (b >= 0 && faces[static_cast<std::size_t>(b)].t < f.t) {
            faces[static_cast<std::size_t>(b + 1)] = faces[static_cast<std::size_t>(b)];
            --b;
          }
          faces[static_cast<std::size_t>(b + 1)] = f;
        }
        float* c = &color_[3 * px];
        for (int a = 0; a < n_faces; ++a) blend(c, faces[static_cast<std::size_t>(a)].lit, faces[static_cast<std::size_t>(a)].alpha);
      }
    }
  }

  static void blend(float* c, const float* lit, float a) {
    c[0] = (1 - a) * c[0] + a * lit[0];
    c[1] = (1 - a) * c[1] + a * lit[1];
    c[2] = (1 - a) * c[2] + a * lit[2];
  }

  /// env.md §6.3 item 3: the body is static in the image, so cast it once.
  void build_self_mask() {
    const RobotBody body = robot_body(robot_);
    const Frame fr = make_frame(0, 0, 0, pose_);
    std::fill(depth_.begin(), depth_.end(), kInf);
    std::fill(color_.begin(), color_.end(), 0.0f);
    for (int k = 0; k < body.count; ++k) draw_opaque(body.prims[static_cast<std::size_t>(k)], fr);
    for (std::size_t i = 0; i < render_pixels; ++i) {
      mask_on_[i] = depth_[i] < kInf ? 1 : 0;
      for (int ch = 0; ch < 3; ++ch) mask_rgb_[3 * i + static_cast<std::size_t>(ch)] = color_[3 * i + static_cast<std::size_t>(ch)];
    }
  }

  /// Box-average (factor x factor) and round to uint8.
  void resolve(std::uint8_t* out) const {
    constexpr float norm = 1.0f / static_cast<float>(factor * factor);
    for (int j = 0; j < H; ++j) {
      for (int i = 0; i < W; ++i) {
        float acc[3] = {0, 0, 0};
        for (int sj = 0; sj < factor; ++sj) {
          for (int si = 0; si < factor; ++si) {
            const std::size_t px = static_cast<std::size_t>(j * factor + sj) * render_width +
                                   static_cast<std::size_t>(i * factor + si);
            acc[0] += color_[3 * px + 0];
            acc[1] += color_[3 * px + 1];
            acc[2] += color_[3 * px + 2];
          }
        }
        std::uint8_t* o = out + (static_cast<std::size_t>(j) * W + static_cast<std::size_t>(i)) * 3;
        for (int ch = 0; ch < 3; ++ch) {
          const float v = std::min(255.0f, std::max(0.0f, acc[ch] * norm));
          o[ch] = static_cast<std::uint8_t>(v + 0.5f);
        }
      }
    }
  }

  RobotKind robot_;
  CameraView view_;
  CameraPose pose_;
  std::array<float, render_pixels * 3> color_;    // (render_height, render_width, 3), 0..255
  std::array<float, render_pixels> depth_;        // (render_height, render_width), metres
  std::array<float, render_pixels * 3> mask_rgb_; // self overlay colours
  std::array<std::uint8_t, render_pixels> mask_on_;
  // Translucent-object scratch (one entry per primitive at most).
  std::array<int, Scene::kCapacity> obj_key_{}, obj_first_{};   // per translucent object
  std::array<std::array<int, 4>, Scene::kCapacity> obj_rect_{}; // i0, i1, j0, j1 per object
  std::array<int, Scene::kCapacity> next_{};                     // per primitive index
  std::array<float, Scene::kCapacity> obj_cos_{}, obj_sin_{};    // per primitive index
};

}  // namespace pig::env
