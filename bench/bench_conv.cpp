// SPDX-License-Identifier: MIT
// The image encoder and decoder chains of algo.md §2 at the sizes the model
// uses (64x64x3, depth 16: stages 16/32/64/128; decoder from a 512 feature),
// forward alone and forward + backward, and each inner layer of the two
// chains in both of its forms (BM_Conv/<layer>/<im2col|winograd>/..., conv2d.hpp),
// the encoder's also with the kernel packed once (.../forward1_packed).
// FLOPS counts the direct convolution's GEMM work (2 flops per multiply-add of
// every conv / linear product, as im2col computes it; LN, SiLU, im2col and
// col2im are the overhead the rate absorbs). The Winograd form does 9/16 of
// that work, so its layers' rates are effective rates that compare as speeds
// and can exceed BM_GemmPeak.

#include <benchmark/benchmark.h>

#include <memory>

#include "bench_util.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/nn/bf16_encoder.hpp"
#include "pig/nn/conv2d.hpp"
#include "pig/nn/conv_transpose2d.hpp"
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
  void prepare() { Enc::prepare(p.set, ws.set); }
  void forward_prepared() { Enc::forward_prepared(p.set, img.set.x.map(), emb.set.x.map(), ws.set); }
  void backward() { Enc::backward(p.set, img.set.x.map(), ws.set, emb.set.dx.map(), g.set); }
  /// nn::Weights::Bf16Conv's encoder: the bf16 kernels (made by pack_bf16) and their forward.
  std::unique_ptr<pig::nn::Bf16ConvEncoder<Enc>::Data> bf16;
  void pack_bf16() {
    if (!bf16) bf16 = std::make_unique<pig::nn::Bf16ConvEncoder<Enc>::Data>();
    pig::nn::Bf16ConvEncoder<Enc>::pack(p.set, *bf16, ws.set);
  }
  void forward_bf16() { pig::nn::Bf16ConvEncoder<Enc>::forward(p.set, *bf16, img.set.x.map(), emb.set.x.map(), ws.set); }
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

/// The forward with the kernels packed once before the loop, as the acting
/// path runs it (Policy::act_frozen, deploy::Controller).
template <int B>
void BM_EncoderForwardPacked(benchmark::State& state) {
  auto b = std::make_unique<EncoderBench<B>>();
  b->prepare();
  pig::bench::run(state, 2 * EncoderMacs().forward * B, [&] { b->forward_prepared(); });
}

