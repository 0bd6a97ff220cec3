// SPDX-License-Identifier: MIT
// pig_bench main, and BM_GemmPeak: the roof every FLOPS counter is compared with.

#include <Eigen/Core>
#include <benchmark/benchmark.h>

#include <type_traits>
#include <vector>

#include "pig/kernels/gemm.hpp"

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

// C (M x N) = A * B through pig::gemm (pig's float kernel, kernels/sgemm.hpp) and,
// beside it, through Eigen's GEBP kernel (a dynamic-size product: it allocates
// its packing buffers, which costs little at these sizes). TA: A is a
// transposed map (backward dx = W^T dy); TB: B is (the weight gradient
// dW = dy x^T). The shapes are the Small world-model update's: a batch of
// 16 x 64 = 1024 columns, the GRU (768 x 512), the posterior (256 x 2304).
template <int M, int N, int K, bool TA, bool TB, bool Pig>
void BM_Sgemm(benchmark::State& state) {
  Eigen::setNbThreads(1);
  Eigen::MatrixXf a = Eigen::MatrixXf::Random(TA ? K : M, TA ? M : K), b = Eigen::MatrixXf::Random(TB ? N : K, TB ? K : N),
                  c(M, N);
  Eigen::Map<Eigen::Matrix<float, TA ? K : M, TA ? M : K>> am(a.data());
  Eigen::Map<Eigen::Matrix<float, TB ? N : K, TB ? K : N>> bm(b.data());
  Eigen::Map<Eigen::Matrix<float, M, N>> cm(c.data());
  auto lhs = [&] {
    if constexpr (TA)
      return am.transpose();
    else
      return am;
  };
  auto rhs = [&] {
    if constexpr (TB)
      return bm.transpose();
    else
      return bm;
  };
  pig::warm_up_gemm<float>();
  pig::bench::run(state, 2.0 * M * N * K, [&] {
    if constexpr (Pig)
      pig::gemm(cm, lhs(), rhs());
    else if constexpr (TA)
      c.noalias() = a.transpose() * b;
    else if constexpr (TB)
      c.noalias() = a * b.transpose();
    else
      c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
  });
}
#define PIG_BENCH_SGEMM(M, N, K, TA, TB, form)                                                           \
  BENCHMARK_TEMPLATE(BM_Sgemm, M, N, K, TA, TB, true)->Name("BM_Sgemm/" #M "x" #N "x" #K "/" form "/pig"); \
  BENCHMARK_TEMPLATE(BM_Sgemm, M, N, K, TA, TB, false)->Name("BM_Sgemm/" #M "x" #N "x" #K "/" form "/eigen")
PIG_BENCH_SGEMM(1024, 1024, 1024, false, false, "AB");
PIG_BENCH_SGEMM(768, 1024, 512, false, false, "AB");
PIG_BENCH_SGEMM(512, 1024, 768, true, false, "AtB");
PIG_BENCH_SGEMM(768, 512, 1024, false, true, "ABt");
PIG_BENCH_SGEMM(256, 1024, 2304, false, false, "AB");
PIG_BENCH_SGEMM(2304, 1024, 256, true, false, "AtB");
PIG_BENCH_SGEMM(256, 2304, 1024, false, true, "ABt");
#undef PIG_BENCH_SGEMM

// The seven matrix-vector products of a Small float control step, in order
// (img_in 256 x 258, GRU 768 x 512, posterior 256 x 2304 and 256 x 256, actor
// 256 x 512, 256 x 256, 4 x 256): 5.25 MB of weights, more than the 1 MiB L2,
// so they stream from L3 as in a step. pig: pig::gemm (detail::sgemv);
// eigen: Eigen's matrix-vector product, which gemm() used before.
template <bool Pig>
void BM_Sgemv(benchmark::State& state) {
  constexpr int shapes[7][2] = {{256, 258}, {768, 512}, {256, 2304}, {256, 256}, {256, 512}, {256, 256}, {4, 256}};
  std::vector<Eigen::MatrixXf> w;
  std::vector<Eigen::VectorXf> x, y;
  double flops = 0;
  for (const auto& s : shapes) {
    w.push_back(Eigen::MatrixXf::Random(s[0], s[1]));
    x.push_back(Eigen::VectorXf::Random(s[1]));
    y.push_back(Eigen::VectorXf::Zero(s[0]));
    flops += 2.0 * s[0] * s[1];
  }
  auto layer = [&](auto m, auto k, std::size_t i) {
    Eigen::Map<const Eigen::Matrix<float, decltype(m)::value, decltype(k)::value>> wm(w[i].data());
    Eigen::Map<const Eigen::Matrix<float, decltype(k)::value, 1>> xm(x[i].data());
    Eigen::Map<Eigen::Matrix<float, decltype(m)::value, 1>> ym(y[i].data());
    if constexpr (Pig)
      pig::gemm(ym, wm, xm);
    else
      ym.noalias() = wm * xm;
  };
  using I = std::integral_constant<int, 256>;
  pig::bench::run(state, flops, [&] {
    layer(I{}, std::integral_constant<int, 258>{}, 0);
    layer(std::integral_constant<int, 768>{}, std::integral_constant<int, 512>{}, 1);
    layer(I{}, std::integral_constant<int, 2304>{}, 2);
    layer(I{}, I{}, 3);
    layer(I{}, std::integral_constant<int, 512>{}, 4);
    layer(I{}, I{}, 5);
    layer(std::integral_constant<int, 4>{}, I{}, 6);
    benchmark::DoNotOptimize(y.back().data());
  });
  state.counters["GB/s"] = benchmark::Counter(4.0 * flops / 2.0, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK_TEMPLATE(BM_Sgemv, true)->Name("BM_Sgemv/step/pig")->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_Sgemv, false)->Name("BM_Sgemv/step/eigen")->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
