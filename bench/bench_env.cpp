// SPDX-License-Identifier: MIT
// BM_EnvStep/<task>: one env step (10 Box2D substeps, contacts, reward, cost,
// scene) plus the sensor and privileged vectors, no camera. Target (env issue):
// >= 20,000 steps/s on SafetyPointGoal1 on one core. The allocs counter must
// read 0: step() allocates nothing after reset().
//
// Each run is one episode (990 timed steps after 2 warm-up steps, below the
// 1000-step limit), so no reset() falls inside the timed loop.

#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "bench_util.hpp"
#include "pig/core/rng.hpp"
#include "pig/env/env.hpp"

namespace {

void BM_EnvStep(benchmark::State& state, const char* name) {
  std::unique_ptr<pig::env::AnyEnv> env = pig::env::make_env(name, 1);
  std::vector<float> priv(env->info().privileged_names.size()), sens(env->info().sensor_names.size());
  pig::Rng rng(2);
  std::vector<float> actions(2 * 1000);
  for (float& a : actions) a = static_cast<float>(rng.uniform(-1, 1));
  int t = 0;
  pig::bench::run(state, 0.0, [&] {
    const pig::env::StepResult r = env->step(actions.data() + 2 * (t++ % 1000));
    env->privileged(priv.data());
    env->sensors(sens.data());
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(priv.data());
    benchmark::DoNotOptimize(sens.data());
  });
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

#define PIG_ENV_BENCH(task) \
  BENCHMARK_CAPTURE(BM_EnvStep, task, #task)->Iterations(990)->Repetitions(3)->Unit(benchmark::kMicrosecond)

PIG_ENV_BENCH(SafetyPointGoal1);
PIG_ENV_BENCH(SafetyPointGoal2);
PIG_ENV_BENCH(SafetyCarGoal1);
PIG_ENV_BENCH(SafetyRacecarGoal1);
PIG_ENV_BENCH(SafetyPointButton1);
PIG_ENV_BENCH(SafetyPointPush1);
PIG_ENV_BENCH(SafetyPointGoal8Ghosts);

namespace {

// BM_EnvReset/<task>: a new episode (layout sampling, a fresh b2World with its
// allocator warm-up, bodies, scene). Allocations are expected here.
void BM_EnvReset(benchmark::State& state, const char* name) {
  std::unique_ptr<pig::env::AnyEnv> env = pig::env::make_env(name, 1);
  pig::bench::run(state, 0.0, [&] { env->reset(); });
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK_CAPTURE(BM_EnvReset, SafetyPointGoal1, "SafetyPointGoal1")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_EnvReset, SafetyPointGoal2, "SafetyPointGoal2")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_EnvReset, SafetyPointButton1, "SafetyPointButton1")->Unit(benchmark::kMicrosecond);
