// SPDX-License-Identifier: MIT
// Conv2D, ConvTranspose2D and ChannelNorm: forward against naive loops written
// from the definitions (conv_reference.hpp), backward against central
// differences in double.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "conv_reference.hpp"
#include "gradcheck.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/nn/channel_norm.hpp"
#include "pig/nn/conv2d.hpp"
#include "pig/nn/conv_transpose2d.hpp"
#include "pig/kernels/winograd_k4s2.hpp"

namespace test_conv_layers {

namespace {

using pig::Bound;
using pig::Tensor;

/// Input, output and their gradients of one layer call.
template <class S, int In, int Out, int B>
struct IO {
  using Scalar = S;
  Tensor<S, In, B> x, dx;
  Tensor<S, Out, B> y, dy;
  template <class F>
  void each(F&& f) {
    f("x", x);
    f("dx", dx);
    f("y", y);
    f("dy", dy);
  }
};

template <class S>
double tol_for() {
  return sizeof(S) == 4 ? 2e-5 : 1e-11;
}

/// Largest |a - b| / (1 + |b|) over the batch's images.
template <class S, int R, int B>
double max_err(const Tensor<S, R, B>& y, int b, const std::vector<double>& ref) {
  double worst = 0;
  for (int i = 0; i < R; ++i) worst = std::max(worst, std::abs(double(y(i, b)) - ref[i]) / (1 + std::abs(ref[i])));
  return worst;
}

using pig::nn::ConvAlgo;

template <class S, int H, int W, int Cin, int Cout, int B, ConvAlgo Algo = ConvAlgo::Auto>
void check_conv_forward() {
  using L = pig::nn::Conv2D<S, H, W, Cin, Cout, Algo>;
  auto p = std::make_unique<Bound<typename L::Params>>();
  auto io = std::make_unique<Bound<IO<S, L::in_size, L::out_size, B>>>();
  auto c = std::make_unique<Bound<typename L::template Cache<B>>>();
  pig::Rng rng(H * 1000 + W * 100 + Cin * 10 + Cout + B);
  pig::test::fill_uniform(p->set.w.data, p->set.w.size, rng);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng);
  io->set.y.flat().setConstant(S(1e30));  // forward must overwrite every entry
  L::forward(p->set, io->set.x.map(), io->set.y.map(), c->set);
  const auto& w = p->set.w;
  for (int b = 0; b < B; ++b) {
    std::vector<double> x(io->set.x.data + b * L::in_size, io->set.x.data + (b + 1) * L::in_size);
    const auto ref = pig::test::ref_conv_same(x.data(), H, W, Cin, Cout, 4, 2, [&](int o, int kh, int kw, int ci) {
      return double(w(o, (kh * 4 + kw) * Cin + ci));
    });
    REQUIRE(ref.size() == std::size_t(L::out_size));
    CHECK(max_err(io->set.y, b, ref) < tol_for<S>() * 16 * Cin);
  }
}

/// How many of the n floats at a and b differ in their bits.
int differing_floats(const float* a, const float* b, std::size_t n) {
  int count = 0;
  for (std::size_t i = 0; i < n; ++i) count += std::memcmp(a + i, b + i, sizeof(float)) != 0;
  return count;
}

/// The direct form of the first stage (k4s2_direct.hpp) against Conv2D's
/// im2col product of x - shift, bit for bit: that product is what
/// forward_prepared computes where the direct form does not run. The scratch
/// is filled with NaN first, so a plane border left unwritten shows.
template <int H, int W, int Cin, int Cout, int B, ConvAlgo Algo = ConvAlgo::Auto>
void check_direct_form() {
  using L = pig::nn::Conv2D<float, H, W, Cin, Cout, Algo>;
  static_assert(L::template direct<B>, "the direct form covers this shape");
  constexpr int Nb = L::template block<B>, P = L::P, K = L::K;
  auto p = std::make_unique<Bound<typename L::Params>>();
  auto io = std::make_unique<Bound<IO<float, L::in_size, L::out_size, B>>>();
  auto xs = std::make_unique<Bound<IO<float, L::in_size, L::out_size, 1>>>();
  auto c = std::make_unique<Bound<typename L::template Cache<B>>>();
  pig::Rng rng(H * 1000 + W * 100 + Cin * 10 + Cout + B);
  pig::test::fill_uniform(p->set.w.data, p->set.w.size, rng);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng);
  L::prepare_forward(p->set, c->set);
  if (!L::Direct::available()) {
    MESSAGE("no AVX-512 on this CPU: the direct form does not run, and forward_direct must say so");
    CHECK_FALSE(L::forward_direct(io->set.x.map().template leftCols<Nb>(), 0.5f,
                                  io->set.y.map().template leftCols<Nb>(), c->set));
    return;
  }
  // Reference, image by image: x - shift, its patch matrix, the packed product.
  const auto reference = [&](float shift) {
    std::vector<float> ref(std::size_t(L::out_size) * B);
    for (int b = 0; b < B; ++b) {
      xs->set.x.map() = io->set.x.map().col(b).array() - shift;
      Eigen::Map<pig::nn::detail::Mat<float, K, P>, Eigen::AlignedMax> col(c->set.col.data);
      L::template gather<1>(xs->set.x.map(), col);
      L::template KernelPack<B>::product(pig::nn::detail::view_as_mut<Cout, P>(xs->set.y.map()), c->set.kp.data, col);
      std::copy(xs->set.y.data, xs->set.y.data + L::out_size, ref.begin() + std::ptrdiff_t(b) * L::out_size);
    }
    return ref;
  };
  const std::vector<float> ref0 = reference(0.0f);
  for (const float shift : {0.0f, 0.5f}) {
    CAPTURE(shift);
    const std::vector<float> ref = shift == 0.0f ? ref0 : reference(shift);
    c->set.col.flat().setConstant(std::numeric_limits<float>::quiet_NaN());
    io->set.y.flat().setConstant(1e30f);
    for (int b0 = 0; b0 + Nb <= B; b0 += Nb)
      REQUIRE(L::forward_direct(io->set.x.map().template middleCols<Nb>(b0), shift,
                                io->set.y.map().template middleCols<Nb>(b0), c->set));
    if constexpr (B % Nb != 0)
      REQUIRE(L::forward_direct(io->set.x.map().template rightCols<B % Nb>(), shift,
                                io->set.y.map().template rightCols<B % Nb>(), c->set));
    CHECK(differing_floats(ref.data(), io->set.y.data, ref.size()) == 0);
  }
  // forward() takes the direct form with shift 0.
  L::forward(p->set, io->set.x.map(), io->set.y.map(), c->set);
  for (int b = 0; b < B; ++b)
    CHECK(std::memcmp(ref0.data() + std::ptrdiff_t(b) * L::out_size, io->set.y.data + std::ptrdiff_t(b) * L::out_size,
                      sizeof(float) * L::out_size) == 0);
}

