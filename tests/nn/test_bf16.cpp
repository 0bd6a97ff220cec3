// SPDX-License-Identifier: MIT
// bf16 weights for the acting path (kernels/bf16_matrix.hpp, nn/bf16_layers.hpp):
// the rounding against hand-worked bit patterns; every product kernel the CPU
// has against the portable one, bit for bit; the product against a double sum
// over the rounded weights; the packed Dense, GRU and MLP head against the
// float layers holding the rounded weights. The bf16 dot product of
// nn::Weights::Bf16Conv (kernels/bf16_dot.hpp): hand-worked sums that show its
// order and its flushes, every kernel against the portable one bit for bit,
// against a double sum; the bf16 encoder against the float one.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "nn_test_util.hpp"
#include "pig/kernels/bf16_dot.hpp"
#include "pig/nn/bf16_encoder.hpp"
#include "pig/nn/bf16_layers.hpp"
#include "pig/kernels/bf16_matrix.hpp"

namespace test_bf16 {

namespace {

using pig::nn::bf16_round;
using pig::nn::bf16_to_float;
using pig::nn::Bf16Kernel;
using pig::test::fill_uniform;

float from_bits(std::uint32_t u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

/// Every matrix ("w") of a parameter set replaced by its bf16 value.
template <class Set>
void round_matrices(Set& set) {
  pig::for_each_tensor(set, [](const std::string& name, auto& t) {
    if (name == "w" || (name.size() > 2 && name.compare(name.size() - 2, 2, ".w") == 0))
      for (int i = 0; i < t.size; ++i) t.data[i] = bf16_to_float(bf16_round(t.data[i]));
  });
}

template <int R, int C, int B>
struct ProductIO {
  using Scalar = float;
  pig::Tensor<float, R, C> w;
  pig::Tensor<float, C, B> x;
  pig::Tensor<float, R, B> y, y_ref, y0;
  template <class F>
  void each(F&& f) {
    f("w", w);
    f("x", x);
    f("y", y);
    f("y_ref", y_ref);
    f("y0", y0);
  }
};

/// Every kernel the CPU has gives the portable kernel's bits, with and
/// without accumulation; the sum is W_bf16 x to float rounding.
template <int R, int C, int B>
void check_product() {
  CAPTURE(R);
  CAPTURE(C);
  pig::Rng rng(R * 1000 + C);
  auto io = std::make_unique<pig::Bound<ProductIO<R, C, B>>>();
  fill_uniform(io->set.w, rng);
  fill_uniform(io->set.x, rng, -3, 3);
  fill_uniform(io->set.y0, rng);
  pig::nn::Bf16Matrix<R, C> m;
  m.pack(io->set.w.map());
  for (int i = 0; i < R; ++i)
    for (int k = 0; k < C; ++k) {
      const float w = io->set.w(i, k);
      REQUIRE(m.at(i, k) == bf16_to_float(bf16_round(w)));
      REQUIRE(std::abs(m.at(i, k) - w) <= std::ldexp(std::abs(w), -8));
    }
  for (bool acc : {false, true}) {
    CAPTURE(acc);
    io->set.y_ref.map() = io->set.y0.map();
    m.product(io->set.x.map(), io->set.y_ref.map(), acc, Bf16Kernel::Portable);
    for (int j = 0; j < B; ++j)
      for (int i = 0; i < R; ++i) {
        double s = acc ? double(io->set.y0(i, j)) : 0.0, mag = std::abs(s);
        for (int k = 0; k < C; ++k) {
          s += double(m.at(i, k)) * double(io->set.x(k, j));
          mag += std::abs(double(m.at(i, k)) * double(io->set.x(k, j)));
        }
        // C + 2 float roundings of partial sums no larger than mag.
        REQUIRE(std::abs(double(io->set.y_ref(i, j)) - s) <= (C + 2) * std::ldexp(mag, -24));
      }
    for (Bf16Kernel k : {Bf16Kernel::Avx2, Bf16Kernel::Avx512}) {
      if (!pig::simd_available(k)) continue;
      CAPTURE(static_cast<int>(k));
      io->set.y.map() = io->set.y0.map();
      m.product(io->set.x.map(), io->set.y.map(), acc, k);
      CHECK(std::memcmp(io->set.y.data, io->set.y_ref.data, sizeof(float) * R * B) == 0);
    }
  }
}

using pig::nn::Bf16DotKernel;

/// Y = W X through Bf16Panels for W (M x K) and X (K x N) given as floats
/// exactly representable in bf16, with `kernel`.
template <int M, int K>
std::vector<float> dot_product(const std::vector<float>& w, const std::vector<float>& x, int n, Bf16DotKernel kernel) {
  Eigen::Matrix<float, M, K> wm;
  for (int i = 0; i < M; ++i)
    for (int k = 0; k < K; ++k) wm(i, k) = w[static_cast<std::size_t>(k) * M + i];
  pig::nn::Bf16Panels<M, K> panels;
  panels.pack(wm);
  std::vector<std::uint16_t> xb(x.size());
  pig::nn::bf16_round_into(x.data(), xb.data(), static_cast<std::ptrdiff_t>(x.size()));
  std::vector<float> y(static_cast<std::size_t>(M) * n, std::numeric_limits<float>::quiet_NaN());
  panels.product(xb.data(), K, y.data(), M, n, kernel);
  return y;
}

/// Every dot kernel the CPU has gives the portable kernel's bits, on random
/// operands with subnormal and zero entries mixed in; the portable sum is
/// within float rounding of a double sum over the rounded operands.
template <int M, int K>
void check_dot(int n) {
  CAPTURE(M);
  CAPTURE(K);
  CAPTURE(n);
  pig::Rng rng(M * 7919 + K * 31 + n);
  std::vector<float> w(static_cast<std::size_t>(M) * K), x(static_cast<std::size_t>(K) * n);
  auto draw = [&](std::vector<float>& v) {
    for (float& f : v) {
      const double u = rng.uniform();
      f = u < 0.05 ? 0.0f : u < 0.1 ? float(rng.uniform(-1, 1)) * 1e-39f : float(rng.uniform(-2, 2));
      f = bf16_to_float(bf16_round(f));
    }
  };
  draw(w);
  draw(x);
  const auto ref = dot_product<M, K>(w, x, n, Bf16DotKernel::Portable);
  // The instruction reads subnormal operands as zero.
  auto operand = [](float f) { return std::abs(f) < std::numeric_limits<float>::min() ? 0.0 : double(f); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < M; ++i) {
      double s = 0, mag = 0;
      for (int k = 0; k < K; ++k) {
        const double a = operand(w[static_cast<std::size_t>(k) * M + i]);
        const double b = operand(x[static_cast<std::size_t>(j) * K + k]);
        s += a * b;
        mag += std::abs(a * b);
      }
      REQUIRE(std::abs(double(ref[static_cast<std::size_t>(j) * M + i]) - s) <= (K + 1) * std::ldexp(mag, -24));
    }
  if (pig::nn::detail::bf16_dot_available(Bf16DotKernel::Avx512Bf16)) {
    const auto y = dot_product<M, K>(w, x, n, Bf16DotKernel::Avx512Bf16);
    CHECK(std::memcmp(y.data(), ref.data(), sizeof(float) * y.size()) == 0);
  }
}

/// The patches of an (H, W, C) image read in place from its zero-bordered
/// copy (Bf16Operand::k4s2_patches) give the product of the im2col matrix
/// (K4S2Patches, the float encoder's), bit for bit, in every kernel.
template <int H, int W, int C, int M>
void check_patches() {
  CAPTURE(H);
  CAPTURE(W);
  CAPTURE(C);
  CAPTURE(M);
  using Patches = pig::nn::detail::K4S2Patches<std::uint16_t, H, W, C>;
  constexpr int K = Patches::K, P = Patches::P;
  pig::Rng rng(H * 131 + W * 17 + C * 5 + M);
  Eigen::Matrix<float, M, K> wm;
  for (int i = 0; i < M; ++i)
    for (int k = 0; k < K; ++k) wm(i, k) = float(rng.uniform(-1, 1));
  pig::nn::Bf16Panels<M, K> panels;
  panels.pack(wm);
  std::vector<std::uint16_t> img(static_cast<std::size_t>(H) * W * C), col(static_cast<std::size_t>(K) * P);
  // Distinct nonzero values, so a patch entry read from the wrong pixel shows.
  for (auto& v : img) v = bf16_round(float(rng.uniform(0.5, 2)));
  Patches::im2col(img.data(), col.data());
  // C spare zeros at the end: the shifted operand below reads one pixel past the image.
  std::vector<std::uint16_t> padded(static_cast<std::size_t>(H + 2) * (W + 2) * C + C, 0);
  for (int h = 0; h < H; ++h)
    std::copy_n(img.data() + static_cast<std::ptrdiff_t>(h) * W * C, W * C,
                padded.data() + (static_cast<std::ptrdiff_t>(h + 1) * (W + 2) + 1) * C);
  const auto op = pig::nn::Bf16Operand::k4s2_patches<H, W, C>(padded.data());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (const auto k : {Bf16DotKernel::Portable, Bf16DotKernel::Avx512Bf16}) {
    if (!pig::nn::detail::bf16_dot_available(k)) continue;
    CAPTURE(static_cast<int>(k));
    std::vector<float> ref(static_cast<std::size_t>(M) * P, nan), y(ref.size(), nan);
    panels.product(col.data(), K, ref.data(), M, P, Bf16DotKernel::Portable);
    panels.product(op, y.data(), M, P, k);
    CHECK(std::memcmp(y.data(), ref.data(), sizeof(float) * y.size()) == 0);
    // A patch moved by one pixel gives another product (the check can fail).
    const auto off = pig::nn::Bf16Operand::k4s2_patches<H, W, C>(padded.data() + C);
    panels.product(off, y.data(), M, P, k);
    CHECK(std::memcmp(y.data(), ref.data(), sizeof(float) * y.size()) != 0);
  }
}

/// The bf16conv encoder test's images and outputs.
template <class Enc>
struct EncoderIO {
  using Scalar = float;
  pig::Tensor<float, Enc::in_size, 2> img;
  pig::Tensor<float, Enc::out_size, 2> e, eb, ep;
  template <class F>
  void each(F&& f) {
    f("img", img);
    f("e", e);
    f("eb", eb);
    f("ep", ep);
  }
};

}  // namespace

TEST_CASE("bf16: rounding to nearest with ties to even, NaN, Inf and overflow") {
  CHECK(bf16_round(1.0f) == 0x3F80);
  CHECK(bf16_round(-1.5f) == 0xBFC0);
  CHECK(bf16_round(from_bits(0x3F808000u)) == 0x3F80);  // tie, 0x3F80 is even
  CHECK(bf16_round(from_bits(0x3F818000u)) == 0x3F82);  // tie, 0x3F82 is even
  CHECK(bf16_round(from_bits(0x3F808001u)) == 0x3F81);  // just above the tie
  CHECK(bf16_round(from_bits(0x3F807FFFu)) == 0x3F80);  // just below it
  CHECK(bf16_round(from_bits(0x3FFFFFFFu)) == 0x4000);  // the carry reaches the exponent
  CHECK(bf16_round(from_bits(0x7F7FFFFFu)) == 0x7F80);  // the largest float overflows to Inf
  CHECK(bf16_round(std::numeric_limits<float>::infinity()) == 0x7F80);
  CHECK(bf16_round(-std::numeric_limits<float>::infinity()) == 0xFF80);
  CHECK(bf16_round(from_bits(0x00000001u)) == 0x0000);  // the smallest subnormal rounds to 0
  CHECK(std::isnan(bf16_to_float(bf16_round(std::numeric_limits<float>::quiet_NaN()))));
  CHECK(std::isnan(bf16_to_float(bf16_round(from_bits(0x7F800001u)))));  // not Inf: the payload is in the low bits
  CHECK(bf16_to_float(0x4049) == 3.140625f);
  CHECK(bf16_to_float(0xC2F7) == -123.5f);
}

TEST_CASE("bf16: every product kernel the CPU has gives the portable kernel's bits") {
  check_product<37, 23, 2>();   // a partial row block, Cols % 4 == 3
  check_product<64, 258, 1>();  // the Small img_in shape's tail of 2
  check_product<16, 4, 3>();
  check_product<3, 1, 1>();
  check_product<200, 513, 1>();
}

TEST_CASE("bf16: packed Dense, GRU and MLP head give the float layers' output on the rounded weights") {
  using S = float;
  constexpr int B = 2;
  pig::Rng rng(5);
  auto close = [](const auto& a, const auto& b, double tol) {
    double worst = 0;
    for (int i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(double(a(i)) - double(b(i))));
    return worst <= tol;
  };

  SUBCASE("Dense with bias") {
    using L = pig::nn::Dense<S, 45, 19, true>;
    auto p = std::make_unique<pig::Bound<L::Params>>(), pr = std::make_unique<pig::Bound<L::Params>>();
    pig::test::fill_set(p->set, rng);
    pr->buffer.copy_from(p->buffer);
    round_matrices(pr->set);
    pig::Bound<pig::nn::detail::TupleSet<S, pig::Tensor<S, 45, B>, pig::Tensor<S, 19, B>, pig::Tensor<S, 19, B>,
                                         pig::Tensor<S, 19, B>>>
        io;
    auto& [xi, y, yr, yf] = io.set.items;
    fill_uniform(xi, rng);
    typename pig::nn::Bf16Packed<L>::Data d;
    pig::nn::Bf16Packed<L>::pack(p->set, d);
    L::Cache<B> c;
    pig::nn::Bf16Packed<L>::forward(p->set, d, xi.map(), y.map(), c);
    L::forward(pr->set, xi.map(), yr.map());
    L::forward(p->set, xi.map(), yf.map());
    CHECK(close(y.map(), yr.map(), 1e-5));
    CHECK(!(y.map() == yf.map()));  // the copies are rounded: not the float weights' output
  }
  SUBCASE("GRU") {
    using L = pig::nn::Gru<S, 24, 13>;
    auto p = std::make_unique<pig::Bound<L::Params>>(), pr = std::make_unique<pig::Bound<L::Params>>();
    L::init(p->set, rng);
    fill_uniform(p->set.norm.scale, rng, 0.5, 2);
    fill_uniform(p->set.norm.bias, rng);
    pr->buffer.copy_from(p->buffer);
    round_matrices(pr->set);
    auto c = std::make_unique<pig::Bound<L::Cache<B>>>();
    pig::Bound<pig::nn::detail::TupleSet<S, pig::Tensor<S, 24, B>, pig::Tensor<S, 13, B>, pig::Tensor<S, 24, B>,
                                         pig::Tensor<S, 24, B>, pig::Tensor<S, 24, B>>>
        io;
    auto& [h, x, hn, hr, hf] = io.set.items;
    fill_uniform(h, rng);
    fill_uniform(x, rng, -2, 2);
    typename pig::nn::Bf16Packed<L>::Data d;
    pig::nn::Bf16Packed<L>::pack(p->set, d);
    pig::nn::Bf16Packed<L>::forward(p->set, d, h.map(), x.map(), hn.map(), c->set);
    L::forward(pr->set, h.map(), x.map(), hr.map(), c->set);
    L::forward(p->set, h.map(), x.map(), hf.map(), c->set);
    CHECK(close(hn.map(), hr.map(), 1e-5));
    CHECK(!(hn.map() == hf.map()));
  }
  SUBCASE("MLP head (LinearNormSilu x 2, output Dense)") {
    using L = pig::nn::MlpHead<S, 30, 6, 32, 32>;
    auto p = std::make_unique<pig::Bound<L::Params>>(), pr = std::make_unique<pig::Bound<L::Params>>();
    pig::test::fill_set(p->set, rng);
    pr->buffer.copy_from(p->buffer);
    round_matrices(pr->set);
    auto c = std::make_unique<pig::Bound<L::Cache<B>>>();
    pig::Bound<pig::nn::detail::TupleSet<S, pig::Tensor<S, 30, B>, pig::Tensor<S, 6, B>, pig::Tensor<S, 6, B>,
                                         pig::Tensor<S, 6, B>>>
        io;
    auto& [x, y, yr, yf] = io.set.items;
    fill_uniform(x, rng, -2, 2);
    typename pig::nn::Bf16Packed<L>::Data d;
    pig::nn::Bf16Packed<L>::pack(p->set, d);
    pig::nn::Bf16Packed<L>::forward(p->set, d, x.map(), y.map(), c->set);
    L::forward(pr->set, x.map(), yr.map(), c->set);
    L::forward(p->set, x.map(), yf.map(), c->set);
    CHECK(close(y.map(), yr.map(), 1e-5));
    CHECK(!(y.map() == yf.map()));
  }
}


TEST_CASE("bf16 dot: the sum's order and flushes, worked by hand, in every kernel") {
  std::vector<Bf16DotKernel> kernels{Bf16DotKernel::Portable};
  if (pig::nn::detail::bf16_dot_available(Bf16DotKernel::Avx512Bf16)) kernels.push_back(Bf16DotKernel::Avx512Bf16);
  const float big = std::ldexp(1.0f, 24);
  for (Bf16DotKernel k : kernels) {
    CAPTURE(static_cast<int>(k));
    // W = (1 1 1 1), X = (1, 2^24, 1, -2^24): odd depth first in each pair,
    // 2^24 + 1 rounds to 2^24 (a tie, to even): 2^24, 2^24, 0, then 1. The
    // exact sum is 2, and taking the even depth first gives 0.
    CHECK(dot_product<1, 4>({1, 1, 1, 1}, {1, big, 1, -big}, 1, k)[0] == 1.0f);
    // 2^-70 * 2^-70 = 2^-140 is subnormal in float: flushed to a zero of its sign.
    const float tiny = std::ldexp(1.0f, -70);
    const float pz = dot_product<1, 2>({tiny, 0}, {tiny, 0}, 1, k)[0];
    const float nz = dot_product<1, 2>({-tiny, 0}, {tiny, 0}, 1, k)[0];
    CHECK(pz == 0.0f);
    CHECK(!std::signbit(pz));
    CHECK(nz == 0.0f);
    CHECK(std::signbit(nz));
    // A bf16 subnormal (2^-133) is read as zero: 2^-133 * 2^100 would be 2^-33.
    CHECK(dot_product<1, 2>({std::ldexp(1.0f, -133), 0}, {std::ldexp(1.0f, 100), 0}, 1, k)[0] == 0.0f);
    // A partial last panel (17 rows) and a column tail (3 of 12): y(i, j) = x(0, j) + x(1, j).
    const auto y = dot_product<17, 2>(std::vector<float>(34, 1.0f), {1, 2, 3, 4, 5, 6}, 3, k);
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 17; ++i) CHECK(y[static_cast<std::size_t>(j) * 17 + i] == float(4 * j + 3));
  }
}

TEST_CASE("bf16 dot: every kernel the CPU has gives the portable kernel's bits") {
  check_dot<16, 48>(29);   // the first encoder stage's shape, a column tail of 5 (and of 1 by 12)
  check_dot<32, 64>(13);   // two panels by 6 columns, a tail of 1
  check_dot<64, 128>(4);   // four panels by 4 columns
  check_dot<40, 18>(7);    // a partial last panel
  check_dot<128, 256>(3);  // four panels, a column tail
}

TEST_CASE("bf16 dot: kernel-4 stride-2 patches read in place give the im2col product's bits") {
  check_patches<10, 10, 3, 16>();  // one panel, 1x12 tiles and a tail, a tile across output rows
  check_patches<8, 12, 3, 20>();   // two panels (2x6 tiles), a partial panel, H != W
  check_patches<6, 6, 2, 64>();    // four panels, 9 columns: 2x6 tiles and a tail
  check_patches<4, 4, 8, 64>();    // 4 columns: the 4x4 tile
}

TEST_CASE("bf16conv encoder: within the bf16 rounding of the float encoder, the same bits in every kernel") {
  // 16x16x3 -> 8x8x8 (im2col) -> 4x4x16 (Winograd, 4 tiles): both forms.
  using Enc = pig::nn::ImageEncoder<float, 8, 16, 3>;
  using BE = pig::nn::Bf16ConvEncoder<Enc>;
  static_assert(!BE::winograd<0> && BE::winograd<1>, "the test needs a stage of each form");
  using IO = EncoderIO<Enc>;
  pig::Rng rng(5);
  auto p = std::make_unique<pig::Bound<Enc::Params>>();
  Enc::init(p->set, rng);
  // Norm scales and biases away from 1 and 0, so that a norm read from the wrong stage shows.
  pig::for_each_tensor(p->set, [&](const std::string& name, auto& t) {
    if (name.find("norm") != std::string::npos)
      for (int i = 0; i < t.size; ++i) t.data[i] += float(rng.uniform(-0.5, 0.5));
  });
  auto io = std::make_unique<pig::Bound<IO>>();
  fill_uniform(io->set.img, rng, 0, 1);
  auto ws = std::make_unique<pig::Bound<Enc::Workspace<2>>>();
  Enc::forward(p->set, io->set.img.map(), io->set.e.map(), ws->set);
  auto d = std::make_unique<BE::Data>();
  BE::pack(p->set, *d, ws->set);
  BE::forward(p->set, *d, io->set.img.map(), io->set.eb.map(), ws->set, Bf16DotKernel::Portable);
  const double worst = (io->set.eb.map() - io->set.e.map()).cwiseAbs().maxCoeff();
  const double mean = (io->set.eb.map() - io->set.e.map()).cwiseAbs().mean();
  CAPTURE(worst);
  CAPTURE(mean);
  // Two stages of operands rounded to 8 bits (relative 2^-9), each followed
  // by a norm of O(1) outputs: close to the float encoder, and not it.
  CHECK(mean > 0);
  CHECK(mean < 0.01);
  CHECK(worst < 0.05);
  // The AVX512_BF16 kernel gives the portable kernel's encoder, bit for bit.
  if (pig::nn::detail::bf16_dot_available(Bf16DotKernel::Avx512Bf16)) {
    BE::forward(p->set, *d, io->set.img.map(), io->set.ep.map(), ws->set, Bf16DotKernel::Avx512Bf16);
    CHECK(std::memcmp(io->set.ep.data, io->set.eb.data, sizeof(float) * io->set.eb.size) == 0);
  }
}

}  // namespace test_bf16
