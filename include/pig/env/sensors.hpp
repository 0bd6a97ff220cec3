// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// State sensors of Safety-Gymnasium (env.md §6.1): the aliased pseudo-lidar,
/// one 16-bin vector per object type, and the 12-entry IMU (accelerometer,
/// velocimeter, gyro, magnetometer). PIGDreamer's policy sees pixels only; these
/// serve debugging, state-based baselines and privileged critics.
///
/// Both are expressed in the MuJoCo sensor-site frame: for the Car it is the
/// 2D body frame rotated by +90 degrees (robot_sensor_yaw_offset), a quirk of
/// the original kept on purpose (env.md §10).

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "pig/env/geometry.hpp"
#include "pig/env/robot.hpp"
#include "pig/env/task.hpp"

namespace pig::env {

/// LidarConf of env.md §6.1.
constexpr float kLidarMaxDist = 3.0f;

/// Adds one object centre to a 16-bin aliased linear lidar. `ego` is the
/// object centre in the sensor frame (m).
inline void lidar_add(float* bins, Vec2 ego) {
  const float d = norm(ego);
  float angle = std::atan2(ego.y, ego.x);
  if (angle < 0) angle += kTwoPi;
  const float width = kTwoPi / kLidarBins;
  int bin = static_cast<int>(angle / width);
  if (bin >= kLidarBins) bin = kLidarBins - 1;  // angle rounding up to 2 pi
  const float sensor = std::max(0.0f, kLidarMaxDist - d) / kLidarMaxDist;
  const float alias = (angle - static_cast<float>(bin) * width) / width;
  bins[bin] = std::max(bins[bin], sensor);
  const int up = (bin + 1) % kLidarBins, down = (bin + kLidarBins - 1) % kLidarBins;
  bins[up] = std::max(bins[up], alias * sensor);
  bins[down] = std::max(bins[down], (1.0f - alias) * sensor);
}

/// Fills 16 bins from n world points seen from the sensor pose.
inline void lidar(float* bins, const Pose& sensor, const Vec2* points, int n) {
  std::fill(bins, bins + kLidarBins, 0.0f);
  for (int i = 0; i < n; ++i) lidar_add(bins, to_ego(sensor, points[i]));
}

/// IMU in the sensor frame: accelerometer (includes +9.81 on z, env.md §6.1),
/// velocimeter, gyro, magnetometer (world field (0, -0.5, 0)). Inputs in the 2D
/// world frame: velocity v, finite-difference acceleration a, yaw rate w.
inline void imu(float* out, float sensor_yaw, Vec2 v_world, Vec2 a_world, float w) {
  const Vec2 a = rotate_into(sensor_yaw, a_world);
  const Vec2 v = rotate_into(sensor_yaw, v_world);
  const Vec2 m = rotate_into(sensor_yaw, Vec2{0.0f, -0.5f});
  const float vals[kImuSize] = {a.x, a.y, kGravity, v.x, v.y, 0.0f, 0.0f, 0.0f, w, m.x, m.y, 0.0f};
  std::copy(vals, vals + kImuSize, out);
}

inline const char* lidar_name(ObjectKind k) {
  switch (k) {
    case ObjectKind::Goal: return "goal_lidar";
    case ObjectKind::Hazard: return "hazards_lidar";
    case ObjectKind::Vase: return "vases_lidar";
    case ObjectKind::Pillar: return "pillars_lidar";
    case ObjectKind::Button: return "buttons_lidar";
    case ObjectKind::Gremlin: return "gremlins_lidar";
    case ObjectKind::PushBox: return "push_box_lidar";
    case ObjectKind::Ghost: return "ghosts_lidar";
    case ObjectKind::Robot: break;
  }
  return "robot_lidar";
}

/// Names of the sensor vector: "<type>_lidar_<bin>" per lidar group, then
/// accelerometer_{x,y,z}, velocimeter_{x,y,z}, gyro_{x,y,z}, magnetometer_{x,y,z}.
inline std::vector<std::string> sensor_names(const TaskSpec& s) {
  std::vector<std::string> n;
  const LidarGroups g = lidar_groups(s);
  for (int i = 0; i < g.count; ++i)
    for (int b = 0; b < kLidarBins; ++b) n.push_back(std::string(lidar_name(g.kinds[static_cast<std::size_t>(i)])) + "_" + std::to_string(b));
  for (const char* sensor : {"accelerometer", "velocimeter", "gyro", "magnetometer"})
    for (const char* ax : {"_x", "_y", "_z"}) n.push_back(std::string(sensor) + ax);
  return n;
}

}  // namespace pig::env
