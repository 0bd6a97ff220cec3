// SPDX-License-Identifier: MIT
// Dense-family layers (forward + backward per iteration) and the image norm, at the Small preset's
// sizes (deter 256, GRU input 256, 256-wide layers) and batch 1, 64, 1024.
// FLOPS counts the GEMM multiply-adds (2 per MAC) plus a rough elementwise
// count; compare with BM_GemmPeak. allocs must read 0.

#include <benchmark/benchmark.h>

#include <memory>

#include "bench_util.hpp"
#include "pig/kernels/gemm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/nn/channel_norm.hpp"
#include "pig/nn/dense.hpp"
#include "pig/nn/gru.hpp"
#include "pig/nn/layer_norm.hpp"
#include "pig/nn/mlp.hpp"

namespace {

template <class S, int R, int C>
void fill(pig::Tensor<S, R, C>& t, pig::Rng& rng) {
  for (int i = 0; i < t.size; ++i) t.data[i] = static_cast<S>(rng.uniform(-1, 1));
}

template <class L, int B>
struct Rig {
  using S = typename L::Scalar;
  struct IO {
    using Scalar = S;
    pig::Tensor<S, L::in_size, B> x, dx;
    pig::Tensor<S, L::out_size, B> y, dy;
    template <class F>
    void each(F&& f) {
      f("x", x);
      f("dx", dx);
      f("y", y);
      f("dy", dy);
    }
  };
  pig::Bound<typename L::Params> p;
  pig::Bound<typename L::Grads> g;
  pig::Bound<typename L::template Cache<B>> c;
  pig::Bound<typename L::template Workspace<B>> ws;
  pig::Bound<IO> io;
  Rig() {
    pig::Rng rng(1);
    L::init(p.set, rng);
    fill(io.set.x, rng);
    fill(io.set.dy, rng);
    pig::warm_up_gemm<S>();
  }
  void step() {
    auto& s = io.set;
    L::forward(p.set, s.x.map(), s.y.map(), c.set);
    L::backward(p.set, c.set, ws.set, s.x.map(), s.y.map(), s.dy.map(), s.dx.map(), g.set);
    benchmark::DoNotOptimize(g.buffer.data());
    benchmark::DoNotOptimize(s.dx.data);
  }
};

// y = W x + b; dx = W^T dy; dW = dy x^T: 3 GEMMs of In*Out*B MACs.
template <int B>
void BM_DenseFwdBwd(benchmark::State& state) {
  constexpr int N = 256;
  auto rig = std::make_unique<Rig<pig::nn::Dense<float, N, N, true>, B>>();
  pig::bench::run(state, 6.0 * N * N * B, [&] { rig->step(); });
}
BENCHMARK_TEMPLATE(BM_DenseFwdBwd, 1);
BENCHMARK_TEMPLATE(BM_DenseFwdBwd, 64);
BENCHMARK_TEMPLATE(BM_DenseFwdBwd, 1024)->Unit(benchmark::kMicrosecond);

// About 7 flops per entry forward (mean, variance, normalise, affine) and 13 backward.
template <int B>
void BM_LayerNormFwdBwd(benchmark::State& state) {
  constexpr int N = 256;
  auto rig = std::make_unique<Rig<pig::nn::LayerNorm<float, N>, B>>();
  pig::bench::run(state, 20.0 * N * B, [&] { rig->step(); });
}
BENCHMARK_TEMPLATE(BM_LayerNormFwdBwd, 1);
BENCHMARK_TEMPLATE(BM_LayerNormFwdBwd, 64);
BENCHMARK_TEMPLATE(BM_LayerNormFwdBwd, 1024)->Unit(benchmark::kMicrosecond);

// A 2 x 256 Linear_LN_SiLU head with a 255-bin output (SMALL reward/cost head) on f = 512.
template <int B>
void BM_MlpHeadFwdBwd(benchmark::State& state) {
  using H = pig::nn::MlpHead<float, 512, 255, 256, 256>;
  auto rig = std::make_unique<Rig<H, B>>();
  const double macs = 512.0 * 256 + 256.0 * 256 + 256.0 * 255;
  pig::bench::run(state, 6.0 * macs * B, [&] { rig->step(); });
}
BENCHMARK_TEMPLATE(BM_MlpHeadFwdBwd, 1);
BENCHMARK_TEMPLATE(BM_MlpHeadFwdBwd, 64);
BENCHMARK_TEMPLATE(BM_MlpHeadFwdBwd, 1024)->Unit(benchmark::kMicrosecond);

template <int D, int I, int B>
struct GruIO {
  using Scalar = float;
  pig::Tensor<float, D, B> h, hn, dhn, dh;
  pig::Tensor<float, I, B> x, dx;
  template <class F>
  void each(F&& f) {
    f("h", h);
    f("hn", hn);
    f("dhn", dhn);
    f("dh", dh);
    f("x", x);
    f("dx", dx);
  }
};

// One GRU step forward + backward (dh, dx, dW): W is 3D x (D + I); 3 GEMM passes.
template <int B>
void BM_GruStepFwdBwd(benchmark::State& state) {
  constexpr int D = 256, I = 256;
  using G = pig::nn::Gru<float, D, I>;
  auto p = std::make_unique<pig::Bound<typename G::Params>>();
  auto g = std::make_unique<pig::Bound<typename G::Grads>>();
  auto c = std::make_unique<pig::Bound<typename G::template Cache<B>>>();
  auto ws = std::make_unique<pig::Bound<typename G::template Workspace<B>>>();
  auto io = std::make_unique<pig::Bound<GruIO<D, I, B>>>();
  pig::Rng rng(2);
  G::init(p->set, rng);
  fill(io->set.h, rng);
  fill(io->set.x, rng);
  fill(io->set.dhn, rng);
  pig::warm_up_gemm<float>();
  auto& s = io->set;
  const double flops = 6.0 * 3 * D * (D + I) * B + 60.0 * 3 * D * B;
  pig::bench::run(state, flops, [&] {
    G::forward(p->set, s.h.map(), s.x.map(), s.hn.map(), c->set);
    G::backward(p->set, c->set, ws->set, s.h.map(), s.x.map(), s.dhn.map(), s.dh.map(), s.dx.map(), g->set);
    benchmark::DoNotOptimize(g->buffer.data());
  });
}
BENCHMARK_TEMPLATE(BM_GruStepFwdBwd, 1);
BENCHMARK_TEMPLATE(BM_GruStepFwdBwd, 64);
BENCHMARK_TEMPLATE(BM_GruStepFwdBwd, 1024)->Unit(benchmark::kMicrosecond);

// The image encoder's norm + SiLU after each conv stage at batch 1 (Small: 16 x 32², 32 x 16²,
// 64 x 8², 128 x 4² channels x pixels), forward only: what the deployed controller runs.
// About 30 flops per entry (two means, normalise, affine, exp, divide).
template <int C, int P>
struct NormIO {
  using Scalar = float;
  pig::Tensor<float, C, P> z, xhat, y;
  pig::Tensor<float, P, 1> rstd;
  template <class F>
  void each(F&& f) {
    f("z", z);
    f("xhat", xhat);
    f("y", y);
    f("rstd", rstd);
  }
};
template <int C, int P>
void BM_ChannelNorm(benchmark::State& state) {
  using N = pig::nn::ChannelNorm<float, C, P, true>;
  auto p = std::make_unique<pig::Bound<typename N::Params>>();
  auto io = std::make_unique<pig::Bound<NormIO<C, P>>>();
  pig::Rng rng(3);
  fill(p->set.scale, rng);
  fill(p->set.bias, rng);
  fill(io->set.z, rng);
  auto& s = io->set;
  pig::bench::run(state, 30.0 * C * P, [&] {
    N::forward_cols(p->set, s.z.map(), s.xhat.map(), s.rstd.map(), s.y.map());
    benchmark::DoNotOptimize(s.y.data);
  });
}
BENCHMARK_TEMPLATE(BM_ChannelNorm, 16, 1024)->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_ChannelNorm, 32, 256)->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_ChannelNorm, 64, 64)->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_ChannelNorm, 128, 16)->Unit(benchmark::kMicrosecond);

}  // namespace