/// The direct form's per-pixel statistics (Conv2D::forward_direct_stats)
/// followed by ChannelNorm::forward_cols_given, against the conv's forward
/// and ChannelNorm::forward_cols on its output: the conv output, xhat, 1/sigma
/// and the norm's output bit for bit, and the means against channel_mean.
template <int H, int W, int Cin, int B>
void check_direct_stats() {
  using L = pig::nn::Conv2D<float, H, W, Cin, 16>;
  using Norm = pig::nn::ChannelNorm<float, 16, L::P, true>;
  static_assert(L::template direct<B>, "the direct form covers this shape");
  constexpr int Nb = L::template block<B>, P = L::P;
  auto p = std::make_unique<Bound<typename L::Params>>();
  auto np = std::make_unique<Bound<typename Norm::Params>>();
  auto io = std::make_unique<Bound<IO<float, L::in_size, L::out_size, B>>>();
  auto c = std::make_unique<Bound<typename L::template Cache<B>>>();
  pig::Rng rng(H * 1000 + W * 100 + Cin * 10 + B + 7);
  pig::test::fill_uniform(p->set.w.data, p->set.w.size, rng);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng, 0, 1);
  pig::test::fill_uniform(np->set.scale.data, 16, rng, 0.5, 1.5);
  pig::test::fill_uniform(np->set.bias.data, 16, rng, -0.5, 0.5);
  L::prepare_forward(p->set, c->set);
  const bool expect = L::Direct::available() && pig::nn::detail::Stats16::tree != pig::nn::detail::Stats16::Tree::Unknown;
  // The probe must agree wherever the CPU and the build allow the form: a
  // wrong order or a fused square in Stats16 fails here, not only in speed.
  REQUIRE(L::Direct::stats_available() == expect);
  std::vector<float> mu(std::size_t(P) * Nb), rstd(std::size_t(P) * B);
  if (!expect) {
    MESSAGE("no AVX-512 on this CPU, or an Eigen reduction order Stats16 does not know: forward_direct_stats declines");
    CHECK_FALSE(L::forward_direct_stats(io->set.x.map().template leftCols<Nb>(), 0.5f,
                                        io->set.y.map().template leftCols<Nb>(), c->set, float(Norm::eps), mu.data(),
                                        rstd.data()));
    return;
  }
  // Reference: x - 0.5, the conv's forward, the norm on its output.
  auto xs = std::make_unique<Bound<IO<float, L::in_size, L::out_size, B>>>();
  xs->set.x.map() = io->set.x.map().array() - 0.5f;
  L::forward(p->set, xs->set.x.map(), xs->set.y.map(), c->set);
  const std::vector<float> z_ref(xs->set.y.data, xs->set.y.data + L::out_size * B);
  std::vector<float> xhat_ref(z_ref.size()), y_ref(z_ref.size()), r_ref(std::size_t(P) * B);
  {
    Eigen::Map<Eigen::Matrix<float, 16, P * B>> z(xs->set.y.data), xh(xhat_ref.data()), y(y_ref.data());
    Eigen::Map<Eigen::Matrix<float, P * B, 1>> r(r_ref.data());
    xh = z;
    Norm::forward_cols(np->set, xh, xh, r, y);
  }
  // The fused form, block by block, over NaN-filled outputs and scratch.
  c->set.col.flat().setConstant(std::numeric_limits<float>::quiet_NaN());
  io->set.y.flat().setConstant(std::numeric_limits<float>::quiet_NaN());
  std::fill(rstd.begin(), rstd.end(), std::numeric_limits<float>::quiet_NaN());
  std::vector<float> yn(z_ref.size(), std::numeric_limits<float>::quiet_NaN());
  int mu_wrong = 0;
  const auto block = [&](auto n_, int b0) {
    constexpr int N = decltype(n_)::value;
    std::fill(mu.begin(), mu.end(), std::numeric_limits<float>::quiet_NaN());
    REQUIRE(L::forward_direct_stats(io->set.x.map().template middleCols<N>(b0), 0.5f,
                                    io->set.y.map().template middleCols<N>(b0), c->set, float(Norm::eps), mu.data(),
                                    rstd.data() + std::ptrdiff_t(b0) * P));
    Eigen::Map<Eigen::Matrix<float, 16, P * N>> z(io->set.y.data + std::ptrdiff_t(b0) * L::out_size);
    Eigen::Map<Eigen::Matrix<float, 16, P * N>> y(yn.data() + std::ptrdiff_t(b0) * L::out_size);
    const Eigen::Map<const Eigen::Matrix<float, 16, P * N>> zr(z_ref.data() + std::ptrdiff_t(b0) * L::out_size);
    for (int j = 0; j < P * N; ++j) {
      const float m = pig::nn::detail::channel_mean(zr.col(j));
      mu_wrong += std::memcmp(&m, &mu[std::size_t(j)], 4) != 0;
    }
    Norm::forward_cols_given(np->set, z, Eigen::Map<const Eigen::Matrix<float, P * N, 1>>(mu.data()),
                             Eigen::Map<const Eigen::Matrix<float, P * N, 1>>(rstd.data() + std::ptrdiff_t(b0) * P), z,
                             y);
  };
  pig::nn::detail::for_each_block<B, Nb>(block);
  CHECK(mu_wrong == 0);
  CHECK(differing_floats(r_ref.data(), rstd.data(), r_ref.size()) == 0);
  CHECK(differing_floats(xhat_ref.data(), io->set.y.data, xhat_ref.size()) == 0);
  CHECK(differing_floats(y_ref.data(), yn.data(), y_ref.size()) == 0);
}

