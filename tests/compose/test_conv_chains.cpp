// SPDX-License-Identifier: MIT
// ImageEncoder and ImageDecoder: forward against a chain of the naive-loop
// references, backward against central differences in double, no heap
// allocation over repeated encoder -> decoder steps, and determinism.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "alloc_counter.hpp"
#include "conv_reference.hpp"
#include "gradcheck.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/nn/image_decoder.hpp"
#include "pig/nn/image_encoder.hpp"

namespace test_conv_chains {

namespace {

using pig::Bound;
using pig::Tensor;

template <class S, int In, int Out, int B>
struct IO {
  using Scalar = S;
  Tensor<S, In, B> x;
  Tensor<S, Out, B> y, dy, target;
  template <class F>
  void each(F&& f) {
    f("x", x);
    f("y", y);
    f("dy", dy);
    f("target", target);
  }
};

/// Perturbs every parameter a little so LN scales/biases are not 1/0 and
/// biases are not 0 (a zero bias would hide a missing bias gradient).
template <class Set>
void jitter(Bound<Set>& p, pig::Rng& rng, double amount) {
  for (std::size_t i = 0; i < p.buffer.size(); ++i) p.buffer.data()[i] += amount * rng.uniform(-1, 1);
}

std::vector<double> column(const double* p, int n) { return std::vector<double>(p, p + n); }
template <class S>
std::vector<double> column(const S* p, int n) {
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) v[i] = double(p[i]);
  return v;
}

/// The encoder from the naive references: (img - 0.5) -> [conv, LN, SiLU] x stages.
template <class Enc>
std::vector<double> ref_encoder(const typename Enc::Params& p, std::vector<double> x, int size, int cin) {
  int h = size, c = cin;
  pig::nn::detail::static_for<0, Enc::num_stages>([&](auto i_) {
    constexpr int I = decltype(i_)::value;
    using Conv = typename Enc::template Stage<I>::Conv;
    const auto& sp = p.template stage<I>();
    if constexpr (I == 0)
      for (auto& v : x) v -= 0.5;
    const int co = Conv::out_channels;
    x = pig::test::ref_conv_same(x.data(), h, h, c, co, 4, 2, [&](int o, int kh, int kw, int ci) {
      return double(sp.conv.w(o, (kh * 4 + kw) * c + ci));
    });
    const auto scale = column(sp.norm.scale.data, co), bias = column(sp.norm.bias.data, co);
    pig::test::ref_channel_norm(x, co, scale.data(), bias.data(), true);
    h /= 2;
    c = co;
  });
  return x;
}

/// The decoder from the naive references: Linear -> [convT, LN, SiLU] x (stages-1) -> convT + b -> + 0.5.
template <class Dec>
std::vector<double> ref_decoder(const typename Dec::Params& p, const std::vector<double>& f, int min_res) {
  using Lin = typename Dec::Linear;
  std::vector<double> x(Lin::out_size);
  for (int r = 0; r < Lin::out_size; ++r) {
    double acc = double(p.linear.b(r));
    for (int k = 0; k < Lin::in_size; ++k) acc += double(p.linear.w(r, k)) * f[k];
    x[r] = acc;
  }
  int h = min_res;
  pig::nn::detail::static_for<0, Dec::num_stages>([&](auto i_) {
    constexpr int I = decltype(i_)::value;
    using St = typename Dec::template Stage<I>;
    const auto& sp = p.template stage<I>();
    const int ci = St::cin, co = St::cout;
    std::vector<double> bias(co, 0.0);
    if constexpr (St::last) bias = column(sp.conv.b.data, co);
    x = pig::test::ref_conv_transpose_jax(
        x.data(), h, h, ci, co, 4, 2,
        [&](int kh, int kw, int c, int o) { return double(sp.conv.w(((3 - kh) * 4 + (3 - kw)) * co + o, c)); },
        bias.data());
    if constexpr (!St::last) {
      const auto scale = column(sp.norm.scale.data, co), nb = column(sp.norm.bias.data, co);
      pig::test::ref_channel_norm(x, co, scale.data(), nb.data(), true);
    }
    h *= 2;
  });
  for (auto& v : x) v += 0.5;
  return x;
}

using pig::nn::ConvAlgo;

template <class S, int Depth, int Size, int B, ConvAlgo Algo = ConvAlgo::Auto>
void check_encoder_forward(double tol) {
  using Enc = pig::nn::ImageEncoder<S, Depth, Size, 3, 4, Algo>;
  auto p = std::make_unique<Bound<typename Enc::Params>>();
  auto io = std::make_unique<Bound<IO<S, Enc::in_size, Enc::out_size, B>>>();
  auto ws = std::make_unique<Bound<typename Enc::template Workspace<B>>>();
  pig::Rng rng(Depth * 100 + Size + B);
  Enc::init(p->set, rng);
  jitter(*p, rng, 0.2);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng, 0, 1);
  io->set.y.flat().setConstant(S(1e30));
  Enc::forward(p->set, io->set.x.map(), io->set.y.map(), ws->set);
  for (int b = 0; b < B; ++b) {
    const auto ref = ref_encoder<Enc>(p->set, column(io->set.x.data + b * Enc::in_size, Enc::in_size), Size, 3);
    REQUIRE(ref.size() == std::size_t(Enc::out_size));
    double worst = 0;
    for (int i = 0; i < Enc::out_size; ++i)
      worst = std::max(worst, std::abs(double(io->set.y(i, b)) - ref[i]) / (1 + std::abs(ref[i])));
    CHECK(worst < tol);
  }
}

