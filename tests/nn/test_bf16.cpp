// SPDX-License-Identifier: MIT
// bf16 weights for the acting path (nn/bf16_matrix.hpp, nn/bf16_layers.hpp):
// the rounding against hand-worked bit patterns; every product kernel the CPU
// has against the portable one, bit for bit; the product against a double sum
// over the rounded weights; the packed Dense, GRU and MLP head against the
// float layers holding the rounded weights.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <string>

#include "nn_test_util.hpp"
#include "pig/nn/bf16_layers.hpp"
#include "pig/nn/bf16_matrix.hpp"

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
      if (!pig::nn::detail::bf16_kernel_available(k)) continue;
      CAPTURE(static_cast<int>(k));
      io->set.y.map() = io->set.y0.map();
      m.product(io->set.x.map(), io->set.y.map(), acc, k);
      CHECK(std::memcmp(io->set.y.data, io->set.y_ref.data, sizeof(float) * R * B) == 0);
    }
  }
}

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

}  // namespace test_bf16