/// WinogradK4S2's chunked input transform against its whole-tile form, bit
/// for bit, over N images (border tiles included).
template <class S, int H, int W, int C, int Cf, int N>
void check_chunked_input_transform() {
  using Wn = pig::nn::detail::WinogradK4S2<S, H, W, C, Cf>;
  static_assert(C % Wn::kChunk == 0, "the chunked form covers this shape");
  std::vector<S> x(static_cast<std::size_t>(H * W * C * N)), a(static_cast<std::size_t>(Wn::v_per_image * N)), b(a.size());
  pig::Rng rng(H * 100 + W * 10 + C + N);
  pig::test::fill_uniform(x.data(), static_cast<int>(x.size()), rng);
  std::fill(a.begin(), a.end(), S(1e30));
  std::fill(b.begin(), b.end(), S(-1e30));
  Wn::template transform_input_chunked<N>(x.data(), H * W * C, a.data());
  Wn::template transform_input_tiles<N>(x.data(), H * W * C, b.data());
  CHECK(std::memcmp(a.data(), b.data(), sizeof(S) * a.size()) == 0);
}

template <class S, int H, int W, int Cin, int Cout, bool Bias, int B, ConvAlgo Algo = ConvAlgo::Auto>
void check_conv_transpose_forward() {
  using L = pig::nn::ConvTranspose2D<S, H, W, Cin, Cout, Bias, Algo>;
  auto p = std::make_unique<Bound<typename L::Params>>();
  auto io = std::make_unique<Bound<IO<S, L::in_size, L::out_size, B>>>();
  auto c = std::make_unique<Bound<typename L::template Cache<B>>>();
  pig::Rng rng(H * 1000 + W * 100 + Cin * 10 + Cout + B + Bias);
  pig::test::fill_uniform(p->set.w.data, p->set.w.size, rng);
  std::vector<double> bias(Cout, 0.0);
  if constexpr (Bias) {
    pig::test::fill_uniform(p->set.b.data, Cout, rng);
    for (int o = 0; o < Cout; ++o) bias[o] = double(p->set.b(o));
  }
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng);
  io->set.y.flat().setConstant(S(1e30));
  L::forward(p->set, io->set.x.map(), io->set.y.map(), c->set);
  const auto& w = p->set.w;
  for (int b = 0; b < B; ++b) {
    std::vector<double> x(io->set.x.data + b * L::in_size, io->set.x.data + (b + 1) * L::in_size);
    // Documented orientation: our tap (th, tw) = JAX kernel entry (3-th, 3-tw).
    const auto ref = pig::test::ref_conv_transpose_jax(
        x.data(), H, W, Cin, Cout, 4, 2,
        [&](int kh, int kw, int ci, int o) { return double(w(((3 - kh) * 4 + (3 - kw)) * Cout + o, ci)); },
        Bias ? bias.data() : nullptr);
    REQUIRE(ref.size() == std::size_t(L::out_size));
    CHECK(max_err(io->set.y, b, ref) < tol_for<S>() * 4 * Cin);
  }
}