template <class S, int Depth, int Feat, int Size, int B, ConvAlgo Algo = ConvAlgo::Auto>
void check_decoder_forward(double tol) {
  using Dec = pig::nn::ImageDecoder<S, Depth, Feat, Size, 3, 4, Algo>;
  auto p = std::make_unique<Bound<typename Dec::Params>>();
  auto io = std::make_unique<Bound<IO<S, Feat, Dec::out_size, B>>>();
  auto ws = std::make_unique<Bound<typename Dec::template Workspace<B>>>();
  pig::Rng rng(Depth * 100 + Size + B + 7);
  Dec::init(p->set, rng);
  jitter(*p, rng, 0.2);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng);
  io->set.y.flat().setConstant(S(1e30));
  Dec::forward(p->set, io->set.x.map(), io->set.y.map(), ws->set);
  for (int b = 0; b < B; ++b) {
    const auto ref = ref_decoder<Dec>(p->set, column(io->set.x.data + b * Feat, Feat), 4);
    REQUIRE(ref.size() == std::size_t(Dec::out_size));
    double worst = 0;
    for (int i = 0; i < Dec::out_size; ++i)
      worst = std::max(worst, std::abs(double(io->set.y(i, b)) - ref[i]) / (1 + std::abs(ref[i])));
    CHECK(worst < tol);
  }
}

}  // namespace

TEST_CASE("image_encoder: forward matches the chain of naive references") {
  using E64 = pig::nn::ImageEncoder<float, 2, 64>;
  static_assert(E64::num_stages == 4 && E64::out_size == 4 * 4 * 16, "64x64 -> 4x4x(8 depth)");
  static_assert(pig::nn::ImageEncoder<float, 32>::out_size == 4096, "SafeDreamer's depth 32 embeds into 4096");
  SUBCASE("16x16x3, depth 4, batch 1 (double)") { check_encoder_forward<double, 4, 16, 1>(1e-12); }
  SUBCASE("64x64x3, depth 2, batch 1 (double)") { check_encoder_forward<double, 2, 64, 1>(1e-12); }
  SUBCASE("64x64x3, depth 2, batch 3 (float)") { check_encoder_forward<float, 2, 64, 3>(2e-4); }
  SUBCASE("16x16x3, depth 4, batch 3, every stage in Winograd form (double)") {
    check_encoder_forward<double, 4, 16, 3, ConvAlgo::Winograd>(1e-12);
  }
  SUBCASE("64x64x3, depth 16 (Small), batch 2, Auto (float)") {
    static_assert(pig::nn::ImageEncoder<float, 16, 64>::Stage<1>::Conv::winograd<2>, "stage 1: 256 tiles, Winograd");
    check_encoder_forward<float, 16, 64, 2>(2e-4);
  }
}

