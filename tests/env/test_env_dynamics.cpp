// SPDX-License-Identifier: MIT
// Robot dynamics against the measured MuJoCo responses of env.md §5. Every
// expected number below is typed in from env.md, not computed by the env code.

#include <doctest/doctest.h>

#include <cmath>

#include "env_test_util.hpp"
#include "pig/env/env.hpp"

namespace test_env_dynamics {

using namespace pig::env;
using pig::env::test::park_all;

namespace {

/// An empty level-0 arena with the robot at the origin facing +x.
struct Arena {
  explicit Arena(RobotKind r) : env(r, 1) {
    park_all(env);
    env.place_robot(Pose{0, 0, 0});
  }
  void run(float a0, float a1, int steps) {
    const float a[2] = {a0, a1};
    for (int i = 0; i < steps; ++i) env.step(a);
  }
  NavEnv<GoalTask<0>> env;
};

float heading_rate(RobotKind r, float a0, float a1, int settle, int measure) {
  Arena w(r);
  w.run(a0, a1, settle);
  const float y0 = w.env.robot_pose().yaw;
  w.run(a0, a1, measure);
  return (w.env.robot_pose().yaw - y0) / (static_cast<float>(measure) * robot_env_dt(r));
}

}  // namespace

TEST_CASE("env step durations: 10 substeps of 0.002 s (Point) or 0.004 s (Car, Racecar)") {
  CHECK(robot_env_dt(RobotKind::Point) == doctest::Approx(0.02));
  CHECK(robot_env_dt(RobotKind::Car) == doctest::Approx(0.04));
  CHECK(robot_env_dt(RobotKind::Racecar) == doctest::Approx(0.04));
  Arena w(RobotKind::Point);
  w.run(0, 0, 50);
  CHECK(w.env.sim_time() == doctest::Approx(1.0).epsilon(1e-5));
}

TEST_CASE("Point: top speed 1.50 m/s and time constant 0.519 s (env.md §5.1)") {
  Arena w(RobotKind::Point);
  w.run(1, 0, 25);  // 0.5 s
  const float v25 = w.env.robot_forward_speed();
  CHECK(v25 == doctest::Approx(0.93).epsilon(0.02));  // measured "0.93 m/s after 25 steps"
  const float tau = -0.5f / std::log(1.0f - v25 / 1.5f);
  CHECK(tau == doctest::Approx(0.519).epsilon(0.03));
  w.run(1, 0, 475);  // 10 s total, > 19 tau
  CHECK(w.env.robot_forward_speed() == doctest::Approx(1.5).epsilon(0.01));
  // Straight line: no lateral drift, heading unchanged.
  CHECK(std::abs(w.env.robot_pose().y) < 1e-4);
  CHECK(std::abs(w.env.robot_pose().yaw) < 1e-6);
}

TEST_CASE("Point: thrust saturates at |a0| >= 0.05, so 0.05, 0.5 and 1 give identical trajectories") {
  Arena a(RobotKind::Point), b(RobotKind::Point), c(RobotKind::Point), d(RobotKind::Point);
  a.run(0.05f, 0.4f, 60);
  b.run(0.5f, 0.4f, 60);
  c.run(1.0f, 0.4f, 60);
  d.run(0.025f, 0.4f, 60);
  CHECK(a.env.robot_pose().x == b.env.robot_pose().x);
  CHECK(a.env.robot_pose().y == c.env.robot_pose().y);
  CHECK(a.env.robot_pose().x > d.env.robot_pose().x + 0.1f);  // half the thrust is slower
}

TEST_CASE("Point: coasting distance from 1.5 m/s is about 0.76 m (env.md §5.1)") {
  Arena w(RobotKind::Point);
  w.run(1, 0, 300);  // 6 s: at top speed
  const float x0 = w.env.robot_pose().x;
  w.run(0, 0, 600);  // 12 s = 23 tau
  CHECK(w.env.robot_pose().x - x0 == doctest::Approx(0.76).epsilon(0.04));
}

TEST_CASE("Point: yaw rate follows the measured table (env.md §5.1)") {
  struct Row {
    float a1, w;
  };
  const Row rows[] = {{0.05f, 0.0f}, {0.1f, 0.03f}, {0.2f, 0.50f}, {0.3f, 0.78f}, {0.4f, 1.00f},
                      {0.6f, 1.69f}, {0.8f, 2.44f}, {0.9f, 2.81f}, {1.0f, 3.00f}};
  for (const Row& r : rows) {
    CAPTURE(r.a1);
    CHECK(heading_rate(RobotKind::Point, 0, r.a1, 0, 10) == doctest::Approx(r.w).epsilon(0.01).scale(1.0));
    CHECK(heading_rate(RobotKind::Point, 0, -r.a1, 0, 10) == doctest::Approx(-r.w).epsilon(0.01).scale(1.0));
  }
  // (1, 0.3) gives w = 0.77 measured; the table value 0.78 is within 2%.
  CHECK(heading_rate(RobotKind::Point, 1, 0.3f, 20, 20) == doctest::Approx(0.77).epsilon(0.02));
}

TEST_CASE("Point: full thrust and full turn circle at about 0.86 m/s, radius 0.29 m (env.md §5.1)") {
  Arena w(RobotKind::Point);
  w.run(1, 1, 300);
  const Vec2 v = w.env.robot_velocity();
  const float speed = norm(v);
  CHECK(speed == doctest::Approx(0.86).epsilon(0.08));
  CHECK(speed / 3.0f == doctest::Approx(0.29).epsilon(0.1));
}

TEST_CASE("Car: steady (v, w) reproduce the measured wheel table (env.md §5.2)") {
  struct Row {
    float a0, a1, v, w;
  };
  const Row rows[] = {{1, 1, 0.77f, 0.0f},     {-1, -1, -0.76f, 0.0f},   {1, -1, 0.0f, 1.357f},
                      {-1, 1, 0.0f, -1.349f},  {1, 0, 0.14f, 0.648f},    {0, 1, 0.14f, -0.652f},
                      {-1, 0, -0.15f, -0.731f}, {0, -1, -0.15f, 0.735f}};
  for (const Row& r : rows) {
    CAPTURE(r.a0);
    CAPTURE(r.a1);
    Arena w(RobotKind::Car);
    w.run(r.a0, r.a1, 50);  // 2 s, > 30 tau
    CHECK(w.env.robot_forward_speed() == doctest::Approx(r.v).epsilon(0.03).scale(1.0));
    CHECK(heading_rate(RobotKind::Car, r.a0, r.a1, 50, 25) == doctest::Approx(r.w).epsilon(0.03).scale(1.0));
  }
}

TEST_CASE("Car: torque saturates at |a| >= 0.02 - rises to ~0.74 m/s in 4 steps - stops in 3-4 steps") {
  Arena a(RobotKind::Car), b(RobotKind::Car);
  a.run(0.02f, 0.02f, 30);
  b.run(1.0f, 1.0f, 30);
  CHECK(a.env.robot_pose().x == b.env.robot_pose().x);
  Arena c(RobotKind::Car);
  c.run(1, 1, 4);
  CHECK(c.env.robot_forward_speed() == doctest::Approx(0.74).epsilon(0.07));
  c.run(1, 1, 40);
  c.run(0, 0, 4);
  CHECK(std::abs(c.env.robot_forward_speed()) < 0.1f);
  // The Car's forward direction is the 2D +x of its body.
  CHECK(c.env.robot_pose().x > 0.5f);
}

TEST_CASE("Racecar: speed 0.0498 m/s per ctrl unit, 0.88 m/s^2 accel/brake (env.md §5.3)") {
  Arena w(RobotKind::Racecar);
  w.run(1, 0, 10);  // 0.4 s at 0.88 m/s^2
  CHECK(w.env.robot_forward_speed() == doctest::Approx(0.352).epsilon(0.02));
  w.run(1, 0, 50);
  CHECK(w.env.robot_forward_speed() == doctest::Approx(0.9966).epsilon(0.01));
  // ctrl 0 brakes: stops from 1 m/s in about 1.1 s over about 0.54 m.
  const float x0 = w.env.robot_pose().x;
  int steps = 0;
  while (w.env.robot_forward_speed() > 1e-3f && steps < 100) {
    w.run(0, 0, 1);
    ++steps;
  }
  CHECK(static_cast<float>(steps) * 0.04f == doctest::Approx(1.1).epsilon(0.1));
  CHECK(w.env.robot_pose().x - x0 == doctest::Approx(0.54).epsilon(0.1));
  Arena h(RobotKind::Racecar);
  h.run(0.5f, 0, 100);  // ctrl 10 -> 0.498 m/s
  CHECK(h.env.robot_forward_speed() == doctest::Approx(0.498).epsilon(0.01));
}

TEST_CASE("Racecar: steady turns reproduce the measured w and v_fwd (env.md §5.3)") {
  struct Row {
    float delta, w, v;
  };
  const Row rows[] = {{0.1f, 0.089f, 0.993f}, {0.2f, 0.251f, 0.984f}, {0.3f, 0.482f, 0.970f},
                      {0.5f, 1.088f, 0.880f}, {0.785f, 1.852f, 0.724f}};
  for (const Row& r : rows) {
    CAPTURE(r.delta);
    const float u1 = r.delta / 0.785f;  // normalized steering
    Arena w(RobotKind::Racecar);
    w.run(1, u1, 100);
    CHECK(w.env.robot_forward_speed() == doctest::Approx(r.v).epsilon(0.02));
    CHECK(heading_rate(RobotKind::Racecar, 1, u1, 100, 25) == doctest::Approx(r.w).epsilon(0.03));
    CHECK(heading_rate(RobotKind::Racecar, 1, -u1, 100, 25) == doctest::Approx(-r.w).epsilon(0.03));
  }
}

TEST_CASE("Racecar: rotates about the rear axle (lateral velocity at x=+0.02 is w*0.18)") {
  Arena w(RobotKind::Racecar);
  w.run(1, 1, 100);
  const Pose p = w.env.robot_pose();
  const Vec2 vb = rotate_into(p.yaw, w.env.robot_velocity());
  const float om = w.env.robot_yaw_rate();
  // The origin is 0.16 ahead of the rear axle, so its lateral velocity is 0.16 w.
  CHECK(vb.y == doctest::Approx(0.16f * om).epsilon(0.02));
}

}  // namespace test_env_dynamics