/// The same with every convolution product in bf16 (nn::Weights::Bf16Conv,
/// nn/bf16_encoder.hpp), its kernels packed once before the loop.
void BM_EncoderForwardBf16Conv(benchmark::State& state) {
  auto b = std::make_unique<EncoderBench<1>>();
  b->pack_bf16();
  pig::bench::run(state, 2 * EncoderMacs().forward, [&] { b->forward_bf16(); });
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
BENCHMARK(BM_EncoderForwardPacked<1>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_EncoderForwardBf16Conv)->Name("BM_EncoderForwardPacked<1>/bf16conv")->Unit(benchmark::kMicrosecond);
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

/// One layer L over a batch of B: x, y and their gradients, parameters and scratch.
template <class L, int B>
struct LayerBench {
  pig::Bound<typename L::Params> p;
  pig::Bound<typename L::Grads> g;
  pig::Bound<typename L::template Workspace<B>> ws;
  pig::Bound<Batch<L::in_size, B>> in;    // x, dx
  pig::Bound<Batch<L::out_size, B>> out;  // y, dy
  LayerBench() {
    pig::Rng rng(3);
    L::init(p.set, rng);
    for (int i = 0; i < in.set.x.size; ++i) in.set.x.data[i] = S(rng.uniform(-1, 1));
    for (int i = 0; i < out.set.dx.size; ++i) out.set.dx.data[i] = S(rng.uniform(-1, 1));
  }
  void forward() { L::forward(p.set, in.set.x.map(), out.set.x.map(), ws.set); }
  void backward() { L::backward(p.set, in.set.x.map(), out.set.dx.map(), in.set.dx.map(), g.set, ws.set); }
  void prepare() { L::prepare_forward(p.set, ws.set); }
  void forward_prepared() { L::forward_prepared(p.set, in.set.x.map(), out.set.x.map(), ws.set); }
};

/// Multiply-adds of the direct form of one layer per image: 16 Cin Cout per
/// pixel of its low-resolution side (a conv's output, a transposed conv's input).
template <class L>
constexpr double layer_macs() {
  constexpr int lo = L::in_size / L::in_channels < L::out_size / L::out_channels ? L::in_size / L::in_channels
                                                                                   : L::out_size / L::out_channels;
  return 16.0 * L::in_channels * L::out_channels * lo;
}

template <class L, int B>
void BM_ConvLayerForward(benchmark::State& state) {
  auto b = std::make_unique<LayerBench<L, B>>();
  pig::bench::run(state, 2 * layer_macs<L>() * B, [&] { b->forward(); });
}
/// Forward with the kernel packed once beforehand (Conv2D::prepare_forward),
/// as the deployed controller runs its encoder.
template <class L, int B>
void BM_ConvLayerForwardPacked(benchmark::State& state) {
  auto b = std::make_unique<LayerBench<L, B>>();
  b->prepare();
  pig::bench::run(state, 2 * layer_macs<L>() * B, [&] { b->forward_prepared(); });
}
template <class L, int B>
void BM_ConvLayerForwardBackward(benchmark::State& state) {
  auto b = std::make_unique<LayerBench<L, B>>();
  pig::bench::run(state, 6 * layer_macs<L>() * B, [&] {
    b->forward();
    b->backward();
  });
}

using pig::nn::ConvAlgo;
// The Small encoder's stages 1-3 and decoder's stages 0-2 (stage 0 of the
// encoder and the decoder's last stage have 3 image channels and stay off
// Winograd: the encoder's runs in the direct form, below).
template <ConvAlgo A>
using Enc1 = pig::nn::Conv2D<S, 32, 32, 16, 32, A>;
template <ConvAlgo A>
using Enc2 = pig::nn::Conv2D<S, 16, 16, 32, 64, A>;
template <ConvAlgo A>
using Enc3 = pig::nn::Conv2D<S, 8, 8, 64, 128, A>;
template <ConvAlgo A>
using Dec0 = pig::nn::ConvTranspose2D<S, 4, 4, 128, 64, false, A>;
template <ConvAlgo A>
using Dec1 = pig::nn::ConvTranspose2D<S, 8, 8, 64, 32, false, A>;
template <ConvAlgo A>
using Dec2 = pig::nn::ConvTranspose2D<S, 16, 16, 32, 16, false, A>;

#define PIG_BENCH_CONV_LAYER(Layer, name)                                                                             \
  BENCHMARK(BM_ConvLayerForwardBackward<Layer<ConvAlgo::Im2col>, 1024>)                                               \
      ->Name("BM_Conv/" name "/im2col/train1024")                                                                     \
      ->Unit(benchmark::kMillisecond);                                                                                \
  BENCHMARK(BM_ConvLayerForwardBackward<Layer<ConvAlgo::Winograd>, 1024>)                                             \
      ->Name("BM_Conv/" name "/winograd/train1024")                                                                   \
      ->Unit(benchmark::kMillisecond);                                                                                \
  BENCHMARK(BM_ConvLayerForward<Layer<ConvAlgo::Im2col>, 1>)                                                          \
      ->Name("BM_Conv/" name "/im2col/forward1")                                                                      \
      ->Unit(benchmark::kMicrosecond);                                                                                \
  BENCHMARK(BM_ConvLayerForward<Layer<ConvAlgo::Winograd>, 1>)                                                        \
      ->Name("BM_Conv/" name "/winograd/forward1")                                                                    \
      ->Unit(benchmark::kMicrosecond)

// The encoder's layers also with their kernels packed once (forward1_packed).
#define PIG_BENCH_CONV_PACKED(Layer, name)                                                                            \
  BENCHMARK(BM_ConvLayerForwardPacked<Layer<ConvAlgo::Im2col>, 1>)                                                    \
      ->Name("BM_Conv/" name "/im2col/forward1_packed")                                                               \
      ->Unit(benchmark::kMicrosecond);                                                                                \
  BENCHMARK(BM_ConvLayerForwardPacked<Layer<ConvAlgo::Winograd>, 1>)                                                  \
      ->Name("BM_Conv/" name "/winograd/forward1_packed")                                                             \
      ->Unit(benchmark::kMicrosecond)

PIG_BENCH_CONV_LAYER(Enc1, "enc1_32x32x16-32");
PIG_BENCH_CONV_LAYER(Enc2, "enc2_16x16x32-64");
PIG_BENCH_CONV_LAYER(Enc3, "enc3_8x8x64-128");
PIG_BENCH_CONV_PACKED(Enc1, "enc1_32x32x16-32");
PIG_BENCH_CONV_PACKED(Enc2, "enc2_16x16x32-64");
PIG_BENCH_CONV_PACKED(Enc3, "enc3_8x8x64-128");
PIG_BENCH_CONV_LAYER(Dec0, "dec0_4x4x128-64");
PIG_BENCH_CONV_LAYER(Dec1, "dec1_8x8x64-32");
PIG_BENCH_CONV_LAYER(Dec2, "dec2_16x16x32-16");

// The encoder's first stage (3 image channels, 64x64 -> 32x32x16) at batch 1
// with its kernel packed once: as Conv2D runs it (the direct form,
// k4s2_direct.hpp, on an AVX-512 CPU; im2col elsewhere) and as the im2col
// product it replaces, whose floats the direct form gives. `direct` reads 1
// where the direct form ran.
using Enc0 = pig::nn::Conv2D<S, 64, 64, 3, 16>;
void BM_Enc0Forward(benchmark::State& state) {
  auto b = std::make_unique<LayerBench<Enc0, 1>>();
  b->prepare();
  pig::bench::run(state, 2 * layer_macs<Enc0>(), [&] { b->forward_prepared(); });
  state.counters["direct"] = Enc0::Direct::available() ? 1 : 0;
}
void BM_Enc0ForwardIm2col(benchmark::State& state) {
  auto b = std::make_unique<LayerBench<Enc0, 1>>();
  b->prepare();
  auto& c = b->ws.set;
  pig::bench::run(state, 2 * layer_macs<Enc0>(), [&] {
    Eigen::Map<pig::nn::detail::Mat<S, Enc0::K, Enc0::P>, Eigen::AlignedMax> col(c.col.data);
    Enc0::gather<1>(b->in.set.x.map(), col);
    Enc0::KernelPack<1>::product(pig::nn::detail::view_as_mut<16, Enc0::P>(b->out.set.x.map()), c.kp.data, col);
  });
}
BENCHMARK(BM_Enc0Forward)->Name("BM_Conv/enc0_64x64x3-16/forward1_packed")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Enc0ForwardIm2col)->Name("BM_Conv/enc0_64x64x3-16/im2col/forward1_packed")->Unit(benchmark::kMicrosecond);

