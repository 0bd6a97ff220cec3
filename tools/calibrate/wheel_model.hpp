// SPDX-License-Identifier: MIT
#pragma once
// The planar wheel-contact model tried for issue 36 (docs/env-dynamics.md):
// per-wheel slip forces capped at mu N, wheel rim speeds as states, the XMLs'
// inertias, gears and servos, slip constants fitted by fit_dynamics.cpp to
// the MuJoCo reference. Not used by the library: it reproduces the Car's
// drift and spin centre and the Racecar's turn at part throttle, but it
// turns the Racecar 2.4x too tightly at small steering and halves the Car's
// initial acceleration, so env.md's table models stay in robot.hpp.

#include <algorithm>
#include <cmath>

#include "pig/env/robot.hpp"

namespace pig::calibrate {

using env::clampf;
using env::RobotKind;
using env::robot_mass_kg;

/// Wheel-contact model shared by the Car and the Racecar (docs/env-dynamics.md).
/// The MuJoCo robots roll on soft frictional contacts: below the friction cone a
/// contact's force grows with its slip velocity, and it saturates at mu N. Here
/// each wheel or caster contact is a body-frame point whose force is linear in
/// the slip velocity along its rolling and lateral directions, with the vector
/// capped at mu N; driven wheels carry their rim speed as a state (their spin
/// inertia and joint damping are from the XMLs). The generalised velocity
/// q = (v_x, v_y, w, u_0, u_1) is advanced by one implicit Euler step,
/// (M + h D) q' = M q + h b, because the contacts are stiff next to the 4 ms
/// substep (the Car's wheel rim mass is 1e-3 kg against a 0.4 N s/m damper).
namespace tyre {
constexpr int kDof = 5;  ///< v_x, v_y, w, two wheel rim speeds
/// The implicit system for one substep.
struct System {
  double a[kDof][kDof] = {};
  double r[kDof] = {};
  /// Starts (M + h D) = M, right-hand side M q.
  void init(const double* mass, const double* q) {
    for (int i = 0; i < kDof; ++i) {
      for (int j = 0; j < kDof; ++j) a[i][j] = 0;
      a[i][i] = mass[i];
      r[i] = mass[i] * q[i];
    }
  }
  /// A damper of coefficient c (N s/m) on the slip g . q: adds h c g g^T.
  void damper(const double* g, double c, double h) {
    for (int i = 0; i < kDof; ++i)
      for (int j = 0; j < kDof; ++j) a[i][j] += h * c * g[i] * g[j];
  }
  /// A constant generalised force f on coordinate i for the substep.
  void force(int i, double f, double h) { r[i] += h * f; }
  /// Solves for q' in place (the matrix is symmetric positive definite, so no
  /// pivoting is needed).
  void solve(double* q) {
    for (int k = 0; k < kDof; ++k) {
      for (int i = k + 1; i < kDof; ++i) {
        const double f = a[i][k] / a[k][k];
        for (int j = k; j < kDof; ++j) a[i][j] -= f * a[k][j];
        r[i] -= f * r[k];
      }
    }
    for (int i = kDof - 1; i >= 0; --i) {
      double s = r[i];
      for (int j = i + 1; j < kDof; ++j) s -= a[i][j] * q[j];
      q[i] = s / a[i][i];
    }
  }
};

/// One contact at body point (x, y), rolling direction at angle `dir` from the
/// body +x, rim-speed state `state` (-1: none, the rolling slip is the ground
/// speed itself, a caster), slip coefficients c_long and c_lat (N s/m) and
/// force cap mu N (N). Adds its two dampers, with both coefficients scaled
/// down when the slip at the current velocity would exceed the cap.
inline void contact(System& s, const double* q, double x, double y, double dir, int state, double c_long,
                    double c_lat, double cap, double h) {
  const double c = std::cos(dir), sn = std::sin(dir);
  double gl[kDof] = {c, sn, x * sn - y * c, 0, 0};
  const double gt[kDof] = {-sn, c, x * c + y * sn, 0, 0};
  if (state >= 0) gl[3 + state] = -1;
  double sl = 0, st = 0;
  for (int i = 0; i < kDof; ++i) {
    sl += gl[i] * q[i];
    st += gt[i] * q[i];
  }
  const double fl = c_long * sl, ft = c_lat * st;
  const double f = std::sqrt(fl * fl + ft * ft);
  const double k = f > cap ? cap / f : 1.0;
  s.damper(gl, k * c_long, h);
  s.damper(gt, k * c_lat, h);
}

}  // namespace tyre

/// Car (env.md §5.2, car.xml): two driven wheels at body x = -0.10, y = +-0.13
/// (2D frame; actuator 0 'left' drives the robot's right wheel), a free ball
/// caster at x = +0.10. Constants below the XML ones are fitted to the MuJoCo
/// reference (tools/calibrate, docs/env-dynamics.md).
namespace car {
constexpr float kTorqueSaturation = 0.02f;  ///< motor forcerange (N m): |a_i| beyond it saturates
constexpr float kAxleX = -0.10f;            ///< wheel bodies at MuJoCo y = +0.10, i.e. 2D x = -0.10
constexpr float kTrack = 0.13f;             ///< wheel cylinders span |x_mj| 0.105-0.155
constexpr float kCasterX = 0.10f;           ///< ball caster at MuJoCo y = -0.10
constexpr double kWheelRadius = 0.05;       ///< default geom size .05
/// Rim-speed damping: joint damping .001 N m s / r^2.
constexpr double kWheelDamping = 0.001 / (kWheelRadius * kWheelRadius);
/// Rim mass J / r^2 of one wheel: cylinder r 0.05, length 0.05, density 5,
/// J = m r^2 / 2.
constexpr double kWheelMass = 0.5 * 5.0 * 3.14159265358979 * 0.05 * 0.05 * 0.05;
struct Params {
  double inertia = 3.66e-4;   ///< yaw inertia about the origin, kg m^2: MuJoCo qM of the free joint's z
  double wheel_long = 12.0;   ///< wheel rolling-slip coefficient, N s/m (fitted)
  double wheel_lat = 65.0;    ///< wheel lateral-slip coefficient, N s/m (fitted)
  double wheel_cap = 0.10;    ///< wheel friction cap mu N, N (fitted; MuJoCo measures 0.08-0.10 N per wheel)
  double caster_c = 0.57;     ///< caster slip coefficient (isotropic), N s/m (fitted)
  double caster_cap = 0.18;   ///< caster friction cap, N (fitted; MuJoCo's caster load is 0.14-0.22 N)
  double drift = -6.5e-4;     ///< yaw torque per m/s of forward speed, N m s/m (fitted to the -0.026 rad/s drift)
};
constexpr Params kParams{};
/// One substep: q = (v_x, v_y, w, u_right, u_left) in SI units, a = the
/// normalised action (a0 right wheel, a1 left wheel).
inline void step(const Params& p, double* q, const float* a, double h) {
  const double mass[tyre::kDof] = {robot_mass_kg(RobotKind::Car), robot_mass_kg(RobotKind::Car), p.inertia,
                                    kWheelMass, kWheelMass};
  tyre::System s;
  s.init(mass, q);
  for (int k = 0; k < 2; ++k) {
    const double y = k == 0 ? -kTrack : kTrack;
    tyre::contact(s, q, kAxleX, y, 0.0, k, p.wheel_long, p.wheel_lat, p.wheel_cap, h);
    const double g[tyre::kDof] = {0, 0, 0, k == 0 ? 1.0 : 0.0, k == 1 ? 1.0 : 0.0};
    s.damper(g, kWheelDamping, h);
    s.force(3 + k, clampf(a[k], -kTorqueSaturation, kTorqueSaturation) / kWheelRadius, h);
  }
  tyre::contact(s, q, kCasterX, 0.0, 0.0, -1, p.caster_c, p.caster_c, p.caster_cap, h);
  // The leading caster makes forward driving drift CW (reverse runs straight:
  // the reference (-1, -1) keeps its heading to 1e-8 rad).
  s.force(2, p.drift * std::max(q[0], 0.0), h);
  s.solve(q);
}
}  // namespace car

/// Racecar (env.md §5.3, racecar.xml): rear wheels on one locked axle (both
/// sides are bodies under the one diff_ring joint) at x = -0.16, y = +-0.1225,
/// driven by a velocity servo (kv 1, ctrl 20 a0 rad/s, forcerange 1 N m);
/// free-rolling front wheels at x = +0.165 steered by the position servo
/// (taken as instant); constants below the XML ones are fitted.
namespace racecar {
constexpr float kMaxSteer = 0.785f;    ///< steering ctrlrange, rad
constexpr float kMaxCtrl = 20.0f;      ///< drive ctrlrange, rad/s
constexpr float kRearAxleX = -0.16f;   ///< pos_change body
constexpr float kFrontAxleX = 0.165f;  ///< steering hinges at pos_change + 0.325
constexpr double kRearTrack = 0.1225;  ///< rear wheel cylinders at +-0.1225
constexpr double kWheelRadius = 0.05;  ///< wheel cylinders size 0.05
/// Front rim mass: two wheels, inertia 0.00041226 about the axle / r^2.
constexpr double kFrontMass = 2 * 0.00041226 / (kWheelRadius * kWheelRadius);
struct Params {
  double inertia = 0.521;     ///< yaw inertia, kg m^2: MuJoCo qM of the free joint's z (the diff bodies' diaginertia)
  double drive_mass = 20.07;  ///< drivetrain rim mass J / r^2, kg: MuJoCo qM of diff_ring, 0.050165 / 0.05^2
  double rear_long = 50.0;    ///< per rear wheel, N s/m (fitted)
  double rear_lat = 50.0;     ///< per rear wheel, N s/m (fitted)
  double rear_cap = 6.0;      ///< per rear wheel, N (fitted)
  double front_long = 50.0;   ///< front axle, N s/m (fitted)
  double front_lat = 50.0;    ///< front axle, N s/m (fitted)
  double front_cap = 12.0;    ///< front axle, N (fitted)
};
constexpr Params kParams{};
/// One substep: q = (v_x, v_y, w, u_rear, u_front), a = normalised action.
inline void step(const Params& p, double* q, const float* a, double h) {
  const double m = robot_mass_kg(RobotKind::Racecar);
  const double mass[tyre::kDof] = {m, m, p.inertia, p.drive_mass, kFrontMass};
  tyre::System s;
  s.init(mass, q);
  for (double y : {-kRearTrack, kRearTrack})
    tyre::contact(s, q, kRearAxleX, y, 0.0, 0, p.rear_long, p.rear_lat, p.rear_cap, h);
  const double delta = static_cast<double>(kMaxSteer) * a[1];
  tyre::contact(s, q, kFrontAxleX, 0.0, delta, 1, p.front_long, p.front_lat, p.front_cap, h);
  // Velocity servo on the rear axle: torque kv (ctrl - u / r), |torque| <= 1,
  // i.e. a rim force (kv / r^2)(r ctrl - u) capped at 1 / r. Linear (implicit)
  // while it does not saturate, constant at the cap when it does.
  const double kv_rim = 1.0 / (kWheelRadius * kWheelRadius), cap = 1.0 / kWheelRadius;
  const double target = kWheelRadius * kMaxCtrl * a[0];
  const double f = kv_rim * (target - q[3]);
  if (std::abs(f) <= cap) {
    const double g[tyre::kDof] = {0, 0, 0, 1, 0};
    s.damper(g, kv_rim, h);
    s.force(3, kv_rim * target, h);
  } else {
    s.force(3, f > 0 ? cap : -cap, h);
  }
  s.solve(q);
}
}  // namespace racecar

}  // namespace pig::calibrate
