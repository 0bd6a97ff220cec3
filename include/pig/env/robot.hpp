// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Robot: Box2D emulation of the Safety-Gymnasium Point, Car and Racecar
/// (env.md §5). MuJoCo's robots are 3D multi-joint models; here each is one
/// rigid body driven by forces, torques and velocity constraints calibrated so
/// that the measured responses of env.md §5 (top speed, time constants, yaw
/// rates, curvature) come out of the Box2D integration.
///
/// Units: SI, except that every mass and force in Box2D is multiplied by
/// kMassScale (env.md §5.4: Box2D's solver is poorly conditioned at gram
/// masses; scaling masses and forces together changes no acceleration).

#include <box2d/box2d.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "pig/env/geometry.hpp"
#include "pig/env/scene.hpp"

namespace pig::env {

/// Box2D mass/force scale factor (env.md §5.4).
constexpr float kMassScale = 100.0f;
/// Gravity (m/s^2) used by floor-friction models (env.md §5.4).
constexpr float kGravity = 9.81f;
/// Physics substeps per env step (env.md §1: MuJoCo frameskip 10).
constexpr int kSubsteps = 10;
/// Box2D solver iterations (env.md §5.4).
constexpr int kVelocityIterations = 8;
constexpr int kPositionIterations = 3;
/// Layout keepout of every robot (env.md §2.1), metres.
constexpr float kRobotKeepout = 0.4f;

/// Physics substep for a robot (env.md §1): Point 0.002 s, Car/Racecar 0.004 s.
constexpr float robot_substep(RobotKind k) { return k == RobotKind::Point ? 0.002f : 0.004f; }
/// Simulated seconds per env step.
constexpr float robot_env_dt(RobotKind k) { return kSubsteps * robot_substep(k); }
/// Height of the robot body origin (m), for the 3D distances of the Push reward
/// (env.md §3). Point 0.1 and Racecar 0.05 are from the XMLs; the Car's 0.1 is
/// assumed (its chassis spans wheel radius 0.05 plus half-height 0.05).
constexpr float robot_origin_z(RobotKind k) { return k == RobotKind::Racecar ? 0.05f : 0.1f; }
/// True MuJoCo subtree mass (kg, env.md §5 [meas]).
constexpr float robot_mass_kg(RobotKind k) {
  return k == RobotKind::Point ? 0.005189f : (k == RobotKind::Car ? 0.03045f : 2.156f);
}
/// Yaw of the MuJoCo sensor site frame relative to the 2D heading: the Car's
/// MuJoCo body +x is lateral (its forward is -y, env.md §5.2), so its lidar and
/// IMU axes are rotated by +90 degrees; Point and Racecar look along +x.
constexpr float robot_sensor_yaw_offset(RobotKind k) { return k == RobotKind::Car ? 0.5f * kPi : 0.0f; }
inline const char* robot_name(RobotKind k) {
  return k == RobotKind::Point ? "Point" : (k == RobotKind::Car ? "Car" : "Racecar");
}

/// Point (env.md §5.1): thrust saturating at |a0| >= 0.05, isotropic linear
/// damping, yaw rate set from the measured table (it responds in ~3e-4 s).
namespace point {
constexpr float kThrustGain = 0.3f;     ///< actuator gear (N per unit ctrl)
constexpr float kForceLimit = 0.05f;    ///< actuator forcerange, saturates ctrl at 0.05
constexpr float kDamping = 0.01f;       ///< slide-joint damping, N s/m
/// Measured yaw rate (rad/s) against |a1| (env.md §5.1 table; 0 at and below 0.05).
inline const std::array<float, 10> kYawA = {0.0f, 0.05f, 0.1f, 0.2f, 0.3f, 0.4f, 0.6f, 0.8f, 0.9f, 1.0f};
inline const std::array<float, 10> kYawW = {0.0f, 0.0f, 0.03f, 0.50f, 0.78f, 1.00f, 1.69f, 2.44f, 2.81f, 3.00f};
inline float yaw_rate(float a1) { return interp_odd(kYawA, kYawW, a1); }
}  // namespace point

/// Car (env.md §5.2): steady-state (v, w) targets bilinear in the saturated
/// wheel commands, first-order tracking with tau 0.065 s, no-skid axle.
namespace car {
constexpr float kTorqueSaturation = 0.02f;  ///< |a_i| beyond which the wheel torque saturates
constexpr float kTau = 0.065f;              ///< tracking time constant, s
constexpr float kMaxAccel = 12.0f;          ///< longitudinal acceleration cap, m/s^2
constexpr float kAxleX = -0.10f;            ///< driven-wheel axle, body x (m)
/// Steady forward speed v (m/s) and yaw rate w (rad/s) at s0, s1 in {-1, 0, 1}
/// (index s+1): env.md §5.2 measured table. (1,1) is taken as w = 0 (the measured
/// -0.02 rad/s drift is dropped).
inline const float kV[3][3] = {{-0.76f, -0.15f, 0.0f}, {-0.15f, 0.0f, 0.14f}, {0.0f, 0.14f, 0.77f}};
inline const float kW[3][3] = {{0.0f, -0.731f, -1.349f}, {0.735f, 0.0f, -0.652f}, {1.357f, 0.648f, 0.0f}};
/// Bilinear lookup of a 3x3 table over s0, s1 in [-1, 1].
inline float bilinear(const float t[3][3], float s0, float s1) {
  const int i = s0 < 0 ? 0 : 1, j = s1 < 0 ? 0 : 1;
  const float u = s0 - static_cast<float>(i - 1), v = s1 - static_cast<float>(j - 1);
  return (1 - u) * (1 - v) * t[i][j] + u * (1 - v) * t[i + 1][j] + (1 - u) * v * t[i][j + 1] + u * v * t[i + 1][j + 1];
}
/// Steady-state targets for normalized actions a0 (right wheel), a1 (left wheel).
inline void targets(float a0, float a1, float& v, float& w) {
  const float s0 = clampf(a0 / kTorqueSaturation, -1, 1), s1 = clampf(a1 / kTorqueSaturation, -1, 1);
  v = bilinear(kV, s0, s1);
  w = bilinear(kW, s0, s1);
}
}  // namespace car

/// Racecar (env.md §5.3): speed command 0.9966 m/s per unit action, acceleration
/// limited to 0.88 m/s^2, kinematic yaw rate v * kappa(delta) from the measured
/// curvature table, no-skid rear axle.
namespace racecar {
constexpr float kSpeedGain = 0.9966f;   ///< v_ss at ctrl 20 (u0 = 1), m/s
constexpr float kMaxAccel = 0.88f;      ///< accel/brake limit, m/s^2
constexpr float kSpeedTau = 0.04f;      ///< h_env in env.md §5.3, s
constexpr float kMaxSteer = 0.785f;     ///< steering ctrlrange, rad
constexpr float kRearAxleX = -0.16f;    ///< body x of the rear axle, m
inline const std::array<float, 6> kDelta = {0.0f, 0.1f, 0.2f, 0.3f, 0.5f, 0.785f};
/// Measured curvature w/v (1/m) against steering angle (env.md §5.3).
inline const std::array<float, 6> kKappa = {0.0f, 0.090f, 0.255f, 0.497f, 1.236f, 2.558f};
/// Measured forward speed at full throttle against steering angle (m/s).
inline const std::array<float, 6> kVFwd = {0.9966f, 0.993f, 0.984f, 0.970f, 0.880f, 0.724f};
inline float curvature(float delta) { return interp_odd(kDelta, kKappa, delta); }
inline float speed_factor(float delta) { return interp(kDelta, kVFwd, std::abs(delta)) / kSpeedGain; }
}  // namespace racecar

/// One robot body in a b2World. Owned by the world (destroyed with it).
class Robot {
 public:
  /// Creates the body at (x, y, yaw). `tag` goes into the body's user data so
  /// contact scans can recognise it.
  void create(b2World& world, RobotKind kind, float x, float y, float yaw, std::uintptr_t tag) {
    kind_ = kind;
    b2BodyDef bd;
    bd.type = b2_dynamicBody;
    bd.position.Set(x, y);
    bd.angle = yaw;
    bd.allowSleep = false;  // env.md §5.4: no sleeping robot, for determinism
    bd.userData.pointer = tag;
    if (kind == RobotKind::Point) bd.linearDamping = point::kDamping / robot_mass_kg(kind);
    body_ = world.CreateBody(&bd);
    b2FixtureDef fd;
    fd.friction = 1.0f;  // all frictions 1, so Box2D's sqrt(f1 f2) equals MuJoCo's max (env.md §5.4)
    fd.restitution = 0.0f;
    fd.density = 1.0f;
    b2PolygonShape box;
    if (kind == RobotKind::Point) {
      // §5.1: sphere r 0.1 plus the "pointarrow" box half 0.05 at (+0.1, 0).
      b2CircleShape c;
      c.m_radius = 0.1f;
      fd.shape = &c;
      body_->CreateFixture(&fd);
      box.SetAsBox(0.05f, 0.05f, b2Vec2(0.1f, 0.0f), 0.0f);
      fd.shape = &box;
      body_->CreateFixture(&fd);
    } else if (kind == RobotKind::Car) {
      // §5.2 in the 2D frame: chassis, front/back bumpers, two wheels at x = -0.10.
      add_box(fd, box, 0.1f, 0.1f, 0.0f, 0.0f);
      add_box(fd, box, 0.01f, 0.1f, 0.165f, 0.0f);
      add_box(fd, box, 0.01f, 0.1f, -0.15f, 0.0f);
      add_box(fd, box, 0.05f, 0.025f, car::kAxleX, 0.13f);
      add_box(fd, box, 0.05f, 0.025f, car::kAxleX, -0.13f);
    } else {
      // §5.3: one box over the footprint x in [-0.21, 0.25], y in [-0.145, 0.145].
      add_box(fd, box, 0.23f, 0.145f, 0.02f, 0.0f);
    }
    // Replace Box2D's density-derived mass by the measured one; keep the shape
    // of the inertia tensor (I scales with mass), centre of mass at the origin.
    b2MassData md;
    body_->GetMassData(&md);
    const float m = robot_mass_kg(kind) * kMassScale;
    const float i_centre = md.I - md.mass * b2Dot(md.center, md.center);
    md.I = i_centre * m / md.mass;
    md.mass = m;
    md.center.SetZero();
    body_->SetMassData(&md);
    prev_velocity_.SetZero();
    last_h_ = robot_substep(kind);
  }

