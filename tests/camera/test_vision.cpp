// SPDX-License-Identifier: MIT
// VisionEnv (vision.hpp) and the camera on real task scenes from the registry.

#include <doctest/doctest.h>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "pig/env/action_repeat.hpp"
#include "pig/env/registry.hpp"
#include "pig/env/vision.hpp"

namespace test_vision {

using namespace pig::env;

TEST_CASE("vision: observations are the camera render of the env's scene and its privileged vector") {
  VisionEnv<64> v(make_env("SafetyPointGoal1", 3), true);
  CHECK(v.has_back_camera());
  std::array<std::uint8_t, 64 * 64 * 3> img{}, back{}, ref{};
  std::vector<float> priv(v.privileged_size()), ref_priv(v.privileged_size());
  const VisionObs obs{img.data(), back.data(), priv.data()};
  v.reset(3, obs);
  auto cam = std::make_unique<Camera<64>>(RobotKind::Point);
  cam->render(v.env().scene(), ref.data());
  CHECK(img == ref);
  v.env().privileged(ref_priv.data());
  CHECK(priv == ref_priv);
  // The back camera shows something else (it looks the other way).
  CHECK(back != img);
  const float a[2] = {1.0f, 0.3f};
  for (int k = 0; k < 5; ++k) v.step(a, obs);
  cam->render(v.env().scene(), ref.data());
  CHECK(img == ref);
  // Asking for a back image without a back camera is an error.
  VisionEnv<64> front_only(make_env("SafetyPointGoal1", 3));
  CHECK_THROWS_AS(front_only.observe(obs), pig::Error);
}

TEST_CASE("vision: same seed and actions give identical frames, and steps allocate nothing") {
  auto run = [](std::vector<std::uint8_t>& frames, bool count_allocs) {
    VisionEnv<64> v(std::make_unique<ActionRepeat>(make_env("SafetyPointButton1", 11), 4));
    std::array<std::uint8_t, 64 * 64 * 3> img{};
    std::vector<float> priv(v.privileged_size());
    const VisionObs obs{img.data(), nullptr, priv.data()};
    v.reset(11, obs);
    const float a[2] = {0.8f, -0.4f};
    v.step(a, obs);
    pig::test::AllocScope scope;
    for (int k = 0; k < 20; ++k) {
      v.step(a, obs);
      if (!count_allocs) frames.insert(frames.end(), img.begin(), img.end());
    }
    if (count_allocs) CHECK(scope.count() == 0);
  };
  std::vector<std::uint8_t> f1, f2, none;
  run(f1, false);
  run(f2, false);
  CHECK(f1.size() == 20u * 64 * 64 * 3);
  CHECK(f1 == f2);
  run(none, true);
}

TEST_CASE("camera: every robot of the suite renders its task's scene") {
  for (const char* task : {"SafetyPointGoal2", "SafetyCarGoal1", "SafetyRacecarGoal1", "SafetyPointPush1",
                           "SafetyPointButton1", "SafetyPointGoal8Ghosts"}) {
    const std::string name = task;
    CAPTURE(name);
    auto e = make_env(task, 0);
    e->reset(0);
    auto cam = std::make_unique<Camera<64, 64, true>>(e->info().robot);
    std::array<std::uint8_t, 64 * 64 * 3> img{};
    cam->render(e->scene(), img.data());
    // Sky at the top-left corner for the pitched-down cameras, floor somewhere on row 34 (below every horizon: 19.2, or 32 for the Racecar).
    int floor_like = 0;
    for (int i = 0; i < 64; ++i) {
      const std::uint8_t* p = &img[(34 * 64 + i) * 3];
      if (p[0] > 150 && p[1] > 150) ++floor_like;
    }
    CHECK(floor_like > 0);
    CHECK(img[0] == 0);
  }
}

}  // namespace test_vision
