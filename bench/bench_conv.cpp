// SPDX-License-Identifier: MIT
// The image encoder and decoder chains of algo.md §2 at the sizes the model
// uses (64x64x3, depth 16: stages 16/32/64/128; decoder from a 512 feature),
// forward alone and forward + backward. FLOPS counts the GEMM work only
// (2 flops per multiply-add of every conv / linear product; LN, SiLU, im2col
// and col2im are the overhead the rate absorbs), so it compares directly with
// BM_GemmPeak.

#include <benchmark/benchmark.h>

#include <memory>

#include "bench_util.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/nn/image_decoder.hpp"
#include "pig/nn/image_encoder.hpp"

namespace {

using S = float;
constexpr int kDepth = 16;
constexpr int kFeat = 512;  // deter 256 + stoch 16x16
using Enc = pig::nn::ImageEncoder<S, kDepth, 64>;
using Dec = pig::nn::ImageDecoder<S, kDepth, kFeat, 64>;

template <int Rows, int B>
struct Batch {
  using Scalar = S;
  pig::Tensor<S, Rows, B> x, dx;
  template <class F>
  void each(F&& f) {
    f("x", x);
    f("dx", dx);
  }
};

/// Multiply-adds of the encoder's forward and of its backward (weight GEMMs
/// everywhere, input-gradient GEMMs on all but the first stage), per image.
struct EncoderMacs {
  double forward = 0, backward = 0;
  EncoderMacs() {
    pig::nn::detail::static_for<0, Enc::num_stages>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      using Conv = typename Enc::template Stage<I>::Conv;
      const double m = double(Conv::out_channels) * Conv::K * Conv::P;
      forward += m;
      backward += I == 0 ? m : 2 * m;
    });
  }
};

/// Same for the decoder: Linear, then every ConvT (all with input gradients,
/// which flow on into the features).
struct DecoderMacs {
  double forward = 0, backward = 0;
  DecoderMacs() {
    const double lin = double(Dec::Linear::in_size) * Dec::Linear::out_size;
    forward += lin;
    backward += 2 * lin;
    pig::nn::detail::static_for<0, Dec::num_stages>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      using Conv = typename Dec::template Stage<I>::Conv;
      const double m = double(Conv::K) * Conv::in_channels * Conv::P;
      forward += m;
      backward += 2 * m;
    });
  }
};

template <int B>
struct EncoderBench {
  pig::Bound<Enc::Params> p;
  pig::Bound<Enc::Grads> g;
  pig::Bound<Enc::Workspace<B>> ws;
  pig::Bound<Batch<Enc::in_size, B>> img;
  pig::Bound<Batch<Enc::out_size, B>> emb;  // x: e, dx: de
  EncoderBench() {
    pig::Rng rng(1);
    Enc::init(p.set, rng);
    for (int i = 0; i < img.set.x.size; ++i) img.set.x.data[i] = S(rng.uniform());
    for (int i = 0; i < emb.set.dx.size; ++i) emb.set.dx.data[i] = S(rng.uniform(-1, 1));
  }
  void forward() { Enc::forward(p.set, img.set.x.map(), emb.set.x.map(), ws.set); }
  void backward() { Enc::backward(p.set, img.set.x.map(), ws.set, emb.set.dx.map(), g.set); }
};

template <int B>
struct DecoderBench {
  pig::Bound<Dec::Params> p;
  pig::Bound<Dec::Grads> g;
  pig::Bound<Dec::Workspace<B>> ws;
  pig::Bound<Batch<kFeat, B>> feat;       // x: f, dx: df
  pig::Bound<Batch<Dec::out_size, B>> img;  // x: reconstruction, dx: its gradient
  DecoderBench() {
    pig::Rng rng(2);
    Dec::init(p.set, rng);
    for (int i = 0; i < feat.set.x.size; ++i) feat.set.x.data[i] = S(rng.uniform(-1, 1));
    for (int i = 0; i < img.set.dx.size; ++i) img.set.dx.data[i] = S(rng.uniform(-1, 1));
  }
  void forward() { Dec::forward(p.set, feat.set.x.map(), img.set.x.map(), ws.set); }
  void backward() { Dec::backward(p.set, feat.set.x.map(), ws.set, img.set.dx.map(), feat.set.dx.map(), g.set); }
};

template <int B>
void BM_EncoderForward(benchmark::State& state) {
  auto b = std::make_unique<EncoderBench<B>>();
  pig::bench::run(state, 2 * EncoderMacs().forward * B, [&] { b->forward(); });
}

template <int B>
void BM_EncoderForwardBackward(benchmark::State& state) {
  auto b = std::make_unique<EncoderBench<B>>();
  const EncoderMacs m;
  pig::bench::run(state, 2 * (m.forward + m.backward) * B, [&] {
    b->forward();
    b->backward();
  });
}

template <int B>
void BM_DecoderForward(benchmark::State& state) {
  auto b = std::make_unique<DecoderBench<B>>();
  pig::bench::run(state, 2 * DecoderMacs().forward * B, [&] { b->forward(); });
}

template <int B>
void BM_DecoderForwardBackward(benchmark::State& state) {
  auto b = std::make_unique<DecoderBench<B>>();
  const DecoderMacs m;
  pig::bench::run(state, 2 * (m.forward + m.backward) * B, [&] {
    b->forward();
    b->backward();
  });
}

BENCHMARK(BM_EncoderForward<1>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_EncoderForward<256>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EncoderForwardBackward<1>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_EncoderForwardBackward<64>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EncoderForwardBackward<256>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EncoderForwardBackward<1024>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DecoderForward<1>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DecoderForward<256>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DecoderForwardBackward<1>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DecoderForwardBackward<64>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DecoderForwardBackward<256>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DecoderForwardBackward<1024>)->Unit(benchmark::kMillisecond);

}  // namespace