template <class S, int C, int P, bool Silu, int B>
void check_norm_forward() {
  using L = pig::nn::ChannelNorm<S, C, P, Silu>;
  auto p = std::make_unique<Bound<typename L::Params>>();
  auto io = std::make_unique<Bound<IO<S, L::in_size, L::out_size, B>>>();
  auto c = std::make_unique<Bound<typename L::template Cache<B>>>();
  pig::Rng rng(C * 10 + P);
  pig::test::fill_uniform(p->set.scale.data, C, rng, 0.5, 1.5);
  pig::test::fill_uniform(p->set.bias.data, C, rng);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng, -3, 3);
  L::forward(p->set, io->set.x.map(), io->set.y.map(), c->set);
  std::vector<double> ref(io->set.x.data, io->set.x.data + io->set.x.size), scale(C), bias(C);
  for (int i = 0; i < C; ++i) scale[i] = double(p->set.scale(i)), bias[i] = double(p->set.bias(i));
  pig::test::ref_channel_norm(ref, C, scale.data(), bias.data(), Silu);
  double worst = 0;
  for (int i = 0; i < io->set.y.size; ++i) worst = std::max(worst, std::abs(double(io->set.y.data[i]) - ref[i]));
  CHECK(worst < (sizeof(S) == 4 ? 1e-5 : 1e-12));
}

