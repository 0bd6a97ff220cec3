// SPDX-License-Identifier: MIT
// The deployed controller in a closed loop: load a file written by
// `pig export`, drive the environment from the 64x64 camera alone, and report
// episode return and cost and the controller's latency percentiles (batch 1):
// frame to action (step(): encoder + naive RSSM posterior + actor), and the
// prior step that prepare() runs before the frame is needed. A control loop
// runs prepare() while the actuators act; this one runs it just before step()
// and times the two apart.
//
//   example_env_controller_closed_loop POLICY.bin [TASK] [EPISODES] [small|tiny] [float|bf16|bf16conv]
//
// bf16 runs the controller with nn::Weights::Bf16 (the dense layers on bf16
// copies of their weights) on the same file; bf16conv with nn::Weights::Bf16Conv
// (also the image encoder's convolutions as bf16 dot products).
//
// deploy::Controller needs pig::pig only; this example links pig::env for the
// simulator and its camera. The privileged vector is never read.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <pig/deploy/controller.hpp>
#include <pig/env/env.hpp>

namespace {

template <class Cfg, pig::nn::Weights Wt>
int run(const std::string& file, const std::string& task, int episodes) {
  constexpr int Res = Cfg::image;
  pig::deploy::Controller<Cfg, pig::model::ImageCodec, Wt> ctl(file);  // throws pig::Error naming the file on any mismatch
  auto env = std::make_unique<pig::env::ActionRepeat>(pig::env::make_env(task, 100), 4);
  pig::env::VisionEnv<Res> vision(std::move(env));
  std::vector<std::uint8_t> image(static_cast<std::size_t>(Res) * Res * 3);
  const pig::env::VisionObs obs{image.data(), nullptr, nullptr};  // no privileged output requested
  std::vector<double> lat_us, prep_us;
  lat_us.reserve(static_cast<std::size_t>(episodes) * 1000);
  prep_us.reserve(static_cast<std::size_t>(episodes) * 1000);
  const auto us = [](auto a, auto b) { return std::chrono::duration<double, std::micro>(b - a).count(); };
  double ret_sum = 0, cost_sum = 0;
  for (int ep = 0; ep < episodes; ++ep) {
    vision.reset(static_cast<std::uint64_t>(1000 + ep), obs);
    ctl.reset();
    double ret = 0, cost = 0;
    int steps = 0;
    for (;;) {
      const auto t0 = std::chrono::steady_clock::now();
      ctl.prepare();
      const auto t1 = std::chrono::steady_clock::now();
      const float* a = ctl.step(image.data());
      const auto t2 = std::chrono::steady_clock::now();
      prep_us.push_back(us(t0, t1));
      lat_us.push_back(us(t1, t2));
      const auto r = vision.step(a, obs);
      ret += r.reward;
      cost += r.cost;
      ++steps;
      if (r.terminated || r.truncated) break;
    }
    std::printf("episode %d  steps %d  return %7.3f  cost %5.0f\n", ep, steps, ret, cost);
    ret_sum += ret;
    cost_sum += cost;
  }
  std::printf("%s: mean return %.3f, mean cost %.1f over %d episodes\n", task.c_str(), ret_sum / episodes,
              cost_sum / episodes, episodes);
  const auto report = [](const char* what, std::vector<double>& v) {
    std::sort(v.begin(), v.end());
    const auto pct = [&](double q) { return v[std::min(v.size() - 1, static_cast<std::size_t>(q * double(v.size())))]; };
    std::printf("%s over %zu steps (us): p50 %.1f  p90 %.1f  p99 %.1f  max %.1f\n", what, v.size(), pct(0.50),
                pct(0.90), pct(0.99), v.back());
  };
  report("controller step() (frame to action) latency", lat_us);
  report("controller prepare() (between frames) latency", prep_us);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s POLICY.bin [TASK] [EPISODES>0] [small|tiny] [float|bf16|bf16conv]\n", argv[0]);
    return 2;
  }
  const std::string file = argv[1];
  const std::string task = argc > 2 ? argv[2] : "SafetyPointGoal1";
  const int episodes = argc > 3 ? std::atoi(argv[3]) : 3;
  const std::string preset = argc > 4 ? argv[4] : "small";
  const std::string weights = argc > 5 ? argv[5] : "float";
  const bool known_weights = weights == "float" || weights == "bf16" || weights == "bf16conv";
  if (episodes <= 0 || (preset != "small" && preset != "tiny") || !known_weights) {
    std::fprintf(stderr, "usage: %s POLICY.bin [TASK] [EPISODES>0] [small|tiny] [float|bf16|bf16conv]\n", argv[0]);
    return 2;
  }
  try {
    using W = pig::nn::Weights;
    if (weights == "bf16conv")
      return preset == "small" ? run<pig::model::Small, W::Bf16Conv>(file, task, episodes)
                               : run<pig::model::Tiny, W::Bf16Conv>(file, task, episodes);
    if (weights == "bf16")
      return preset == "small" ? run<pig::model::Small, W::Bf16>(file, task, episodes)
                               : run<pig::model::Tiny, W::Bf16>(file, task, episodes);
    return preset == "small" ? run<pig::model::Small, W::Float>(file, task, episodes)
                             : run<pig::model::Tiny, W::Float>(file, task, episodes);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
