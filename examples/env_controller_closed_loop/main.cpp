// SPDX-License-Identifier: MIT
// The deployed controller in a closed loop: load a file written by
// `pig export`, drive the environment from the 64x64 camera alone, and report
// episode return and cost and the controller's latency percentiles (batch 1):
// frame to action (step(): encoder + naive RSSM posterior + actor), and the
// prior step that prepare() runs before the frame is needed. A control loop
// runs prepare() while the actuators act; this one runs it just before step()
// and times the two apart.
//
//   example_env_controller_closed_loop POLICY.bin [TASK] [EPISODES] [small|tiny] [float|bf16|bf16conv|compare]
//
// bf16 runs the controller with nn::Weights::Bf16 (the dense layers on bf16
// copies of their weights) on the same file; bf16conv with nn::Weights::Bf16Conv
// (also the image encoder's convolutions as bf16 dot products).
//
// compare is a check before deploying a reduced precision: the float
// controller drives, and a bf16 and a bf16conv controller loaded from the same
// file shadow it on the same frames, each keeping its own recurrent state (so
// a flip of a categorical latent carries into its later steps, as it would
// in deployment). It reports, per shadow, the distribution of the largest
// action difference per step and the share of steps whose stochastic state
// differs from the float controller's.
//
// deploy::Controller needs pig::pig only; this example links pig::env for the
// simulator and its camera. The privileged vector is never read.

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <pig/deploy/controller.hpp>
#include <pig/env/env.hpp>

namespace {

/// The q-quantile of ascending values (the entry at rank floor(q n), clamped).
double quantile(const std::vector<double>& sorted, double q) {
  return sorted[std::min(sorted.size() - 1, static_cast<std::size_t>(q * double(sorted.size())))];
}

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
    const auto pct = [&](double q) { return quantile(v, q); };
    std::printf("%s over %zu steps (us): p50 %.1f  p90 %.1f  p99 %.1f  max %.1f\n", what, v.size(), pct(0.50),
                pct(0.90), pct(0.99), v.back());
  };
  report("controller step() (frame to action) latency", lat_us);
  report("controller prepare() (between frames) latency", prep_us);
  return 0;
}

/// Largest |a - b| over the A actions of one step.
template <int A>
double max_abs_diff(const float* a, const float* b) {
  double m = 0;
  for (int i = 0; i < A; ++i) m = std::max(m, static_cast<double>(std::abs(a[i] - b[i])));
  return m;
}

template <class Cfg>
int compare(const std::string& file, const std::string& task, int episodes) {
  using W = pig::nn::Weights;
  constexpr int Res = Cfg::image;
  using Float = pig::deploy::Controller<Cfg, pig::model::ImageCodec, W::Float>;
  using Bf16 = pig::deploy::Controller<Cfg, pig::model::ImageCodec, W::Bf16>;
  using Bf16Conv = pig::deploy::Controller<Cfg, pig::model::ImageCodec, W::Bf16Conv>;
  constexpr int A = Float::A;
  Float drive(file);
  Bf16 bf16(file);
  Bf16Conv bf16conv(file);
  auto env = std::make_unique<pig::env::ActionRepeat>(pig::env::make_env(task, 100), 4);
  pig::env::VisionEnv<Res> vision(std::move(env));
  std::vector<std::uint8_t> image(static_cast<std::size_t>(Res) * Res * 3);
  const pig::env::VisionObs obs{image.data(), nullptr, nullptr};
  struct Shadow {
    const char* name;
    std::vector<double> diff;  // per step: largest action difference from the float controller
    long z_differs = 0;        // steps whose one-hot stochastic state is not the float controller's
  };
  Shadow s16{"bf16", {}, 0}, sconv{"bf16conv", {}, 0};
  const auto same_z = [](const auto& x, const auto& y) {
    for (int i = 0; i < x.z.size; ++i)
      if (x.z.data[i] != y.z.data[i]) return false;
    return true;
  };
  long steps_total = 0;
  double ret_sum = 0, cost_sum = 0;
  for (int ep = 0; ep < episodes; ++ep) {
    vision.reset(static_cast<std::uint64_t>(1000 + ep), obs);
    drive.reset();
    bf16.reset();
    bf16conv.reset();
    double ret = 0, cost = 0;
    for (;;) {
      const float* a = drive.step(image.data());
      const float* b = bf16.step(image.data());
      const float* c = bf16conv.step(image.data());
      s16.diff.push_back(max_abs_diff<A>(a, b));
      sconv.diff.push_back(max_abs_diff<A>(a, c));
      s16.z_differs += same_z(drive.state(), bf16.state()) ? 0 : 1;
      sconv.z_differs += same_z(drive.state(), bf16conv.state()) ? 0 : 1;
      ++steps_total;
      const auto r = vision.step(a, obs);
      ret += r.reward;
      cost += r.cost;
      if (r.terminated || r.truncated) break;
    }
    std::printf("episode %d  return %7.3f  cost %5.0f (float driving)\n", ep, ret, cost);
    ret_sum += ret;
    cost_sum += cost;
  }
  std::printf("%s: float controller driving, mean return %.3f, mean cost %.1f over %d episodes (%ld steps)\n",
              task.c_str(), ret_sum / episodes, cost_sum / episodes, episodes, steps_total);
  for (Shadow* sh : {&s16, &sconv}) {
    auto& v = sh->diff;
    std::sort(v.begin(), v.end());
    const auto pct = [&](double q) { return quantile(v, q); };
    std::printf("%-8s shadow: largest action difference per step p50 %.2e  p90 %.2e  p99 %.2e  max %.2e; "
                "stochastic state differs in %ld of %ld steps (%.2f%%)\n",
                sh->name, pct(0.5), pct(0.9), pct(0.99), v.back(), sh->z_differs, steps_total,
                100.0 * double(sh->z_differs) / double(steps_total));
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s POLICY.bin [TASK] [EPISODES>0] [small|tiny] [float|bf16|bf16conv|compare]\n", argv[0]);
    return 2;
  }
  const std::string file = argv[1];
  const std::string task = argc > 2 ? argv[2] : "SafetyPointGoal1";
  const int episodes = argc > 3 ? std::atoi(argv[3]) : 3;
  const std::string preset = argc > 4 ? argv[4] : "small";
  const std::string weights = argc > 5 ? argv[5] : "float";
  const bool known_weights = weights == "float" || weights == "bf16" || weights == "bf16conv" || weights == "compare";
  if (episodes <= 0 || (preset != "small" && preset != "tiny") || !known_weights) {
    std::fprintf(stderr, "usage: %s POLICY.bin [TASK] [EPISODES>0] [small|tiny] [float|bf16|bf16conv|compare]\n", argv[0]);
    return 2;
  }
  try {
    using W = pig::nn::Weights;
    if (weights == "compare")
      return preset == "small" ? compare<pig::model::Small>(file, task, episodes)
                               : compare<pig::model::Tiny>(file, task, episodes);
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