/// Loss L = sum(r * y) with fixed random r = dy; checks dL/dparams and dL/dx.
/// Convolutions are linear in w and x, so a large step eps is exact there and
/// keeps rounding out of the difference quotient.
template <class L, int B, class InitParams>
void check_layer_gradients(InitParams&& init_params, std::uint64_t seed, double eps) {
  using S = typename L::Scalar;
  auto p = std::make_unique<Bound<typename L::Params>>();
  auto g = std::make_unique<Bound<typename L::Grads>>();
  auto io = std::make_unique<Bound<IO<S, L::in_size, L::out_size, B>>>();
  auto c = std::make_unique<Bound<typename L::template Cache<B>>>();
  auto ws = std::make_unique<Bound<typename L::template Workspace<B>>>();
  pig::Rng rng(seed);
  init_params(p->set, rng);
  pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng);
  pig::test::fill_uniform(io->set.dy.data, io->set.dy.size, rng);
  auto loss = [&] {
    L::forward(p->set, io->set.x.map(), io->set.y.map(), c->set);
    return (io->set.y.flat().array() * io->set.dy.flat().array()).sum();
  };
  loss();
  // Accumulation: start from a known non-zero dx and check it is added to.
  io->set.dx.flat().setConstant(S(0.25));
  L::backward(p->set, c->set, ws->set, io->set.x.map(), io->set.y.map(), io->set.dy.map(), io->set.dx.map(), g->set);
  io->set.dx.flat().array() -= S(0.25);
  const auto rp = pig::test::check_gradient(p->buffer.data(), g->buffer.data(), p->buffer.size(), loss, eps, 300, seed);
  CHECK(rp.max_rel_error < 1e-6);
  CHECK(rp.nonzero > rp.checked / 2);
  const auto rx = pig::test::check_gradient(io->set.x.data, io->set.dx.data, io->set.x.size, loss, eps, 300, seed);
  CHECK(rx.max_rel_error < 1e-6);
  CHECK(rx.nonzero > rx.checked / 2);
}

}  // namespace

TEST_CASE("conv2d: forward matches the naive SAME convolution") {
  SUBCASE("3 -> 4 channels, 8x8, batch 1") { check_conv_forward<double, 8, 8, 3, 4, 1>(); }
  SUBCASE("5 -> 8 channels, 6x10 (non-square), batch 3") { check_conv_forward<double, 6, 10, 5, 8, 3>(); }
  SUBCASE("2 -> 3 channels, 2x2 (both borders in one patch)") { check_conv_forward<double, 2, 2, 2, 3, 3>(); }
  SUBCASE("float 16 -> 8, 32x32, batch 3: one image per block") {
    using L = pig::nn::Conv2D<float, 32, 32, 16, 8, ConvAlgo::Im2col>;
    static_assert(L::block<3> == 2 && !L::winograd<3>, "expects a 2 + 1 block split");
    check_conv_forward<float, 32, 32, 16, 8, 3, ConvAlgo::Im2col>();
  }
  SUBCASE("float 16 -> 8, 16x16, batch 11: full blocks plus a tail") {
    static_assert(pig::nn::Conv2D<float, 16, 16, 16, 8, ConvAlgo::Im2col>::block<11> == 8,
                  "expects an 8 + 3 block split");
    check_conv_forward<float, 16, 16, 16, 8, 11, ConvAlgo::Im2col>();
  }
  SUBCASE("float 3 -> 16, 64x64, batch 1 (the encoder's first stage)") { check_conv_forward<float, 64, 64, 3, 16, 1>(); }
}

TEST_CASE("conv2d: the direct first-stage form gives the im2col product's floats, bit for bit") {
#if !PIG_SIMD_X86
  static_assert(!pig::nn::Conv2D<float, 64, 64, 3, 16>::direct<1>, "the direct form is x86 (AVX-512) code");
  MESSAGE("not an x86 build: the direct form is not compiled");
#else
  static_assert(pig::nn::Conv2D<float, 64, 64, 3, 16>::direct<1>, "the Small encoder's first stage runs direct");
  static_assert(!pig::nn::Conv2D<float, 16, 16, 3, 4>::direct<1>, "4 channels out (Tiny) stay on im2col");
  static_assert(!pig::nn::Conv2D<float, 32, 32, 16, 32>::direct<1>, "a Winograd layer is not direct");
  static_assert(!pig::nn::Conv2D<double, 64, 64, 3, 16>::direct<1>, "double stays on im2col");
  SUBCASE("3 -> 16, 64x64, batch 1 (Small)") { check_direct_form<64, 64, 3, 16, 1>(); }
  SUBCASE("3 -> 32, 64x64, batch 2 (Paper: two channel groups)") { check_direct_form<64, 64, 3, 32, 2>(); }
  SUBCASE("2 -> 48, 32x32, batch 3 (a second kernel panel, one 16-pixel vector per row)") {
    check_direct_form<32, 32, 2, 48, 3>();
  }
  SUBCASE("3 -> 16, 32x64 (non-square), batch 7: a block of 5 and a tail of 2") {
    static_assert(pig::nn::Conv2D<float, 32, 64, 3, 16>::block<7> == 5, "expects a 5 + 2 block split");
    check_direct_form<32, 64, 3, 16, 7>();
  }
  SUBCASE("1 -> 16, 16x32, batch 2 (one input channel)") { check_direct_form<16, 32, 1, 16, 2>(); }
  SUBCASE("16 -> 16, 32x32, Im2col: the whole 256-deep block") {
    check_direct_form<32, 32, 16, 16, 1, ConvAlgo::Im2col>();
  }
#endif
}