TEST_CASE("image_encoder: the first stage's statistics from the conv give the norm's own floats, bit for bit") {
  // Small's first stage (3 -> 16 channels) hands ChannelNorm its statistics
  // where the direct form runs (Conv2D::forward_direct_stats). Batch 3 runs
  // a block of 2 and a tail of 1, so the per-block means and the batch's
  // 1/sigma are addressed at an offset too.
  using Enc = pig::nn::ImageEncoder<float, 16, 64>;
  using St = Enc::Stage<0>;
  constexpr int B = 3, P = St::Conv::P, C = 16;
  static_assert(St::Conv::block<B> == 2, "expects a 2 + 1 block split");
  static_assert(St::fused_stats<B> == bool(PIG_SIMD_X86), "the first stage fuses its statistics in x86 builds");
  static_assert(!Enc::Stage<1>::fused_stats<B>, "later stages compute their own");
  auto p = std::make_unique<Bound<Enc::Params>>();
  auto io = std::make_unique<Bound<IO<float, Enc::in_size, Enc::out_size, B>>>();
  auto ws = std::make_unique<Bound<Enc::Workspace<B>>>();
  pig::Rng rng(77);
  Enc::init(p->set, rng);
  jitter(*p, rng, 0.2);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng, 0, 1);
  Enc::forward(p->set, io->set.x.map(), io->set.y.map(), ws->set);
  // The stage unfused: the conv on img - 0.5, then the norm's forward.
  using Conv = St::Conv;
  auto ref = std::make_unique<Bound<IO<float, Conv::in_size, Conv::out_size, B>>>();
  auto cache = std::make_unique<Bound<Conv::Cache<B>>>();
  ref->set.x.map() = io->set.x.map().array() - 0.5f;
  Conv::forward(p->set.stage<0>().conv, ref->set.x.map(), ref->set.y.map(), cache->set);
  std::vector<float> xh(std::size_t(Conv::out_size) * B), y(xh.size()), r(std::size_t(P) * B);
  Eigen::Map<Eigen::Matrix<float, C, P * B>> xhm(xh.data()), ym(y.data());
  Eigen::Map<Eigen::Matrix<float, P * B, 1>> rm(r.data());
  xhm = Eigen::Map<const Eigen::Matrix<float, C, P * B>>(ref->set.y.data);
  St::Norm::forward_cols(p->set.stage<0>().norm, xhm, xhm, rm, ym);
  const auto& w = ws->set.stage<0>();
  CHECK(std::memcmp(xh.data(), w.xhat.data, sizeof(float) * xh.size()) == 0);
  CHECK(std::memcmp(r.data(), w.rstd.data, sizeof(float) * r.size()) == 0);
  CHECK(std::memcmp(y.data(), w.y.data, sizeof(float) * y.size()) == 0);
}

TEST_CASE("image_decoder: forward matches the chain of naive references") {
  using D64 = pig::nn::ImageDecoder<float, 2, 24, 64>;
  static_assert(D64::num_stages == 4 && D64::out_size == 64 * 64 * 3 && D64::Linear::out_size == 4 * 4 * 16,
                "feature -> 4x4x(8 depth) -> 64x64x3");
  SUBCASE("16x16x3, depth 4, batch 1 (double)") { check_decoder_forward<double, 4, 10, 16, 1>(1e-12); }
  SUBCASE("64x64x3, depth 2, batch 1 (double)") { check_decoder_forward<double, 2, 24, 64, 1>(1e-12); }
  SUBCASE("64x64x3, depth 2, batch 3 (float)") { check_decoder_forward<float, 2, 24, 64, 3>(2e-4); }
  SUBCASE("16x16x3, depth 4, batch 1, every stage in Winograd form (double)") {
    check_decoder_forward<double, 4, 10, 16, 1, ConvAlgo::Winograd>(1e-12);
  }
}

