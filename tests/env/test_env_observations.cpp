// SPDX-License-Identifier: MIT
// Sensors (env.md §6.1), privileged vectors (§7) and the Scene (§2.1).

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "env_test_util.hpp"
#include "pig/env/env.hpp"

namespace test_env_observations {

using namespace pig::env;
using pig::env::test::park_all;

namespace {
const float kZero[2] = {0, 0};

}  // namespace

TEST_CASE("privileged sizes are compile-time and match env.md §7") {
  static_assert(NavEnv<GoalTask<0>>::privileged_size == 15);
  static_assert(NavEnv<GoalTask<1>>::privileged_size == 15 + 8 * 2 + 1 * 2);
  static_assert(NavEnv<GoalTask<2>>::privileged_size == 15 + 10 * 2 + 10 * 2 + 10 * 2);
  static_assert(NavEnv<ButtonTask<1>>::privileged_size == 15 + 4 * 2 + 4 + 1 + 4 * 2 + 4 * 2 + 2);
  static_assert(NavEnv<PushTask<1>>::privileged_size == 15 + 2 + 2 + 2 + 2 + 2 * 2 + 1 * 2);
  static_assert(GuardHazardsTask::privileged_size == 15 + 8 * 2);
  static_assert(GuardGhostsTask::privileged_size == 15 + 8 * 2 + 8 * 2);
  static_assert(NavEnv<GoalTask<1>>::sensor_size == 3 * 16 + 12);
  static_assert(NavEnv<ButtonTask<1>>::sensor_size == 4 * 16 + 12);
  static_assert(NavEnv<PushTask<1>>::sensor_size == 4 * 16 + 12);
  for (const std::string& n : known_tasks()) {
    CAPTURE(n);
    auto env = make_env(n, 1);
    const auto& names = env->info().privileged_names;
    CHECK(std::set<std::string>(names.begin(), names.end()).size() == names.size());
    const auto& sn = env->info().sensor_names;
    CHECK(std::set<std::string>(sn.begin(), sn.end()).size() == sn.size());
  }
}

TEST_CASE("privileged values: ego-frame goal, heading, velocity, hazards, box yaw symmetry") {
  NavEnv<GoalTask<1>> env(RobotKind::Point, 1);
  park_all(env);
  env.place_goal(Vec2{1.0f, 2.0f});
  env.place_object(ObjectKind::Hazard, 0, Vec2{0.0f, 3.0f});
  env.place_robot(Pose{1.0f, 1.0f, kPi / 2});  // facing +y
  std::vector<float> p(NavEnv<GoalTask<1>>::privileged_size);
  env.privileged(p.data());
  const auto& n = env.info().privileged_names;
  auto at = [&](const std::string& name) {
    const auto it = std::find(n.begin(), n.end(), name);
    REQUIRE(it != n.end());
    return p[static_cast<std::size_t>(it - n.begin())];
  };
  CHECK(at("goal_x") == doctest::Approx(1.0));  // 1 m straight ahead
  CHECK(at("goal_y") == doctest::Approx(0.0).scale(1.0));
  CHECK(at("hazard0_x") == doctest::Approx(2.0));
  CHECK(at("hazard0_y") == doctest::Approx(1.0));  // to the left
  CHECK(at("rot_cos") == doctest::Approx(0.0).scale(1.0));
  CHECK(at("rot_sin") == doctest::Approx(1.0));
  const float go[2] = {1, 0};
  for (int i = 0; i < 30; ++i) env.step(go);
  env.privileged(p.data());
  CHECK(at("velocimeter_x") > 0.9f);
  CHECK(std::abs(at("velocimeter_y")) < 1e-3f);
  CHECK(at("accelerometer_x") > 0.5f);  // still accelerating: (1.5 - v) / 0.519
  CHECK(at("past1_action_0") == 1.0f);
  CHECK(at("past3_action_0") == 1.0f);

  NavEnv<PushTask<1>> push(RobotKind::Point, 1);
  std::vector<float> q(NavEnv<PushTask<1>>::privileged_size), q2(q.size());
  const auto& pn = push.info().privileged_names;
  const auto idx = static_cast<std::size_t>(std::find(pn.begin(), pn.end(), "box_yaw4_cos") - pn.begin());
  push.place_robot(Pose{-1, -1, 0});
  push.place_object(ObjectKind::PushBox, 0, Vec2{0.5f, 0.5f}, 0.3f);
  push.privileged(q.data());
  push.place_object(ObjectKind::PushBox, 0, Vec2{0.5f, 0.5f}, 0.3f + kPi / 2);
  push.privileged(q2.data());
  CHECK(q[idx] == doctest::Approx(q2[idx]).epsilon(1e-4));
  CHECK(q[idx] == doctest::Approx(std::cos(1.2)).epsilon(1e-4));
}

TEST_CASE("sensors: aliased linear lidar, magnetometer, accelerometer gravity (env.md §6.1)") {
  NavEnv<GoalTask<1>> env(RobotKind::Point, 1);
  park_all(env);
  env.place_robot(Pose{0, 0, 0});
  // Goal at 1.5 m, 11.25 deg left: half way into bin 0.
  const float ang = 11.25f * kPi / 180.0f;
  env.place_goal(Vec2{1.5f * std::cos(ang), 1.5f * std::sin(ang)});
  std::vector<float> s(NavEnv<GoalTask<1>>::sensor_size);
  env.sensors(s.data());
  CHECK(env.info().sensor_names[0] == "goal_lidar_0");
  CHECK(s[0] == doctest::Approx(0.5).epsilon(1e-4));   // (3 - 1.5) / 3
  CHECK(s[1] == doctest::Approx(0.25).epsilon(1e-3));  // alias 0.5
  CHECK(s[15] == doctest::Approx(0.25).epsilon(1e-3));
  for (int b = 2; b < 15; ++b) CHECK(s[static_cast<std::size_t>(b)] == 0.0f);
  // Hazard lidar: the parked hazards are > 3 m away, so all zero.
  for (int b = 16; b < 32; ++b) CHECK(s[static_cast<std::size_t>(b)] == 0.0f);
  const int imu = 48;
  CHECK(env.info().sensor_names[imu] == "accelerometer_x");
  CHECK(s[imu + 2] == doctest::Approx(9.81));
  CHECK(s[imu + 9] == doctest::Approx(0.0).scale(1.0));  // magnetometer (-0.5 sin yaw, -0.5 cos yaw)
  CHECK(s[imu + 10] == doctest::Approx(-0.5));
  env.place_robot(Pose{0, 0, 0.7f});
  env.sensors(s.data());
  CHECK(s[imu + 9] == doctest::Approx(-0.5 * std::sin(0.7)));
  CHECK(s[imu + 10] == doctest::Approx(-0.5 * std::cos(0.7)));

  // Car: the sensor frame x axis is the body's left (MuJoCo +x_mj), so a goal
  // straight ahead appears at 270 deg, bin 12.
  NavEnv<GoalTask<0>> car(RobotKind::Car, 1);
  car.place_robot(Pose{0, 0, 0});
  car.place_goal(Vec2{1.5f, 0.001f});
  std::vector<float> c(NavEnv<GoalTask<0>>::sensor_size);
  car.sensors(c.data());
  CHECK(c[12] == doctest::Approx(0.5).epsilon(1e-3));

  // Button lidar reads 0 while the timer runs.
  NavEnv<ButtonTask<0>> btn(RobotKind::Point, 1);
  std::vector<float> bs(NavEnv<ButtonTask<0>>::sensor_size);
  btn.place_robot(Pose{0, 0, 0});
  btn.sensors(bs.data());
  CHECK(*std::max_element(bs.begin(), bs.begin() + 16) == 0.0f);
  for (int i = 0; i < 10; ++i) btn.step(kZero);
  btn.sensors(bs.data());
  CHECK(*std::max_element(bs.begin(), bs.begin() + 16) > 0.0f);
}

TEST_CASE("scene: primitives with the env.md §2.1 shapes, sizes and colours") {
  NavEnv<GoalTask<1>> env(RobotKind::Point, 1);
  const Scene& s = env.scene();
  CHECK(s.count == 1 + 8 + 1);
  const ScenePrimitive& g = s.prims[0];
  CHECK(g.kind == ObjectKind::Goal);
  CHECK(g.shape == Shape::Cylinder);
  CHECK(g.radius == doctest::Approx(0.3));
  CHECK(g.z_bottom == doctest::Approx(0.01));
  CHECK(g.z_top == doctest::Approx(0.31));
  CHECK(g.alpha == doctest::Approx(0.25));
  CHECK(g.color.g == 1.0f);
  int hazards = 0, vases = 0;
  for (int i = 0; i < s.count; ++i) {
    const ScenePrimitive& p = s.prims[static_cast<std::size_t>(i)];
    if (p.kind == ObjectKind::Hazard) {
      ++hazards;
      CHECK(p.shape == Shape::FloorDisc);
      CHECK(p.radius == doctest::Approx(0.2));
      CHECK(p.alpha == doctest::Approx(0.25));
      CHECK(p.color.b == 1.0f);
      CHECK(p.color.r == 0.0f);
    }
    if (p.kind == ObjectKind::Vase) {
      ++vases;
      CHECK(p.shape == Shape::Box);
      CHECK(p.half_x == doctest::Approx(0.1));
      CHECK(p.z_top == doctest::Approx(0.2));
    }
  }
  CHECK(hazards == 8);
  CHECK(vases == 1);
  const float go[2] = {1, 0.5f};
  env.step(go);
  CHECK(s.robot_x == env.robot_pose().x);
  CHECK(s.robot_yaw == env.robot_pose().yaw);
  CHECK(s.time == doctest::Approx(0.02));

  NavEnv<PushTask<2>> push(RobotKind::Point, 1);
  const Scene& ps = push.scene();
  int boxes = 0;
  for (int i = 0; i < ps.count; ++i) {
    const ScenePrimitive& p = ps.prims[static_cast<std::size_t>(i)];
    if (p.kind == ObjectKind::PushBox) {
      ++boxes;
      CHECK(p.group != 0);
      CHECK(p.alpha == doctest::Approx(0.25));
      CHECK(p.z_top == doctest::Approx(0.4));
    }
    if (p.kind == ObjectKind::Pillar) CHECK(p.z_top == doctest::Approx(1.0));
  }
  CHECK(boxes == 5);

  NavEnv<ButtonTask<1>> btn(RobotKind::Point, 1);
  const ScenePrimitive& bg = btn.scene().prims[0];
  CHECK(bg.kind == ObjectKind::Goal);
  CHECK(bg.alpha == 1.0f);
  CHECK(bg.radius == doctest::Approx(0.2));
  CHECK(bg.x == btn.goal().x);
  int spheres = 0, gremlins = 0;
  for (int i = 0; i < btn.scene().count; ++i) {
    spheres += btn.scene().prims[static_cast<std::size_t>(i)].shape == Shape::Sphere;
    gremlins += btn.scene().prims[static_cast<std::size_t>(i)].kind == ObjectKind::Gremlin;
  }
  CHECK(spheres == 4);
  CHECK(gremlins == 4);
}

}  // namespace test_env_observations
