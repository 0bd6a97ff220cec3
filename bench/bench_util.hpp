// SPDX-License-Identifier: MIT
#pragma once
// Shared counters for pig_bench: FLOPS (a rate) and allocs (heap allocations per
// iteration, counted by tests/support/alloc_counter.cpp).

#include <benchmark/benchmark.h>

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

/// The same with an untimed setup() before each body() (under Pause/ResumeTiming).
/// allocs counts setup() and body() alone: Pause/ResumeTiming may allocate.
template <class Setup, class Body>
void run(benchmark::State& state, double flops_per_iter, Setup&& setup, Body&& body, int warmup) {
  for (int i = 0; i < warmup; ++i) {
    setup();
    body();
  }
  std::uint64_t allocs = 0;
  for (auto _ : state) {
    state.PauseTiming();
    std::uint64_t a0 = pig::test::alloc_count();
    setup();
    allocs += pig::test::alloc_count() - a0;
    state.ResumeTiming();
    a0 = pig::test::alloc_count();
    body();
    benchmark::ClobberMemory();
    allocs += pig::test::alloc_count() - a0;
  }
  set_counters(state, flops_per_iter, allocs);
}

}  // namespace pig::bench