namespace {
template <ConvAlgo Algo>
void check_encoder_gradients(std::uint64_t seed) {
  using Enc = pig::nn::ImageEncoder<double, 4, 16, 3, 4, Algo>;
  constexpr int B = 3;
  auto p = std::make_unique<Bound<typename Enc::Params>>();
  auto g = std::make_unique<Bound<typename Enc::Grads>>();
  auto io = std::make_unique<Bound<IO<double, Enc::in_size, Enc::out_size, B>>>();
  auto ws = std::make_unique<Bound<typename Enc::template Workspace<B>>>();
  REQUIRE(p->buffer.size() == g->buffer.size());
  pig::Rng rng(seed);
  Enc::init(p->set, rng);
  jitter(*p, rng, 0.2);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng, 0, 1);
  pig::test::fill_uniform(io->set.dy.data, io->set.dy.size, rng);
  auto loss = [&] {
    Enc::forward(p->set, io->set.x.map(), io->set.y.map(), ws->set);
    return (io->set.y.flat().array() * io->set.dy.flat().array()).sum();
  };
  loss();
  Enc::backward(p->set, io->set.x.map(), ws->set, io->set.dy.map(), g->set);
  // Every stage's tensors get checked: all of them, not a random subset.
  const auto r = pig::test::check_gradient(p->buffer.data(), g->buffer.data(), p->buffer.size(), loss, 1e-5,
                                           p->buffer.size());
  CHECK(r.max_rel_error < 1e-6);
  CHECK(r.nonzero > r.checked / 2);
}
}  // namespace

TEST_CASE("image_encoder: backward matches central differences (double, 16x16x3, depth 4)") {
  SUBCASE("Auto (im2col at these sizes)") { check_encoder_gradients<ConvAlgo::Auto>(21); }
  SUBCASE("every stage in Winograd form") { check_encoder_gradients<ConvAlgo::Winograd>(21); }
}

namespace {
template <ConvAlgo Algo>
void check_decoder_gradients(std::uint64_t seed) {
  using Dec = pig::nn::ImageDecoder<double, 4, 10, 16, 3, 4, Algo>;
  constexpr int B = 3;
  auto p = std::make_unique<Bound<typename Dec::Params>>();
  auto g = std::make_unique<Bound<typename Dec::Grads>>();
  auto io = std::make_unique<Bound<IO<double, 10, Dec::out_size, B>>>();
  auto df = std::make_unique<Bound<IO<double, 10, 1, B>>>();
  auto ws = std::make_unique<Bound<typename Dec::template Workspace<B>>>();
  REQUIRE(p->buffer.size() == g->buffer.size());
  pig::Rng rng(seed);
  Dec::init(p->set, rng);
  jitter(*p, rng, 0.2);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng);
  pig::test::fill_uniform(io->set.target.data, io->set.target.size, rng, 0, 1);
  // The sum-of-squares loss and its gradient are part of what is checked.
  auto loss = [&] {
    Dec::forward(p->set, io->set.x.map(), io->set.y.map(), ws->set);
    return Dec::sum_squares_loss(io->set.y.map(), io->set.target.map(), io->set.dy.map());
  };
  loss();
  Dec::backward(p->set, io->set.x.map(), ws->set, io->set.dy.map(), df->set.x.map(), g->set);
  const auto r = pig::test::check_gradient(p->buffer.data(), g->buffer.data(), p->buffer.size(), loss, 1e-5, 1500);
  CHECK(r.max_rel_error < 1e-6);
  CHECK(r.nonzero > r.checked / 2);
  const auto rf = pig::test::check_gradient(io->set.x.data, df->set.x.data, io->set.x.size, loss, 1e-5);
  CHECK(rf.max_rel_error < 1e-6);
  CHECK(rf.nonzero == rf.checked);
}
}  // namespace

