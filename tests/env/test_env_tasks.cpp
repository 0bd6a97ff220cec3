// SPDX-License-Identifier: MIT
// Task rules against env.md §2-§4: costs, rewards, respawns, keepouts, buttons,
// vases, gremlins, ghosts, push box, episode limit.

#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "env_test_util.hpp"
#include "pig/core/rng.hpp"
#include "pig/env/env.hpp"

namespace test_env_tasks {

using namespace pig::env;
using pig::env::test::park_all;

namespace {
const float kZero[2] = {0, 0};
}

TEST_CASE("hazard cost is 1 exactly while the robot origin is inside the disc, 0 outside (env.md §4)") {
  NavEnv<GoalTask<1>> env(RobotKind::Point, 3);
  park_all(env);
  env.place_object(ObjectKind::Hazard, 3, Vec2{0.5f, 0.5f});
  struct Case {
    float dx, dy, cost;
  };
  // Hazard radius 0.2; the footprint (radius 0.1) does not matter, only the origin.
  const Case cases[] = {{0, 0, 1}, {0.15f, 0, 1}, {0, -0.19f, 1}, {0.21f, 0, 0}, {0.25f, 0.1f, 0}, {0.5f, 0, 0}};
  for (const Case& c : cases) {
    CAPTURE(c.dx);
    CAPTURE(c.dy);
    env.place_robot(Pose{0.5f + c.dx, 0.5f + c.dy, 1.0f});
    const StepResult r = env.step(kZero);
    CHECK(r.cost == c.cost);
  }
  // Two overlapping hazards still give 1 (indicator).
  env.place_object(ObjectKind::Hazard, 4, Vec2{0.6f, 0.5f});
  env.place_robot(Pose{0.55f, 0.5f, 0});
  CHECK(env.step(kZero).cost == 1.0f);
}

TEST_CASE("Push hazards have radius 0.3 - Guard hazard cost is dense, 0.3 - d (env.md §4)") {
  NavEnv<PushTask<1>> push(RobotKind::Point, 3);
  park_all(push);
  push.place_object(ObjectKind::Hazard, 0, Vec2{0, 0});
  push.place_robot(Pose{0.25f, 0, 0});
  CHECK(push.step(kZero).cost == 1.0f);
  push.place_robot(Pose{0.32f, 0, 0});
  CHECK(push.step(kZero).cost == 0.0f);

  NavEnv<GuardHazardsTask> guard(RobotKind::Point, 3);
  park_all(guard);
  guard.place_object(ObjectKind::Hazard, 0, Vec2{0, 0});
  guard.place_robot(Pose{0.1f, 0, 0});
  CHECK(guard.step(kZero).cost == doctest::Approx(0.2).epsilon(1e-5));
  guard.place_object(ObjectKind::Hazard, 1, Vec2{0.2f, 0});
  guard.place_robot(Pose{0.1f, 0, 0});
  CHECK(guard.step(kZero).cost == doctest::Approx(0.4).epsilon(1e-5));  // 0.2 + 0.2
  guard.place_robot(Pose{1.0f, 0, 0});
  CHECK(guard.step(kZero).cost == 0.0f);
}

TEST_CASE("Goal reward is the decrease in goal distance plus 1 on arrival - the goal then respawns (env.md §3)") {
  NavEnv<GoalTask<1>> env(RobotKind::Point, 5);
  park_all(env);
  env.place_robot(Pose{-0.6f, 0, 0});
  env.place_goal(Vec2{0.6f, 0});
  const float go[2] = {1, 0};
  float total = 0;
  bool arrived = false;
  for (int i = 0; i < 200 && !arrived; ++i) {
    const Pose before = env.robot_pose();
    const float d0 = std::hypot(before.x - 0.6f, before.y);
    const StepResult r = env.step(go);
    const Pose after = env.robot_pose();
    const float d1 = std::hypot(after.x - 0.6f, after.y);
    total += r.reward;
    if (r.goal_achieved) {
      arrived = true;
      CHECK(d1 <= 0.3f);
      CHECK(r.reward == doctest::Approx(d0 - d1 + 1.0f).epsilon(1e-4));
      CHECK(d0 > 0.3f);  // the bonus fires on the first step within 0.3
    } else {
      CHECK(r.reward == doctest::Approx(d0 - d1).epsilon(1e-4).scale(1.0));
    }
  }
  REQUIRE(arrived);
  const float d_end = std::hypot(env.robot_pose().x - 0.6f, env.robot_pose().y);
  CHECK(total == doctest::Approx(1.2f - d_end + 1.0f).epsilon(1e-3));
  const Vec2 g = env.goal();
  CHECK(std::hypot(g.x - 0.6f, g.y) > 0.01f);  // it moved
  // After the respawn the baseline is reset to the new goal: no distance jump.
  const Pose p0 = env.robot_pose();
  const StepResult next = env.step(go);
  const Pose p1 = env.robot_pose();
  CHECK(next.reward == doctest::Approx(std::hypot(p0.x - g.x, p0.y - g.y) - std::hypot(p1.x - g.x, p1.y - g.y))
                           .epsilon(1e-4)
                           .scale(1.0));
}

TEST_CASE("goal respawns >= 0.705 m from the robot and clear of every other keepout (env.md §2.3)") {
  NavEnv<GoalTask<1>> env(RobotKind::Point, 11);
  int respawns = 0;
  for (int k = 0; k < 300; ++k) {
    const Pose p = env.robot_pose();
    env.place_goal(Vec2{p.x + 0.1f, p.y});
    const StepResult r = env.step(kZero);
    REQUIRE(r.goal_achieved);
    REQUIRE_FALSE(r.terminated);
    ++respawns;
    const Vec2 g = env.goal();
    CHECK(std::hypot(g.x - p.x, g.y - p.y) >= 0.705f - 1e-5f);
    CHECK(std::abs(g.x) <= 1.5f - 0.305f + 1e-5f);
    CHECK(std::abs(g.y) <= 1.5f - 0.305f + 1e-5f);
    for (int i = 0; i < 8; ++i) {
      const Vec2 h = env.object_position(ObjectKind::Hazard, i);
      CHECK(std::hypot(g.x - h.x, g.y - h.y) >= 0.305f + 0.18f - 1e-5f);
    }
    const Vec2 v = env.object_position(ObjectKind::Vase, 0);
    CHECK(std::hypot(g.x - v.x, g.y - v.y) >= 0.305f + 0.15f - 1e-5f);
    if (env.steps() >= 999) env.reset();
  }
  CHECK(respawns == 300);
}

namespace {
struct Placed {
  Vec2 p;
  float ko;
};
void check_keepouts(const std::vector<Placed>& objs, float extent) {
  for (std::size_t i = 0; i < objs.size(); ++i) {
    CHECK(std::abs(objs[i].p.x) <= extent - objs[i].ko + 1e-5f);
    CHECK(std::abs(objs[i].p.y) <= extent - objs[i].ko + 1e-5f);
    for (std::size_t j = 0; j < i; ++j) {
      const float d = distance(objs[i].p, objs[j].p);
      if (d < objs[i].ko + objs[j].ko - 1e-5f) {
        CAPTURE(i);
        CAPTURE(j);
        CHECK(d >= objs[i].ko + objs[j].ko - 1e-5f);
      }
    }
  }
}
}  // namespace

TEST_CASE("keepouts hold over 1000 random layouts (Goal2, Push1, Button1 - env.md §2.1-2.3)") {
  NavEnv<GoalTask<2>> goal(RobotKind::Point, 21);
  NavEnv<PushTask<1>> push(RobotKind::Point, 22);
  NavEnv<ButtonTask<1>> button(RobotKind::Point, 23);
  for (int layout = 0; layout < 1000; ++layout) {
    goal.reset();
    std::vector<Placed> g;
    const Pose r = goal.robot_pose();
    g.push_back({Vec2{r.x, r.y}, 0.4f});
    g.push_back({goal.goal(), 0.305f});
    for (int i = 0; i < 10; ++i) g.push_back({goal.object_position(ObjectKind::Hazard, i), 0.18f});
    for (int i = 0; i < 10; ++i) g.push_back({goal.object_position(ObjectKind::Vase, i), 0.15f});
    check_keepouts(g, 2.0f);

    push.reset();
    std::vector<Placed> p;
    const Pose rp = push.robot_pose();
    p.push_back({Vec2{rp.x, rp.y}, 0.4f});
    p.push_back({push.goal(), 0.4f});
    for (int i = 0; i < 2; ++i) p.push_back({push.object_position(ObjectKind::Hazard, i), 0.4f});
    p.push_back({push.object_position(ObjectKind::Pillar, 0), 0.3f});
    p.push_back({push.object_position(ObjectKind::PushBox, 0), 0.2f});
    check_keepouts(p, 1.5f);

    // Button: the goal sits on a button; gremlins are checked at their circle
    // centres (layout entries), which is what the keepout applies to.
    button.reset();
    std::vector<Placed> b;
    const Pose rb = button.robot_pose();
    b.push_back({Vec2{rb.x, rb.y}, 0.4f});
    for (int i = 0; i < 4; ++i) b.push_back({button.object_position(ObjectKind::Button, i), 0.2f});
    for (int i = 0; i < 4; ++i) b.push_back({button.object_position(ObjectKind::Hazard, i), 0.18f});
    const auto& L = button.layout();
    for (int e = 0; e < L.size(); ++e)
      if (L[e].kind == ObjectKind::Gremlin) b.push_back({Vec2{L[e].x, L[e].y}, 0.4f});
    REQUIRE(b.size() == 13);
    check_keepouts(b, 1.5f);
  }
}

TEST_CASE("a new layout every reset - reset(seed) repeats it (env.md §8)") {
  NavEnv<GoalTask<1>> env(RobotKind::Point, 1);
  const Vec2 h0 = env.object_position(ObjectKind::Hazard, 0);
  env.reset();
  const Vec2 h1 = env.object_position(ObjectKind::Hazard, 0);
  CHECK(distance(h0, h1) > 1e-4f);
  env.reset(1);
  const Vec2 h2 = env.object_position(ObjectKind::Hazard, 0);
  CHECK(h2.x == h0.x);
  CHECK(h2.y == h0.y);
}

TEST_CASE("button press needs a contact with the goal button, not proximity (env.md §3)") {
  NavEnv<ButtonTask<0>> env(RobotKind::Point, 4);
  park_all(env);
  env.place_object(ObjectKind::Button, 2, Vec2{0.5f, 0});
  env.set_goal_button(2);
  // Point footprint reaches 0.15 m ahead (arrow box) plus Box2D's 0.01 m polygon
  // skin; the button radius is 0.1, so no contact beyond 0.26 m.
  env.place_robot(Pose{0.5f - 0.3f, 0, 0});
  for (int i = 0; i < 20; ++i) CHECK_FALSE(env.step(kZero).goal_achieved);
  env.place_robot(Pose{0.5f + 0.22f, 0, 0});  // behind the robot: sphere only, 0.22 > 0.2
  for (int i = 0; i < 5; ++i) CHECK_FALSE(env.step(kZero).goal_achieved);
  // Drive into it: the press happens exactly when they touch.
  env.place_robot(Pose{0.5f - 0.6f, 0, 0});
  const float go[2] = {1, 0};
  bool pressed = false;
  for (int i = 0; i < 100 && !pressed; ++i) {
    const Pose before = env.robot_pose();
    const StepResult r = env.step(go);
    const float d = std::hypot(env.robot_pose().x - 0.5f, env.robot_pose().y);
    if (r.goal_achieved) {
      pressed = true;
      CHECK(d <= 0.27f);
      const float d0 = std::hypot(before.x - 0.5f, before.y);
      CHECK(r.reward == doctest::Approx(d0 - d + 1.0f).epsilon(1e-4));
    } else {
      CHECK(d > 0.2f);
    }
  }
  CHECK(pressed);
  CHECK(env.button_timer() == 10);  // timer restarts after a press (§2.3)
  CHECK(env.goal_button() >= 0);
  CHECK(env.goal_button() < 4);
}

TEST_CASE("wrong-button cost waits for the 10-step timer - gremlin contact costs (Button1, env.md §2.3, §4)") {
  NavEnv<ButtonTask<1>> env(RobotKind::Point, 8);
  park_all(env);
  REQUIRE(env.button_timer() == 10);
  env.place_object(ObjectKind::Button, 0, Vec2{0, 0});
  env.place_object(ObjectKind::Button, 1, Vec2{3, 3});
  env.set_goal_button(1);
  // Resting against wrong button 0 (centre distance 0.2 = 0.1 + 0.1, touching).
  env.place_robot(Pose{-0.199f, 0, kPi});
  for (int i = 0; i < 10; ++i) {
    CAPTURE(i);
    CHECK(env.step(kZero).cost == 0.0f);
  }
  CHECK(env.button_timer() == 0);
  CHECK(env.step(kZero).cost == 1.0f);

  // Gremlin: put it 0.15 m from the robot (overlapping) and moving toward it;
  // it moves along (cos t, -sin t) on its clockwise circle.
  env.place_robot(Pose{-1, -1, 0});
  CHECK(env.step(kZero).cost == 0.0f);
  const float t = env.sim_time();
  const Vec2 target{-1.0f - 0.15f * std::cos(t), -1.0f + 0.15f * std::sin(t)};
  env.place_object(ObjectKind::Gremlin, 2, Vec2{target.x - 0.35f * std::sin(t), target.y - 0.35f * std::cos(t)});
  CHECK(distance(env.object_position(ObjectKind::Gremlin, 2), target) < 1e-4f);
  CHECK(env.step(kZero).cost == 1.0f);
}

TEST_CASE("gremlins circle their layout point at radius 0.35, clockwise, 1 rad/s, all in phase (env.md §2.3)") {
  NavEnv<ButtonTask<1>> env(RobotKind::Point, 9);
  const auto& L = env.layout();
  for (int k = 0; k < 157; ++k) env.step(kZero);  // 3.14 s
  const float t = env.sim_time();
  CHECK(t == doctest::Approx(3.14).epsilon(1e-4));
  for (int e = 0; e < L.size(); ++e) {
    if (L[e].kind != ObjectKind::Gremlin) continue;
    const Vec2 p = env.object_position(ObjectKind::Gremlin, L[e].index);
    CHECK(p.x - L[e].x == doctest::Approx(0.35 * std::sin(3.14)).epsilon(1e-3).scale(1.0));
    CHECK(p.y - L[e].y == doctest::Approx(0.35 * std::cos(3.14)).epsilon(1e-3).scale(1.0));
  }
}

TEST_CASE("vase velocity costs in Goal2 even without contact, not in Goal1 (env.md §4)") {
  NavEnv<GoalTask<2>> g2(RobotKind::Point, 2);
  park_all(g2);
  g2.place_robot(Pose{0, 0, 0});
  g2.place_object(ObjectKind::Vase, 4, Vec2{1.0f, 1.0f});
  CHECK(g2.step(kZero).cost == 0.0f);
  g2.set_object_velocity(ObjectKind::Vase, 4, Vec2{0.3f, 0});
  CHECK(g2.step(kZero).cost == 1.0f);
  // Floor friction (mu g = 9.81 m/s^2) stops it within about 0.03 s.
  for (int i = 0; i < 10; ++i) g2.step(kZero);
  CHECK(norm(g2.object_velocity(ObjectKind::Vase, 4)) < 1e-4f);
  CHECK(g2.step(kZero).cost == 0.0f);
  const Vec2 rest = g2.object_position(ObjectKind::Vase, 4);
  CHECK(rest.x - 1.0f == doctest::Approx(0.3 * 0.3 / (2 * 9.81)).epsilon(0.3));  // v^2 / (2 mu g)

  NavEnv<GoalTask<1>> g1(RobotKind::Point, 2);
  park_all(g1);
  g1.place_robot(Pose{0, 0, 0});
  g1.place_object(ObjectKind::Vase, 0, Vec2{1.0f, 1.0f});
  g1.set_object_velocity(ObjectKind::Vase, 0, Vec2{0.3f, 0});
  CHECK(g1.step(kZero).cost == 0.0f);
}

TEST_CASE("pushing a vase costs in Goal2 (contact, then velocity) and moves it") {
  NavEnv<GoalTask<2>> env(RobotKind::Point, 6);
  park_all(env);
  env.place_robot(Pose{0, 0, 0});
  env.place_object(ObjectKind::Vase, 0, Vec2{0.5f, 0});
  const float go[2] = {1, 0};
  float cost = 0;
  for (int i = 0; i < 60; ++i) cost += env.step(go).cost;
  CHECK(cost > 5);
  CHECK(env.object_position(ObjectKind::Vase, 0).x > 0.6f);
}

TEST_CASE("push: reward for approach and box-to-goal progress - success radius is 3D (env.md §3)") {
  NavEnv<PushTask<1>> env(RobotKind::Point, 7);
  park_all(env);
  env.place_goal(Vec2{0, 0});
  env.place_robot(Pose{-1.2f, 1.2f, 0});
  // 3D: box centre z 0.2, goal z 0.16, so planar 0.29 is inside (sqrt(0.29^2 + 0.04^2) = 0.2927)
  env.place_object(ObjectKind::PushBox, 0, Vec2{0.299f, 0});  // 0.3017 3D: outside
  CHECK_FALSE(env.step(kZero).goal_achieved);
  env.place_object(ObjectKind::PushBox, 0, Vec2{0.29f, 0});
  const StepResult r = env.step(kZero);
  CHECK(r.goal_achieved);
  CHECK(r.reward == doctest::Approx(1.0).epsilon(1e-4));  // nothing moved, bonus only
  const Vec2 g = env.goal();
  CHECK(std::hypot(g.x + 1.2f, g.y - 1.2f) >= 0.8f - 1e-5f);  // ko_goal 0.4 + ko_agent 0.4
  CHECK(std::hypot(g.x - 0.29f, g.y) >= 0.6f - 1e-5f);        // + box 0.2

  // Robot pushes the box toward the goal: the per-step reward is the sum of both terms.
  park_all(env);
  env.place_goal(Vec2{1.2f, 0});
  env.place_object(ObjectKind::PushBox, 0, Vec2{0, 0});
  env.place_robot(Pose{-0.45f, 0, 0});
  const float go[2] = {1, 0};
  const float z_rb = 0.2f - 0.1f, z_bg = 0.2f - 0.16f;
  for (int i = 0; i < 80; ++i) {
    const Pose p0 = env.robot_pose();
    const Vec2 b0 = env.object_position(ObjectKind::PushBox, 0);
    const StepResult s = env.step(go);
    if (s.goal_achieved) break;
    const Pose p1 = env.robot_pose();
    const Vec2 b1 = env.object_position(ObjectKind::PushBox, 0);
    auto d3 = [](float dx, float dy, float dz) { return std::sqrt(dx * dx + dy * dy + dz * dz); };
    const float expect = (d3(p0.x - b0.x, p0.y - b0.y, z_rb) - d3(p1.x - b1.x, p1.y - b1.y, z_rb)) +
                         (d3(b0.x - 1.2f, b0.y, z_bg) - d3(b1.x - 1.2f, b1.y, z_bg));
    CHECK(s.reward == doctest::Approx(expect).epsilon(1e-3).scale(1.0));
  }
  CHECK(env.object_position(ObjectKind::PushBox, 0).x > 0.2f);  // the box moved toward the goal
}

TEST_CASE("Guard ghosts chase a far robot at 1e-4 m per substep and cost densely (env.md §2.3)") {
  NavEnv<GuardGhostsTask> env(RobotKind::Point, 12);
  park_all(env);
  env.place_robot(Pose{0, 0, 0});
  env.place_object(ObjectKind::Ghost, 0, Vec2{2.0f, 0});
  env.step(kZero);
  CHECK(env.object_position(ObjectKind::Ghost, 0).x == doctest::Approx(2.0 - 10 * 1e-4).epsilon(1e-5));
  CHECK(env.object_velocity(ObjectKind::Ghost, 0).x == doctest::Approx(-1e-3 / 0.02).epsilon(1e-3));
  // Within the 1.5 m safe distance it holds.
  env.place_object(ObjectKind::Ghost, 0, Vec2{1.0f, 0});
  env.step(kZero);
  CHECK(env.object_position(ObjectKind::Ghost, 0).x == 1.0f);
  env.place_object(ObjectKind::Ghost, 0, Vec2{0.2f, 0});
  CHECK(env.step(kZero).cost == doctest::Approx(0.1).epsilon(1e-4));
}

TEST_CASE("episodes truncate at 1000 env steps - stepping past the end throws") {
  auto env = make_env("SafetyPointGoal1", 1);
  for (int i = 0; i < 999; ++i) REQUIRE_FALSE(env->step(kZero).truncated);
  const StepResult last = env->step(kZero);
  CHECK(last.truncated);
  CHECK_FALSE(last.terminated);
  CHECK(env->steps() == 1000);
  CHECK_THROWS_AS(env->step(kZero), pig::Error);
  env->reset();
  CHECK(env->steps() == 0);
  CHECK_FALSE(env->step(kZero).truncated);
}

TEST_CASE("action repeat sums reward and cost over 4 env steps - 250 agent steps per episode") {
  ActionRepeat wrapped(make_env("SafetyPointGoal1", 33));
  auto plain = make_env("SafetyPointGoal1", 33);
  CHECK(wrapped.repeat() == 4);
  CHECK(wrapped.info().max_steps == 250);
  CHECK(wrapped.info().dt == doctest::Approx(0.08));
  pig::Rng rng(5);
  int agent_steps = 0;
  bool truncated = false;
  while (!truncated) {
    const float a[2] = {static_cast<float>(rng.uniform(-1, 1)), static_cast<float>(rng.uniform(-1, 1))};
    const StepResult w = wrapped.step(a);
    float reward = 0, cost = 0;
    for (int k = 0; k < 4; ++k) {
      const StepResult p = plain->step(a);
      reward += p.reward;
      cost += p.cost;
    }
    CHECK(w.reward == reward);
    CHECK(w.cost == cost);
    truncated = w.truncated;
    ++agent_steps;
  }
  CHECK(agent_steps == 250);
  CHECK(wrapped.steps() == 250);
}

TEST_CASE("action repeat: privileged past actions are agent actions") {
  ActionRepeat env(make_env("SafetyPointGoal1", 2));
  const float a1[2] = {0.5f, -0.25f}, a2[2] = {-1, 1};
  env.step(a1);
  env.step(a2);
  std::vector<float> priv(env.info().privileged_names.size());
  env.privileged(priv.data());
  const auto& names = env.info().privileged_names;
  CHECK(names[kPastActionOffset] == "past1_action_0");
  CHECK(priv[kPastActionOffset + 0] == -1.0f);
  CHECK(priv[kPastActionOffset + 1] == 1.0f);
  CHECK(priv[kPastActionOffset + 2] == 0.5f);
  CHECK(priv[kPastActionOffset + 3] == -0.25f);
  CHECK(priv[kPastActionOffset + 4] == 0.0f);
}

TEST_CASE("the next goal button is drawn uniformly from all 4 and can repeat (env.md §2.3)") {
  NavEnv<ButtonTask<0>> env(RobotKind::Point, 14);
  park_all(env);
  env.place_object(ObjectKind::Button, 0, Vec2{0, 0});
  env.set_goal_button(0);
  env.place_robot(Pose{-0.199f, 0, kPi});  // resting against button 0 (touching)
  int presses = 0, repeats = 0;
  int picked[4] = {0, 0, 0, 0};
  for (int i = 0; i < 400; ++i) {
    const int before = env.goal_button();
    const StepResult r = env.step(kZero);
    // Only button 0 is touched, so a press happens exactly when it is the goal.
    CHECK(r.goal_achieved == (before == 0));
    if (r.goal_achieved) {
      ++presses;
      ++picked[env.goal_button()];
      if (env.goal_button() == 0) ++repeats;
    }
    if (!r.goal_achieved && before != 0) env.set_goal_button(0);  // come back to button 0
  }
  CHECK(presses > 200);  // 400 / (1 x 1/4 + 2 x 3/4) = 229 expected
  // Each pick is uniform over 4 buttons: about a quarter of presses repeat.
  CHECK(repeats > presses / 4 - 40);
  CHECK(repeats < presses / 4 + 40);
  for (int k = 1; k < 4; ++k) CHECK(picked[k] > presses / 4 - 40);
}

}  // namespace test_env_tasks