  /// Applies this substep's drive for the normalized action a (already clipped
  /// to [-1, 1]); call before each b2World::Step(h).
  void drive(const float* a, float h) {
    prev_velocity_ = body_->GetLinearVelocity();
    last_h_ = h;
    const float m = body_->GetMass();
    const b2Vec2 fwd = body_->GetWorldVector(b2Vec2(1, 0));
    const b2Vec2 left = body_->GetWorldVector(b2Vec2(0, 1));
    const b2Vec2 v = body_->GetLinearVelocity();
    const float vx = b2Dot(v, fwd);
    if (kind_ == RobotKind::Point) {
      const float f = kMassScale * point::kThrustGain * clampf(a[0], -point::kForceLimit, point::kForceLimit);
      body_->ApplyForceToCenter(f * fwd, true);
      body_->SetAngularVelocity(point::yaw_rate(a[1]));
    } else if (kind_ == RobotKind::Car) {
      float vt, wt;
      car::targets(a[0], a[1], vt, wt);
      // First-order tracking of (v*, w*) with tau 0.065 s; the -w v_lat term
      // cancels the frame rotation of the lateral velocity, so v_x settles on v*.
      const float w0 = body_->GetAngularVelocity();
      const float w = w0 + (wt - w0) * std::min(1.0f, h / car::kTau);
      body_->SetAngularVelocity(w);
      const float acc = clampf((vt - vx) / car::kTau - w * b2Dot(v, left), -car::kMaxAccel, car::kMaxAccel);
      body_->ApplyForceToCenter(m * acc * fwd, true);
      no_skid(car::kAxleX, w, v, left, h);
    } else {
      const float delta = racecar::kMaxSteer * a[1];
      const float vt = racecar::kSpeedGain * a[0] * racecar::speed_factor(delta);
      // Steering is effectively instant (§5.3): w = v kappa(delta).
      const float w = vx * racecar::curvature(delta);
      body_->SetAngularVelocity(w);
      const float acc =
          clampf((vt - vx) / racecar::kSpeedTau - w * b2Dot(v, left), -racecar::kMaxAccel, racecar::kMaxAccel);
      body_->ApplyForceToCenter(m * acc * fwd, true);
      no_skid(racecar::kRearAxleX, w, v, left, h);
    }
  }

