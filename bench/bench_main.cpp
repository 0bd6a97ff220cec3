// SPDX-License-Identifier: MIT
// pig_bench main, and BM_GemmPeak: the roof every FLOPS counter is compared with.

#include <Eigen/Core>
#include <benchmark/benchmark.h>

#include "bench_util.hpp"

namespace {

// A 1024^3 float GEMM through Eigen on one thread: what this machine's cores can
// do with the same kernels our layers use. 2*N^3 FLOP per product.
void BM_GemmPeak(benchmark::State& state) {
  constexpr int N = 1024;
  Eigen::setNbThreads(1);
  Eigen::MatrixXf a = Eigen::MatrixXf::Random(N, N), b = Eigen::MatrixXf::Random(N, N), c(N, N);
  pig::bench::run(state, 2.0 * N * N * N, [&] { c.noalias() = a * b; benchmark::DoNotOptimize(c.data()); }, 1);
}
BENCHMARK(BM_GemmPeak)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