TEST_CASE("conv2d: the direct form's norm statistics give ChannelNorm's floats, bit for bit") {
#if !PIG_SIMD_X86
  static_assert(!pig::nn::Conv2D<float, 64, 64, 3, 16>::direct<1>, "the direct form is x86 (AVX-512) code");
  CHECK_FALSE(pig::nn::detail::Stats16::exact());
#else
  SUBCASE("3 -> 16, 64x64, batch 1 (Small)") { check_direct_stats<64, 64, 3, 1>(); }
  SUBCASE("3 -> 16, 32x64 (non-square), batch 7: a block of 5 and a tail of 2") { check_direct_stats<32, 64, 3, 7>(); }
  SUBCASE("1 -> 16, 16x32, batch 2 (one input channel)") { check_direct_stats<16, 32, 1, 2>(); }
#endif
  // Where the outputs have other than 16 channels the norm computes its own.
  CHECK_FALSE(pig::nn::Conv2D<float, 64, 64, 3, 32>::Direct::stats_available());
}

TEST_CASE("winograd: the chunked input transform gives the whole-tile transform's floats, bit for bit") {
  SUBCASE("32x32x16, 2 images (the Small encoder's stage 1)") { check_chunked_input_transform<float, 32, 32, 16, 32, 2>(); }
  SUBCASE("16x16x32, 1 image (stage 2: two chunks per block)") { check_chunked_input_transform<float, 16, 16, 32, 64, 1>(); }
  SUBCASE("8x12x16 (non-square), 3 images") { check_chunked_input_transform<float, 8, 12, 16, 8, 3>(); }
  SUBCASE("double 4x4x16, 2 images (one tile)") { check_chunked_input_transform<double, 4, 4, 16, 8, 2>(); }
}

TEST_CASE("conv2d: the Winograd form matches the naive SAME convolution") {
  // Which form Auto picks: Winograd for the Small encoder's inner stages at
  // training batches and at batch 1 (where the acting path keeps its kernels
  // packed), im2col for 3 input channels and for fewer than 4 tiles (64 for
  // the transposed layers).
  static_assert(pig::nn::Conv2D<float, 32, 32, 16, 32>::winograd<1024>, "Small stage 1 trains in Winograd form");
  static_assert(pig::nn::Conv2D<float, 8, 8, 64, 128>::winograd<1024>, "Small stage 3 trains in Winograd form");
  static_assert(!pig::nn::Conv2D<float, 64, 64, 3, 16>::winograd<1024>, "3 input channels stay on im2col");
  static_assert(pig::nn::Conv2D<float, 8, 8, 64, 128>::winograd<1>, "4 tiles at batch 1 use Winograd");
  static_assert(!pig::nn::Conv2D<float, 4, 4, 64, 128>::winograd<3>, "3 tiles over the call stay on im2col");
  static_assert(pig::nn::Conv2D<float, 4, 4, 64, 128>::winograd<4>, "and 4 use Winograd");
  static_assert(pig::nn::Conv2D<float, 16, 16, 32, 64>::winograd<1>, "16 tiles at batch 1 use Winograd");
  static_assert(!pig::nn::ConvTranspose2D<float, 8, 8, 64, 32>::winograd<1>,
                "a transposed layer with 16 tiles at batch 1 stays on im2col");
  static_assert(pig::nn::ConvTranspose2D<float, 8, 8, 64, 32>::winograd<4>, "and uses Winograd from 64 tiles");
  static_assert(pig::nn::Conv2D<float, 32, 32, 16, 32>::winograd<1>, "64 tiles at batch 1 use Winograd");
  SUBCASE("3 -> 4 channels, 8x8, batch 1") { check_conv_forward<double, 8, 8, 3, 4, 1, ConvAlgo::Winograd>(); }
  SUBCASE("5 -> 8 channels, 4x12 (non-square, one tile row), batch 3") {
    check_conv_forward<double, 4, 12, 5, 8, 3, ConvAlgo::Winograd>();
  }
  SUBCASE("float 16 -> 8, 32x32, batch 5: blocks of 3 plus a tail") {
    using L = pig::nn::Conv2D<float, 32, 32, 16, 8, ConvAlgo::Winograd>;
    static_assert(L::block<5> == 3, "expects a 3 + 2 block split");
    check_conv_forward<float, 32, 32, 16, 8, 5, ConvAlgo::Winograd>();
  }
  SUBCASE("float 64 -> 128, 8x8, batch 3 (the Small encoder's last stage)") {
    check_conv_forward<float, 8, 8, 64, 128, 3, ConvAlgo::Winograd>();
  }
}