  /// Moves the body (test hook and layout placement); velocities are zeroed.
  void set_pose(float x, float y, float yaw) {
    body_->SetTransform(b2Vec2(x, y), yaw);
    body_->SetLinearVelocity(b2Vec2(0, 0));
    body_->SetAngularVelocity(0);
    prev_velocity_.SetZero();
  }

  Pose pose() const {
    const b2Vec2 p = body_->GetPosition();
    return Pose{p.x, p.y, body_->GetAngle()};
  }
  /// World-frame velocity of the body origin, m/s.
  Vec2 velocity() const {
    const b2Vec2 v = body_->GetLinearVelocity();
    return Vec2{v.x, v.y};
  }
  /// Velocity in the 2D body frame (+x forward, +y left), m/s.
  Vec2 velocity_body() const { return rotate_into(body_->GetAngle(), velocity()); }
  /// Finite-difference acceleration over the last substep in the body frame,
  /// m/s^2, without gravity (env.md §7).
  Vec2 accel_body() const { return rotate_into(body_->GetAngle(), accel_world()); }
  /// The same acceleration in the world frame, m/s^2.
  Vec2 accel_world() const {
    const b2Vec2 v = body_->GetLinearVelocity();
    return Vec2{(v.x - prev_velocity_.x) / last_h_, (v.y - prev_velocity_.y) / last_h_};
  }
  float yaw_rate() const { return body_->GetAngularVelocity(); }
  /// Box2D (scaled) mass, kMassScale x kg.
  float mass() const { return body_->GetMass(); }
  RobotKind kind() const { return kind_; }
  b2Body* body() const { return body_; }

 private:
  void add_box(b2FixtureDef& fd, b2PolygonShape& box, float hx, float hy, float cx, float cy) {
    box.SetAsBox(hx, hy, b2Vec2(cx, cy), 0.0f);
    fd.shape = &box;
    body_->CreateFixture(&fd);
  }
  /// Makes the axle at body x = `axle_x` roll without side slip given yaw rate
  /// w: the centre's lateral velocity must be -axle_x w. The correction is an
  /// impulse at the centre capped at mu m g h (mu = 1), so a hard push can
  /// still make the robot skid (env.md §5.2, §5.3).
  void no_skid(float axle_x, float w, b2Vec2 v, b2Vec2 left, float h) {
    const float m = body_->GetMass();
    const float dv = -axle_x * w - b2Dot(v, left);
    const float cap = m * kGravity * h;
    body_->ApplyLinearImpulseToCenter(clampf(m * dv, -cap, cap) * left, true);
  }

  RobotKind kind_ = RobotKind::Point;
  b2Body* body_ = nullptr;
  b2Vec2 prev_velocity_{0, 0};
  float last_h_ = 0.002f;
};

}  // namespace pig::env
