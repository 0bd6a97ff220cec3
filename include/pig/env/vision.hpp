// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// VisionEnv: a task plus its first-person camera(s), producing what PIGDreamer
/// trains on (env.md §0): after every reset and step, the 64x64 image rendered
/// from the robot's camera (optionally the backward `image2` too) and the
/// privileged vector of env.md §7, written into buffers the caller owns.
///
/// Wrap the task in ActionRepeat (action_repeat.hpp) first to get PIGDreamer's
/// 4 env steps per agent step: the image is then rendered once, after the last
/// repeat, as SafeDreamer does. step() allocates nothing once the wrapped
/// env's step() does not.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <utility>

#include "pig/core/error.hpp"
#include "pig/env/any_env.hpp"
#include "pig/env/camera.hpp"

namespace pig::env {

/// Caller-owned observation buffers. Null members are skipped.
struct VisionObs {
  std::uint8_t* image = nullptr;       ///< H x W x 3 uint8, front camera (`vision`)
  std::uint8_t* image_back = nullptr;  ///< H x W x 3 uint8, back camera (`vision_back`); needs back_camera
  float* privileged = nullptr;         ///< privileged_size() floats (env.md §7)
};

template <int W = 64, int H = W, bool Supersample = false>
class VisionEnv {
 public:
  using Cam = Camera<W, H, Supersample>;
  static constexpr std::size_t image_bytes = Cam::image_bytes;

  /// Takes ownership of `env`. With back_camera, also renders `vision_back`.
  explicit VisionEnv(std::unique_ptr<AnyEnv> env, bool back_camera = false) : env_(std::move(env)) {
    PIG_CHECK(env_ != nullptr, "VisionEnv: null env");
    front_ = std::make_unique<Cam>(env_->info().robot, CameraView::Front);
    if (back_camera) back_ = std::make_unique<Cam>(env_->info().robot, CameraView::Back);
  }

  const TaskInfo& info() const { return env_->info(); }
  std::size_t privileged_size() const { return env_->info().privileged_names.size(); }
  bool has_back_camera() const { return back_ != nullptr; }
  AnyEnv& env() { return *env_; }
  const AnyEnv& env() const { return *env_; }

  /// New episode from `seed` (same seed, same layout), then observe.
  void reset(std::uint64_t seed, const VisionObs& obs) {
    env_->reset(seed);
    observe(obs);
  }
  /// New episode continuing the env's RNG stream, then observe.
  void reset(const VisionObs& obs) {
    env_->reset();
    observe(obs);
  }
  /// One (possibly action-repeated) step, then observe.
  StepResult step(const float* action, const VisionObs& obs) {
    const StepResult r = env_->step(action);
    observe(obs);
    return r;
  }
  /// Renders and copies the current state into `obs` without stepping.
  void observe(const VisionObs& obs) {
    PIG_CHECK(obs.image_back == nullptr || back_ != nullptr,
              "VisionEnv: image_back requested but the env was built without back_camera");
    const Scene& s = env_->scene();
    if (obs.image != nullptr) front_->render(s, obs.image);
    if (obs.image_back != nullptr) back_->render(s, obs.image_back);
    if (obs.privileged != nullptr) env_->privileged(obs.privileged);
  }

 private:
  std::unique_ptr<AnyEnv> env_;
  std::unique_ptr<Cam> front_, back_;
};

}  // namespace pig::env
