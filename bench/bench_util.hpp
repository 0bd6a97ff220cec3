// SPDX-License-Identifier: MIT
#pragma once
// Shared counters for pig_bench: FLOPS (a rate) and allocs (heap allocations per
// iteration, counted by tests/support/alloc_counter.cpp).

#include <benchmark/benchmark.h>

#include "alloc_counter.hpp"

namespace pig::bench {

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
  const double iters = static_cast<double>(state.iterations());
  state.counters["FLOPS"] = benchmark::Counter(flops_per_iter, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["allocs"] = benchmark::Counter(static_cast<double>(a1 - a0) / (iters > 0 ? iters : 1));
}

}  // namespace pig::bench
