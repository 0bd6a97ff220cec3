// SPDX-License-Identifier: MIT
// Dense: forward against naive loops (float and double, batch 1, odd, 16, 64;
// both GEMM paths), finite-difference gradients with and without bias, the
// skip tags, the init schemes' statistics, determinism.

#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <memory>

#include "nn_test_util.hpp"
#include "pig/nn/dense.hpp"

namespace test_dense {

namespace {

using pig::test::fill_uniform;

template <class S, int In, int Out, int B, bool Bias>
void check_dense_against_loops(double tol) {
  using L = pig::nn::Dense<S, In, Out, Bias>;
  pig::Rng rng(In * 1000 + Out * 10 + B);
  auto p = std::make_unique<pig::Bound<typename L::Params>>();
  auto io = std::make_unique<pig::Bound<pig::test::LayerIO<S, In, Out, B>>>();
  fill_uniform(p->set.w, rng);
  if constexpr (Bias) fill_uniform(p->set.b, rng);
  fill_uniform(io->set.x, rng);
  // Garbage in y: forward must overwrite every entry.
  io->set.y.flat().setConstant(S(1e30));
  L::forward(p->set, io->set.x.map(), io->set.y.map());
  double worst = 0;
  for (int j = 0; j < B; ++j)
    for (int i = 0; i < Out; ++i) {
      double ref = Bias ? double(p->set.b(i)) : 0.0;
      for (int k = 0; k < In; ++k) ref += double(p->set.w(i, k)) * double(io->set.x(k, j));
      worst = std::max(worst, std::abs(ref - double(io->set.y(i, j))));
    }
  INFO("In=", In, " Out=", Out, " B=", B, " bias=", Bias);
  CHECK(worst < tol);
}

template <class S>
void check_sizes(double tol) {
  check_dense_against_loops<S, 13, 5, 1, true>(tol);
  check_dense_against_loops<S, 13, 5, 7, true>(tol);
  check_dense_against_loops<S, 13, 5, 16, false>(tol);
  check_dense_against_loops<S, 3, 1, 64, true>(tol);   // one output row: row-major 1 x B
  check_dense_against_loops<S, 1, 9, 7, true>(tol);    // one input row
  check_dense_against_loops<S, 48, 40, 1, false>(tol);  // GEMV
  check_dense_against_loops<S, 48, 40, 7, true>(tol);   // blocked GEMM path (> 8000 MACs)
  check_dense_against_loops<S, 64, 33, 16, true>(tol);
  check_dense_against_loops<S, 64, 33, 64, false>(tol);
}

}  // namespace

TEST_CASE("dense: forward matches naive loops (float and double at batch 1, odd, 16, 64)") {
  check_sizes<double>(1e-12);
  check_sizes<float>(2e-5);
}

TEST_CASE("dense: backward matches central differences, with and without bias") {
  SUBCASE("bias, batch 5") {
    auto r = pig::test::check_layer<pig::nn::Dense<double, 7, 4, true>, 5>(1);
    CHECK(r.input.max_rel_error < 1e-6);
    CHECK(r.params.max_rel_error < 1e-6);
    CHECK(r.input.nonzero == r.input.checked);
  }
  SUBCASE("no bias, batch 1") {
    auto r = pig::test::check_layer<pig::nn::Dense<double, 6, 9, false>, 1>(2);
    CHECK(r.input.max_rel_error < 1e-6);
    CHECK(r.params.max_rel_error < 1e-6);
    CHECK(r.params.checked >= 54);
  }
  SUBCASE("bias, blocked GEMM sizes, batch 16") {
    auto r = pig::test::check_layer<pig::nn::Dense<double, 40, 24, true>, 16>(3);
    CHECK(r.input.max_rel_error < 1e-6);
    CHECK(r.params.max_rel_error < 1e-6);
    CHECK(r.params.nonzero > 300);
  }
}

TEST_CASE("dense: backward by hand on a 2x2 example") {
  // y = W x + b with W = [1 2; 3 4], x = [1; -1], dy = [1; 2]:
  // dx = W^T dy = [7; 10], dW = dy x^T = [1 -1; 2 -2], db = dy.
  using L = pig::nn::Dense<double, 2, 2, true>;
  pig::Bound<L::Params> p;
  pig::Bound<L::Grads> g;
  p.set.w(0, 0) = 1;
  p.set.w(0, 1) = 2;
  p.set.w(1, 0) = 3;
  p.set.w(1, 1) = 4;
  Eigen::Vector2d x(1, -1), dy(1, 2), dx(0.5, 0.5);
  L::backward(p.set, x, dy, dx, g.set);
  CHECK(dx(0) == 7.5);
  CHECK(dx(1) == 10.5);
  CHECK(g.set.w(0, 0) == 1);
  CHECK(g.set.w(0, 1) == -1);
  CHECK(g.set.w(1, 0) == 2);
  CHECK(g.set.w(1, 1) == -2);
  CHECK(g.set.b(0) == 1);
  CHECK(g.set.b(1) == 2);
}

TEST_CASE("dense: skip tags compute exactly the requested half") {
  using L = pig::nn::Dense<double, 20, 30, true>;
  constexpr int B = 8;
  pig::Rng rng(4);
  pig::Bound<L::Params> p;
  pig::Bound<L::Grads> g_full, g_only;
  pig::Bound<pig::test::LayerIO<double, 20, 30, B>> io;
  L::init(p.set, rng);
  fill_uniform(io.set.x, rng);
  fill_uniform(io.set.r, rng);
  L::backward(p.set, io.set.x.map(), io.set.r.map(), io.set.dx.map(), g_full.set);
  Eigen::Matrix<double, 20, B> dx_only = Eigen::Matrix<double, 20, B>::Zero();
  L::backward(p.set, io.set.x.map(), io.set.r.map(), dx_only, pig::nn::skip);
  L::backward(p.set, io.set.x.map(), io.set.r.map(), pig::nn::skip, g_only.set);
  CHECK((dx_only - io.set.dx.map()).cwiseAbs().maxCoeff() == 0.0);
  CHECK((g_only.buffer.flat() - g_full.buffer.flat()).cwiseAbs().maxCoeff() == 0.0);
  CHECK(g_full.buffer.flat().cwiseAbs().maxCoeff() > 0.0);
}

TEST_CASE("dense: init schemes have the documented variance, outscale 0 gives zeros") {
  constexpr int In = 200, Out = 300;
  using L = pig::nn::Dense<double, In, Out, true>;
  auto p = std::make_unique<pig::Bound<L::Params>>();
  pig::Rng rng(5);
  const double fan_avg = 0.5 * (In + Out);
  auto moments = [&](double& mean, double& var, double& maxabs) {
    const auto w = p->set.w.flat();
    mean = w.mean();
    var = (w.array() - mean).square().mean();
    maxabs = w.cwiseAbs().maxCoeff();
  };
  double mean, var, maxabs;
  L::init(p->set, rng);
  moments(mean, var, maxabs);
  // Truncated normal rescaled to unit variance: Var = 1 / fan_avg, |w| <= 2 std / 0.8796.
  CHECK(std::abs(mean) < 5 * std::sqrt(var / (In * Out)));
  CHECK(var == doctest::Approx(1.0 / fan_avg).epsilon(0.02));
  CHECK(maxabs <= 2.0 * std::sqrt(1.0 / fan_avg) / 0.87962566103423978 + 1e-12);
  CHECK(maxabs > 1.9 * std::sqrt(1.0 / fan_avg) / 0.87962566103423978);
  CHECK(p->set.b.flat().cwiseAbs().maxCoeff() == 0.0);
  L::init_output(p->set, rng, 1.0);
  moments(mean, var, maxabs);
  const double limit = std::sqrt(3.0 / fan_avg);
  CHECK(var == doctest::Approx(limit * limit / 3).epsilon(0.02));
  CHECK(maxabs <= limit);
  CHECK(maxabs > 0.99 * limit);
  L::init_output(p->set, rng, 0.0);
  CHECK(p->set.w.flat().cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("dense: same seed gives bit-identical parameters and outputs") {
  using L = pig::nn::Dense<float, 64, 48, true>;
  constexpr int B = 16;
  auto run = [](std::uint64_t seed, pig::Bound<pig::test::LayerIO<float, 64, 48, B>>& io) {
    pig::Rng rng(seed);
    pig::Bound<L::Params> p;
    pig::Bound<L::Grads> g;
    L::init_output(p.set, rng);
    fill_uniform(io.set.x, rng);
    fill_uniform(io.set.r, rng);
    L::forward(p.set, io.set.x.map(), io.set.y.map());
    L::backward(p.set, io.set.x.map(), io.set.r.map(), io.set.dx.map(), g.set);
  };
  pig::Bound<pig::test::LayerIO<float, 64, 48, B>> a, b, c;
  run(7, a);
  run(7, b);
  run(8, c);
  CHECK(std::memcmp(a.buffer.data(), b.buffer.data(), a.buffer.size() * sizeof(float)) == 0);
  CHECK(std::memcmp(a.buffer.data(), c.buffer.data(), a.buffer.size() * sizeof(float)) != 0);
}

}  // namespace test_dense
