// SPDX-License-Identifier: MIT
#pragma once
// Shared counters for pig_bench: FLOPS (a rate) and allocs (heap allocations per
// iteration, counted by tests/support/alloc_counter.cpp).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstddef>
#include <vector>

#include "alloc_counter.hpp"

namespace pig::bench {

/// The FLOPS rate (flops per iteration) and allocs (per iteration) counters.
inline void set_counters(benchmark::State& state, double flops_per_iter, std::uint64_t allocs) {
  const double iters = static_cast<double>(state.iterations());
  state.counters["FLOPS"] = benchmark::Counter(flops_per_iter, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["allocs"] = benchmark::Counter(static_cast<double>(allocs) / (iters > 0 ? iters : 1));
}

/// Runs body() once per benchmark iteration after `warmup` untimed calls, and
/// sets the FLOPS rate counter (flops per iteration) and the allocs counter
/// (allocations per iteration inside the timed loop).
template <class Body>
void run(benchmark::State& state, double flops_per_iter, Body&& body, int warmup = 2) {
  for (int i = 0; i < warmup; ++i) body();
  const std::uint64_t a0 = pig::test::alloc_count();
  for (auto _ : state) {
    body();
    benchmark::ClobberMemory();
  }
  const std::uint64_t a1 = pig::test::alloc_count();
  set_counters(state, flops_per_iter, a1 - a0);
}

/// Runs setup() then body() once per iteration, times body() alone with
/// steady_clock, and adds the 50th and 90th percentiles of those durations as
/// the counters p50_us and p90_us. Manual (for benchmarks registered with
/// UseManualTime(), whose names Google Benchmark suffixes /manual_time): the
/// benchmark's time is the mean of those durations, setup() excluded; else it
/// is Google Benchmark's own, over setup() and body(). Why not
/// Pause/ResumeTiming: on the project's VMs a pause and resume costs more than
/// 10 us and showed up in the timed step (BM_ControllerLatency read 3 us under
/// BM_ControllerStep, whose prior step alone takes 18 us). Why the
/// percentiles: there, about one call in seven is stretched by 30-40 us (a
/// 1 kHz timer tick, every millisecond), which lifts the mean above an
/// undisturbed call's time. allocs counts setup() and body().
template <bool Manual, class Setup, class Body>
void run_sampled(benchmark::State& state, double flops_per_iter, Setup&& setup, Body&& body, int warmup) {
  for (int i = 0; i < warmup; ++i) {
    setup();
    body();
  }
  std::vector<double> us;
  us.reserve(static_cast<std::size_t>(state.max_iterations));
  const std::uint64_t a0 = pig::test::alloc_count();
  for (auto _ : state) {
    setup();
    const auto t0 = std::chrono::steady_clock::now();
    body();
    benchmark::ClobberMemory();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if constexpr (Manual) state.SetIterationTime(s);
    if (us.size() < us.capacity()) us.push_back(1e6 * s);
  }
  const std::uint64_t a1 = pig::test::alloc_count();
  set_counters(state, flops_per_iter, a1 - a0);
  if (!us.empty()) {
    std::sort(us.begin(), us.end());
    state.counters["p50_us"] = us[us.size() / 2];
    state.counters["p90_us"] = us[us.size() * 9 / 10];
  }
}

}  // namespace pig::bench