TEST_CASE("conv_transpose2d: forward matches JAX conv_transpose SAME (dilate, pad 2, correlate)") {
  SUBCASE("8 -> 3 channels, 4x4, bias, batch 1") { check_conv_transpose_forward<double, 4, 4, 8, 3, true, 1>(); }
  SUBCASE("5 -> 4 channels, 3x5, no bias, batch 3") { check_conv_transpose_forward<double, 3, 5, 5, 4, false, 3>(); }
  SUBCASE("2 -> 2 channels, 1x1, bias, batch 3") { check_conv_transpose_forward<double, 1, 1, 2, 2, true, 3>(); }
  SUBCASE("float 32 -> 16, 8x8, no bias, batch 11: blocks plus a tail") {
    using L = pig::nn::ConvTranspose2D<float, 8, 8, 32, 16, false, ConvAlgo::Im2col>;
    static_assert(L::block<11> == 8, "expects an 8 + 3 block split");
    check_conv_transpose_forward<float, 8, 8, 32, 16, false, 11, ConvAlgo::Im2col>();
  }
  SUBCASE("float 16 -> 3, 32x32, bias, batch 3 (the decoder's last stage)") {
    check_conv_transpose_forward<float, 32, 32, 16, 3, true, 3>();
  }
}

TEST_CASE("conv_transpose2d: the Winograd form matches JAX conv_transpose SAME") {
  static_assert(pig::nn::ConvTranspose2D<float, 4, 4, 128, 64>::winograd<1024>,
                "Small decoder stage 0 trains in Winograd form");
  static_assert(!pig::nn::ConvTranspose2D<float, 32, 32, 16, 3, true>::winograd<1024>,
                "3 output channels stay on im2col");
  SUBCASE("8 -> 3 channels, 4x4, bias, batch 1") {
    check_conv_transpose_forward<double, 4, 4, 8, 3, true, 1, ConvAlgo::Winograd>();
  }
  SUBCASE("5 -> 4 channels, 2x6 (non-square, one tile row), no bias, batch 3") {
    check_conv_transpose_forward<double, 2, 6, 5, 4, false, 3, ConvAlgo::Winograd>();
  }
  SUBCASE("float 32 -> 16, 8x8, bias, batch 11: blocks plus a tail") {
    using L = pig::nn::ConvTranspose2D<float, 8, 8, 32, 16, true, ConvAlgo::Winograd>;
    static_assert(L::block<11> > 1 && 11 % L::block<11> != 0, "expects full blocks and a tail");
    check_conv_transpose_forward<float, 8, 8, 32, 16, true, 11, ConvAlgo::Winograd>();
  }
}

TEST_CASE("channel_norm: forward matches a naive LayerNorm over channels (+ SiLU)") {
  SUBCASE("LN + SiLU, 6 channels") { check_norm_forward<double, 6, 5, true, 3>(); }
  SUBCASE("LN only, 16 channels") { check_norm_forward<double, 16, 4, false, 1>(); }
  SUBCASE("float LN + SiLU, 128 channels") { check_norm_forward<float, 128, 16, true, 3>(); }
  // 36 columns: two full blocks of forward_cols and a tail of 4.
  SUBCASE("float LN + SiLU, 16 channels, blocks and a tail") { check_norm_forward<float, 16, 9, true, 4>(); }
}

