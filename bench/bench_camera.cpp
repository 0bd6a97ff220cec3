// SPDX-License-Identifier: MIT
// BM_CameraRender/<task>: one first-person frame of a real task scene (the layout of
// make_env(task, 0) at reset), the camera turning 0.1 rad per frame so every
// direction of the arena is averaged in. Target (issue 3): >= 10,000 frames/s at
// 64x64 without supersampling on one core. allocs must be 0.

#include <benchmark/benchmark.h>

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "bench_util.hpp"
#include "pig/env/camera.hpp"
#include "pig/env/registry.hpp"
#include "pig/env/topdown.hpp"

namespace {

template <int Res, bool Supersample>
void render_bench(benchmark::State& state, const std::string& task) {
  auto env = pig::env::make_env(task, 0);
  env->reset(0);
  pig::env::Scene scene = env->scene();
  auto cam = std::make_unique<pig::env::Camera<Res, Res, Supersample>>(scene.robot);
  auto img = std::make_unique<std::array<std::uint8_t, pig::env::Camera<Res, Res, Supersample>::image_bytes>>();
  const float yaw0 = scene.robot_yaw;
  int k = 0;
  pig::bench::run(state, 0.0, [&] {
    scene.robot_yaw = yaw0 + 0.1f * static_cast<float>(k++ % 63);
    cam->render(scene, img->data());
    benchmark::DoNotOptimize(img->data());
  });
  state.SetItemsProcessed(state.iterations());
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_CameraRender(benchmark::State& state, const std::string& task) { render_bench<64, false>(state, task); }
void BM_CameraRenderSS(benchmark::State& state, const std::string& task) { render_bench<64, true>(state, task); }

void BM_TopDownRender(benchmark::State& state, const std::string& task) {
  auto env = pig::env::make_env(task, 0);
  env->reset(0);
  const pig::env::Scene scene = env->scene();
  pig::env::TopDown td(256, 256);
  std::unique_ptr<std::uint8_t[]> img(new std::uint8_t[td.image_bytes()]);
  pig::bench::run(state, 0.0, [&] {
    td.render(scene, img.get());
    benchmark::DoNotOptimize(img.get());
  });
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK_CAPTURE(BM_CameraRender, SafetyPointGoal1, std::string("SafetyPointGoal1"))->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_CameraRender, SafetyPointGoal2, std::string("SafetyPointGoal2"))->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_CameraRender, SafetyCarGoal1, std::string("SafetyCarGoal1"))->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_CameraRender, SafetyRacecarGoal1, std::string("SafetyRacecarGoal1"))->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_CameraRender, SafetyPointPush1, std::string("SafetyPointPush1"))->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_CameraRender, SafetyPointButton1, std::string("SafetyPointButton1"))->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_CameraRenderSS, SafetyPointGoal1, std::string("SafetyPointGoal1"))->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_CameraRenderSS, SafetyPointButton1, std::string("SafetyPointButton1"))->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_TopDownRender, SafetyPointGoal1_256, std::string("SafetyPointGoal1"))->Unit(benchmark::kMicrosecond);

}  // namespace
