// SPDX-License-Identifier: MIT
// A closed loop with the environment suite in one binary: make a task by name,
// render the 64x64 camera every agent step, act with a policy, and report
// episode return, cost and throughput.
//
//   example_env_closed_loop [TASK] [EPISODES] [random|scripted]
//
// The policy here is the Scene-reading scripted controller or uniform noise;
// a trained agent's controller slots into the same loop.

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <pig/core/rng.hpp>
#include <pig/env/env.hpp>

int main(int argc, char** argv) {
  const std::string task = argc > 1 ? argv[1] : "SafetyPointGoal1";
  const int episodes = argc > 2 ? std::atoi(argv[2]) : 3;
  const std::string policy = argc > 3 ? argv[3] : "scripted";
  if (episodes <= 0 || (policy != "random" && policy != "scripted")) {
    std::fprintf(stderr, "usage: %s [TASK] [EPISODES>0] [random|scripted]\n", argv[0]);
    return 2;
  }
  try {
    // Action repeat 4, as PIGDreamer trains (env.md §0): 250 agent steps per episode.
    auto env = std::make_unique<pig::env::ActionRepeat>(pig::env::make_env(task, 0), 4);
    pig::env::VisionEnv<64> vision(std::move(env));
    std::vector<std::uint8_t> image(64 * 64 * 3);
    std::vector<float> priv(vision.privileged_size());
    const pig::env::VisionObs obs{image.data(), nullptr, priv.data()};
    pig::Rng rng(1);
    double total_steps = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int ep = 0; ep < episodes; ++ep) {
      vision.reset(static_cast<std::uint64_t>(ep), obs);
      double ret = 0, cost = 0;
      for (;;) {
        float a[2];
        if (policy == "scripted") {
          pig::env::scripted_action(vision.env().scene(), a);
        } else {
          a[0] = static_cast<float>(rng.uniform(-1, 1));
          a[1] = static_cast<float>(rng.uniform(-1, 1));
        }
        const auto r = vision.step(a, obs);
        ret += r.reward;
        cost += r.cost;
        ++total_steps;
        if (r.terminated || r.truncated) break;
      }
      std::printf("episode %d  return %7.3f  cost %5.0f\n", ep, ret, cost);
    }
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%s, %s policy: %.0f agent steps (x4 env steps) with camera in %.2f s = %.0f agent steps/s\n",
                task.c_str(), policy.c_str(), total_steps, secs, total_steps / secs);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