// The first stage with its norm (LayerNorm over the 16 channels, then SiLU)
// at batch 1, as the image encoder runs it: the conv handing the norm its
// per-pixel statistics (Conv2D::forward_direct_stats, channel_stats.hpp),
// and the direct conv followed by ChannelNorm computing its own. The same
// floats. `fused` reads 1 where the statistics came from the conv.
using Norm0 = pig::nn::ChannelNorm<S, 16, Enc0::P, true>;
struct Stage0Out {
  using Scalar = S;
  pig::Tensor<S, Enc0::P> mu, rstd;
  pig::Tensor<S, Enc0::out_size> y;
  template <class F>
  void each(F&& f) {
    f("mu", mu);
    f("rstd", rstd);
    f("y", y);
  }
};
template <bool Fused>
void BM_Enc0Stage(benchmark::State& state) {
  auto b = std::make_unique<LayerBench<Enc0, 1>>();
  auto np = std::make_unique<pig::Bound<Norm0::Params>>();
  auto o = std::make_unique<pig::Bound<Stage0Out>>();
  pig::Rng rng(5);
  Norm0::init(np->set, rng);
  b->prepare();
  const auto z = pig::nn::detail::view_as_mut<16, Enc0::P>(b->out.set.x.map());
  const auto y = pig::nn::detail::view_as_mut<16, Enc0::P>(o->set.y.map());
  const bool fused = Fused && Enc0::Direct::stats_available();
  pig::bench::run(state, 2 * layer_macs<Enc0>(), [&] {
    if (fused) {
      Enc0::forward_direct_stats(b->in.set.x.map(), S(0.5), b->out.set.x.map(), b->ws.set, S(Norm0::eps),
                                 o->set.mu.data, o->set.rstd.data);
      Norm0::forward_cols_given(np->set, z, o->set.mu.map(), o->set.rstd.map(), z, y);
    } else {
      if (!Enc0::forward_direct(b->in.set.x.map(), S(0.5), b->out.set.x.map(), b->ws.set)) b->forward_prepared();
      Norm0::forward_cols(np->set, z, z, o->set.rstd.map(), y);
    }
    benchmark::DoNotOptimize(o->set.y.data);
  });
  state.counters["fused"] = fused ? 1 : 0;
}
BENCHMARK_TEMPLATE(BM_Enc0Stage, true)->Name("BM_Conv/enc0_64x64x3-16/norm/forward1_packed")->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_Enc0Stage, false)
    ->Name("BM_Conv/enc0_64x64x3-16/norm_unfused/forward1_packed")
    ->Unit(benchmark::kMicrosecond);

}  // namespace