TEST_CASE("image_decoder: backward matches central differences (double, 16x16x3, depth 4)") {
  SUBCASE("Auto (im2col at these sizes)") { check_decoder_gradients<ConvAlgo::Auto>(22); }
  SUBCASE("every stage in Winograd form") { check_decoder_gradients<ConvAlgo::Winograd>(22); }
}

namespace {

/// Encoder -> decoder on the embedding (Feat = the encoder's out_size) ->
/// sum-of-squares loss against the input image -> backward through both.
template <class S, int Depth, int B>
struct AutoEncoder {
  using Enc = pig::nn::ImageEncoder<S, Depth, 64>;
  using Dec = pig::nn::ImageDecoder<S, Depth, Enc::out_size, 64>;
  Bound<typename Enc::Params> pe;
  Bound<typename Enc::Grads> ge;
  Bound<typename Enc::template Workspace<B>> we;
  Bound<typename Dec::Params> pd;
  Bound<typename Dec::Grads> gd;
  Bound<typename Dec::template Workspace<B>> wd;
  Bound<IO<S, Enc::out_size, Dec::out_size, B>> io;  // x: embedding e, y: reconstruction, dy: its gradient
  Bound<IO<S, 1, Enc::out_size, B>> emb;             // y: de = dL/de from the decoder
  Bound<IO<S, Dec::out_size, 1, B>> img;             // x: the image (input and target)

  explicit AutoEncoder(std::uint64_t seed) {
    pig::Rng rng(seed);
    Enc::init(pe.set, rng);
    Dec::init(pd.set, rng);
    pig::test::fill_uniform(img.set.x.data, img.set.x.size, rng, 0, 1);
  }
  S step() {
    ge.buffer.set_zero();
    gd.buffer.set_zero();
    emb.set.y.flat().setZero();
    Enc::forward(pe.set, img.set.x.map(), io.set.x.map(), we.set);
    Dec::forward(pd.set, io.set.x.map(), io.set.y.map(), wd.set);
    const S loss = Dec::sum_squares_loss(io.set.y.map(), img.set.x.map(), io.set.dy.map(), S(1) / B);
    Dec::backward(pd.set, io.set.x.map(), wd.set, io.set.dy.map(), emb.set.y.map(), gd.set);
    Enc::backward(pe.set, img.set.x.map(), we.set, emb.set.y.map(), ge.set);
    return loss;
  }
};

}  // namespace

TEST_CASE("image encoder -> decoder: no heap allocation after warm-up") {
  auto ae = std::make_unique<AutoEncoder<float, 4, 3>>(31);
  ae->step();
  pig::test::AllocScope scope;
  float total = 0;
  for (int i = 0; i < 3; ++i) total += ae->step();
  CHECK(scope.count() == 0);
  CHECK(std::isfinite(total));
  if (!pig::test::counts_malloc()) MESSAGE("only operator new is counted in this build");
}

TEST_CASE("image encoder -> decoder: deterministic") {
  auto a = std::make_unique<AutoEncoder<float, 4, 3>>(41);
  auto b = std::make_unique<AutoEncoder<float, 4, 3>>(41);
  const float la = a->step(), lb = b->step();
  CHECK(la == lb);
  CHECK(la > 0);
  REQUIRE(a->ge.buffer.size() == b->ge.buffer.size());
  CHECK(std::memcmp(a->ge.buffer.data(), b->ge.buffer.data(), a->ge.buffer.size() * sizeof(float)) == 0);
  CHECK(std::memcmp(a->gd.buffer.data(), b->gd.buffer.data(), a->gd.buffer.size() * sizeof(float)) == 0);
  // Re-running in the same workspaces gives the same bits (no state leaks between calls).
  std::vector<float> ge(a->ge.buffer.data(), a->ge.buffer.data() + a->ge.buffer.size());
  CHECK(a->step() == la);
  CHECK(std::memcmp(a->ge.buffer.data(), ge.data(), ge.size() * sizeof(float)) == 0);
  CHECK(a->ge.buffer.flat().squaredNorm() > 0);
}

}  // namespace test_conv_chains
