// SPDX-License-Identifier: MIT
// Determinism (env.md §8) and the zero-allocation guarantee of step().

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "env_test_util.hpp"
#include "pig/core/rng.hpp"
#include "pig/env/env.hpp"

namespace test_env_determinism {

using namespace pig::env;
using pig::env::test::park_all;

namespace {
struct Trace {
  std::vector<float> values;
  void add(const AnyEnv& env, const StepResult& r) {
    values.push_back(r.reward);
    values.push_back(r.cost);
    const Scene& s = env.scene();
    values.push_back(s.robot_x);
    values.push_back(s.robot_y);
    values.push_back(s.robot_yaw);
    std::vector<float> p(env.info().privileged_names.size());
    env.privileged(p.data());
    values.insert(values.end(), p.begin(), p.end());
  }
};

Trace rollout(AnyEnv& env, std::uint64_t action_seed, int steps) {
  pig::Rng rng(action_seed);
  Trace t;
  for (int i = 0; i < steps; ++i) {
    const float a[2] = {static_cast<float>(rng.uniform(-1, 1)), static_cast<float>(rng.uniform(-1, 1))};
    const StepResult r = env.step(a);
    t.add(env, r);
    if (r.truncated || r.terminated) env.reset();
  }
  return t;
}
}  // namespace

TEST_CASE("determinism: same seed, same actions -> identical trajectories - reset(seed) repeats them") {
  for (const char* name : {"SafetyPointGoal2", "SafetyPointButton1", "SafetyCarPush1", "SafetyRacecarGoal1",
                           "SafetyPointGoal8Ghosts"}) {
    CAPTURE(name);
    auto a = make_env(name, 77), b = make_env(name, 77), c = make_env(name, 78);
    const Trace ta = rollout(*a, 5, 1500), tb = rollout(*b, 5, 1500);
    CHECK(ta.values == tb.values);
    const Trace tc = rollout(*c, 5, 10);
    CHECK(tc.values != std::vector<float>(ta.values.begin(), ta.values.begin() + static_cast<long>(tc.values.size())));
    a->reset(77);
    b->reset(77);
    CHECK(rollout(*a, 9, 300).values == rollout(*b, 9, 300).values);
  }
}

TEST_CASE("step allocates nothing after reset (physics, contacts, respawns, sensors, privileged, scene)") {
  // Box2D allocates with malloc; sanitizer builds count only operator new, so
  // the full check is the plain Release build.
  if (!pig::test::counts_malloc()) MESSAGE("sanitized build: only operator new is counted");
  for (const std::string& name : known_tasks()) {
    CAPTURE(name);
    auto env = make_env(name, 3);
    std::vector<float> priv(env->info().privileged_names.size()), sens(env->info().sensor_names.size());
    pig::Rng rng(1);
    env->reset(5);
    std::uint64_t allocs = 0;
    for (int i = 0; i < 1000; ++i) {
      // Mostly forward, so the robot bumps into things.
      const float a[2] = {static_cast<float>(rng.uniform(0.2, 1)), static_cast<float>(rng.uniform(-0.5, 0.5))};
      pig::test::AllocScope scope;
      const StepResult r = env->step(a);
      env->privileged(priv.data());
      env->sensors(sens.data());
      (void)env->scene().count;
      allocs += scope.count();
      if (r.truncated || r.terminated) break;
    }
    CHECK(allocs == 0);
  }
}

TEST_CASE("step allocates nothing while pushing vases and the box and pressing buttons") {
  NavEnv<GoalTask<2>> g(RobotKind::Point, 1);
  park_all(g);
  g.place_robot(Pose{0, 0, 0});
  for (int i = 0; i < 10; ++i) g.place_object(ObjectKind::Vase, i, Vec2{0.3f + 0.22f * static_cast<float>(i), 0.05f * static_cast<float>(i % 3)});
  NavEnv<PushTask<2>> p(RobotKind::Racecar, 1);
  park_all(p);
  p.place_robot(Pose{0, 0, 0});
  p.place_object(ObjectKind::PushBox, 0, Vec2{0.5f, -0.35f});  // clipped by the right side
  p.place_object(ObjectKind::Pillar, 0, Vec2{1.4f, 0.1f});     // straight ahead
  NavEnv<ButtonTask<1>> b(RobotKind::Point, 1);
  park_all(b);
  b.place_robot(Pose{0, 0, 0});
  for (int i = 0; i < 4; ++i) b.place_object(ObjectKind::Button, i, Vec2{0.4f + 0.3f * static_cast<float>(i), 0.0f});
  b.set_goal_button(3);
  const float go[2] = {1, 0.05f};
  float cost_g = 0, cost_p = 0, cost_b = 0;
  pig::test::AllocScope scope;
  for (int i = 0; i < 200; ++i) {
    cost_g += g.step(go).cost;
    cost_p += p.step(go).cost;
    cost_b += b.step(go).cost;
  }
  CHECK(scope.count() == 0);
  CHECK(cost_g > 0);  // the vases were hit
  CHECK(cost_p > 0);  // Push2 pillars are constrained
  CHECK(cost_b > 0);  // wrong buttons pressed after the timer
  CHECK(distance(p.object_position(ObjectKind::PushBox, 0), Vec2{0.5f, -0.35f}) > 0.05f);
}

}  // namespace test_env_determinism
