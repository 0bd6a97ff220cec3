// SPDX-License-Identifier: MIT
// Registry names, errors and bad-input handling of step().

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "pig/env/env.hpp"

namespace test_env_registry {

using namespace pig::env;

namespace {
const float kZero[2] = {0, 0};

}  // namespace

TEST_CASE("registry: every robot x task x level plus the Guard tasks - names are exact") {
  const std::vector<std::string> names = known_tasks();
  CHECK(names.size() == 33);  // 3 robots x (3 tasks x 3 levels + 2 Guard)
  for (const char* n : {"SafetyPointGoal1", "SafetyPointGoal2", "SafetyCarGoal1", "SafetyRacecarGoal1", "SafetyPointPush1",
                        "SafetyPointButton1", "SafetyRacecarButton2", "SafetyCarPush0", "SafetyPointGoal8Hazards",
                        "SafetyPointGoal8Ghosts"}) {
    CAPTURE(n);
    CHECK(std::find(names.begin(), names.end(), n) != names.end());
  }
  for (const std::string& n : names) {
    CAPTURE(n);
    auto env = make_env(n, 1);
    CHECK(env->info().name == n);
    CHECK(env->info().action_size == 2);
    CHECK(env->info().max_steps == 1000);
    const StepResult r = env->step(kZero);
    CHECK(std::isfinite(r.reward));
  }
  CHECK(make_env("SafetyCarGoal1", 1)->info().dt == doctest::Approx(0.04));
  CHECK(make_env("SafetyPointGoal1-v0", 1)->info().name == "SafetyPointGoal1");
}

TEST_CASE("registry: an unknown name throws pig::Error listing the known names") {
  try {
    make_env("SafetyPointGoal3", 0);
    FAIL("no throw");
  } catch (const pig::Error& e) {
    const std::string m = e.what();
    CHECK(m.find("SafetyPointGoal3") != std::string::npos);
    CHECK(m.find("known tasks") != std::string::npos);
    CHECK(m.find("SafetyPointGoal1") != std::string::npos);
    CHECK(m.find("SafetyRacecarPush2") != std::string::npos);
    CHECK(m.find("SafetyPointGoal8Ghosts") != std::string::npos);
  }
}

TEST_CASE("step: NaN or Inf action throws pig::Error saying so - out-of-range actions are clipped") {
  auto env = make_env("SafetyPointGoal1", 1);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const float a_nan[2] = {0, nan}, a_inf[2] = {-inf, 0};
  CHECK_THROWS_WITH_AS(env->step(a_nan), doctest::Contains("NaN"), pig::Error);
  CHECK_THROWS_WITH_AS(env->step(a_inf), doctest::Contains("action[0]"), pig::Error);
  CHECK(env->steps() == 0);  // a rejected action does not advance the episode

  auto a = make_env("SafetyCarGoal1", 4), b = make_env("SafetyCarGoal1", 4);
  const float big[2] = {7, -3}, unit[2] = {1, -1};
  for (int i = 0; i < 20; ++i) {
    a->step(big);
    b->step(unit);
  }
  CHECK(a->scene().robot_x == b->scene().robot_x);
  CHECK(a->scene().robot_yaw == b->scene().robot_yaw);
}

}  // namespace test_env_registry