TEST_CASE("conv2d: backward matches central differences (double)") {
  using L = pig::nn::Conv2D<double, 6, 8, 3, 4>;
  check_layer_gradients<L, 2>([](L::Params& p, pig::Rng& r) { pig::test::fill_uniform(p.w.data, p.w.size, r); }, 11,
                              1e-3);
}

TEST_CASE("conv2d: backward over several blocks and a tail (double, 32x32x16)") {
  using L = pig::nn::Conv2D<double, 32, 32, 16, 2, ConvAlgo::Im2col>;
  static_assert(L::block<3> == 1, "double 32x32x16 patches are 512 KiB: one image per block");
  check_layer_gradients<L, 3>([](L::Params& p, pig::Rng& r) { pig::test::fill_uniform(p.w.data, p.w.size, r); }, 12,
                              1e-3);
}

TEST_CASE("conv2d: the Winograd backward matches central differences (double)") {
  SUBCASE("6 -> 4 channels, 8x12, batch 2") {
    using L = pig::nn::Conv2D<double, 8, 12, 6, 4, ConvAlgo::Winograd>;
    check_layer_gradients<L, 2>([](L::Params& p, pig::Rng& r) { pig::test::fill_uniform(p.w.data, p.w.size, r); }, 31,
                                1e-3);
  }
  SUBCASE("16 -> 2 channels, 32x32, batch 3: one image per block (the kernel gradient gathers over blocks)") {
    using L = pig::nn::Conv2D<double, 32, 32, 16, 2, ConvAlgo::Winograd>;
    static_assert(L::block<3> == 1, "double 32x32x16 tiles are over 256 KiB per image: one image per block");
    check_layer_gradients<L, 3>([](L::Params& p, pig::Rng& r) { pig::test::fill_uniform(p.w.data, p.w.size, r); }, 32,
                                1e-3);
  }
}

TEST_CASE("conv_transpose2d: the Winograd backward matches central differences (double)") {
  SUBCASE("with bias, 2x6") {
    using L = pig::nn::ConvTranspose2D<double, 2, 6, 5, 3, true, ConvAlgo::Winograd>;
    check_layer_gradients<L, 2>(
        [](L::Params& p, pig::Rng& r) {
          pig::test::fill_uniform(p.w.data, p.w.size, r);
          pig::test::fill_uniform(p.b.data, p.b.size, r);
        },
        33, 1e-3);
  }
  SUBCASE("without bias, 4x4, batch 3") {
    using L = pig::nn::ConvTranspose2D<double, 4, 4, 4, 6, false, ConvAlgo::Winograd>;
    check_layer_gradients<L, 3>([](L::Params& p, pig::Rng& r) { pig::test::fill_uniform(p.w.data, p.w.size, r); },
                                34, 1e-3);
  }
}

TEST_CASE("conv_transpose2d: backward matches central differences (double)") {
  SUBCASE("with bias") {
    using L = pig::nn::ConvTranspose2D<double, 3, 4, 5, 3, true>;
    check_layer_gradients<L, 2>(
        [](L::Params& p, pig::Rng& r) {
          pig::test::fill_uniform(p.w.data, p.w.size, r);
          pig::test::fill_uniform(p.b.data, p.b.size, r);
        },
        13, 1e-3);
  }
  SUBCASE("without bias") {
    using L = pig::nn::ConvTranspose2D<double, 4, 4, 4, 6, false>;
    check_layer_gradients<L, 3>([](L::Params& p, pig::Rng& r) { pig::test::fill_uniform(p.w.data, p.w.size, r); },
                                14, 1e-3);
  }
}

TEST_CASE("channel_norm: backward matches central differences (double)") {
  auto init = [](auto& p, pig::Rng& r) {
    pig::test::fill_uniform(p.scale.data, p.scale.size, r, 0.5, 1.5);
    pig::test::fill_uniform(p.bias.data, p.bias.size, r);
  };
  SUBCASE("LN + SiLU") { check_layer_gradients<pig::nn::ChannelNorm<double, 8, 5, true>, 3>(init, 15, 1e-5); }
  SUBCASE("LN only") { check_layer_gradients<pig::nn::ChannelNorm<double, 16, 3, false>, 1>(init, 16, 1e-5); }
  // 18 columns: one full block of forward_cols and a tail of 2, whose cache backward reads.
  SUBCASE("LN + SiLU, block and tail") { check_layer_gradients<pig::nn::ChannelNorm<double, 8, 9, true>, 2>(init, 17, 1e-5); }
}

}  // namespace test_conv_layers
