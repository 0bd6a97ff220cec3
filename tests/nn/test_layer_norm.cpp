// SPDX-License-Identifier: MIT
// LayerNorm: forward against naive loops (float and double at batch 1, odd, 16, 64),
// values by hand, finite-difference gradients, channel-norm use on
// (C x positions), and the skip tags.

#include <doctest/doctest.h>

#include <cmath>
#include <memory>

#include "nn_test_util.hpp"
#include "pig/nn/layer_norm.hpp"

namespace test_layer_norm {

namespace {

using pig::test::fill_uniform;

template <class S, int N, int B>
void check_ln_against_loops(double tol) {
  using L = pig::nn::LayerNorm<S, N>;
  pig::Rng rng(N * 100 + B);
  auto p = std::make_unique<pig::Bound<typename L::Params>>();
  auto io = std::make_unique<pig::Bound<pig::test::LayerIO<S, N, N, B>>>();
  auto c = std::make_unique<pig::Bound<typename L::template Cache<B>>>();
  fill_uniform(p->set.scale, rng, 0.5, 2);
  fill_uniform(p->set.bias, rng);
  fill_uniform(io->set.x, rng, -3, 5);
  io->set.y.flat().setConstant(S(1e30));
  L::forward(p->set, io->set.x.map(), io->set.y.map(), c->set);
  double worst = 0;
  for (int j = 0; j < B; ++j) {
    double mean = 0;
    for (int i = 0; i < N; ++i) mean += double(io->set.x(i, j));
    mean /= N;
    double var = 0;
    for (int i = 0; i < N; ++i) var += (double(io->set.x(i, j)) - mean) * (double(io->set.x(i, j)) - mean);
    var /= N;
    for (int i = 0; i < N; ++i) {
      const double ref =
          double(p->set.scale(i)) * (double(io->set.x(i, j)) - mean) / std::sqrt(var + 1e-3) + double(p->set.bias(i));
      worst = std::max(worst, std::abs(ref - double(io->set.y(i, j))));
    }
  }
  INFO("N=", N, " B=", B);
  CHECK(worst < tol);
}

template <class S>
void check_sizes(double tol) {
  check_ln_against_loops<S, 1, 1>(tol);  // var = 0: output is the bias
  check_ln_against_loops<S, 5, 1>(tol);
  check_ln_against_loops<S, 5, 7>(tol);
  check_ln_against_loops<S, 17, 16>(tol);
  check_ln_against_loops<S, 64, 64>(tol);
  check_ln_against_loops<S, 256, 7>(tol);
}

}  // namespace

TEST_CASE("layer norm: forward matches naive loops (float and double at batch 1, odd, 16, 64)") {
  check_sizes<double>(1e-12);
  check_sizes<float>(1e-5);
}

TEST_CASE("layer norm: values by hand, eps 1e-3 inside the square root") {
  // x = [1, 3]: mean 2, var 1, xhat = [-1, 1] / sqrt(1.001).
  using L = pig::nn::LayerNorm<double, 2>;
  pig::Bound<L::Params> p;
  pig::Bound<L::Cache<1>> c;
  pig::Rng rng(0);
  L::init(p.set, rng);
  Eigen::Vector2d x(1, 3), y = Eigen::Vector2d::Zero();
  L::forward(p.set, x, y, c.set);
  CHECK(y(0) == doctest::Approx(-1 / std::sqrt(1.001)).epsilon(1e-14));
  CHECK(y(1) == doctest::Approx(1 / std::sqrt(1.001)).epsilon(1e-14));
  CHECK(c.set.mean(0, 0) == 2.0);
}

TEST_CASE("layer norm: backward matches central differences") {
  auto setup = [](auto& p, pig::Rng& rng) {
    fill_uniform(p.scale, rng, 0.5, 2);
    fill_uniform(p.bias, rng);
  };
  SUBCASE("N 9, batch 5") {
    auto r = pig::test::check_layer<pig::nn::LayerNorm<double, 9>, 5>(11, setup);
    CHECK(r.input.max_rel_error < 1e-6);
    CHECK(r.params.max_rel_error < 1e-6);
    CHECK(r.input.nonzero == r.input.checked);
    CHECK(r.params.nonzero >= 18);
  }
  SUBCASE("N 32, batch 1") {
    auto r = pig::test::check_layer<pig::nn::LayerNorm<double, 32>, 1>(12, setup);
    CHECK(r.input.max_rel_error < 1e-6);
    CHECK(r.params.max_rel_error < 1e-6);
  }
}

TEST_CASE("layer norm: as a channel norm on (C x positions) each position is normalised alone") {
  // 4 channels at 6 positions of 2 images: a (4 x 12) activation.
  using L = pig::nn::LayerNorm<double, 4>;
  pig::Bound<L::Params> p;
  pig::Bound<L::Cache<12>> c;
  pig::Rng rng(13);
  L::init(p.set, rng);
  Eigen::Matrix<double, 4, 12> x, y = Eigen::Matrix<double, 4, 12>::Zero();
  for (int j = 0; j < 12; ++j)
    for (int i = 0; i < 4; ++i) x(i, j) = rng.uniform(-1, 1) * (j + 1) + 10 * j;
  L::forward(p.set, x, y, c.set);
  for (int j = 0; j < 12; ++j) {
    CHECK(std::abs(y.col(j).mean()) < 1e-12);
    const double var = y.col(j).squaredNorm() / 4;
    const double xvar = (x.col(j).array() - x.col(j).mean()).square().mean();
    CHECK(var == doctest::Approx(xvar / (xvar + 1e-3)).epsilon(1e-12));
  }
}

TEST_CASE("layer norm: skip tags compute exactly the requested half") {
  using L = pig::nn::LayerNorm<double, 10>;
  constexpr int B = 3;
  pig::Rng rng(14);
  pig::Bound<L::Params> p;
  pig::Bound<L::Grads> g_full, g_only;
  pig::Bound<L::Cache<B>> c;
  pig::Bound<pig::test::LayerIO<double, 10, 10, B>> io;
  fill_uniform(p.set.scale, rng);
  fill_uniform(io.set.x, rng);
  fill_uniform(io.set.r, rng);
  L::forward(p.set, io.set.x.map(), io.set.y.map(), c.set);
  L::backward(p.set, c.set, io.set.x.map(), io.set.r.map(), io.set.dx.map(), g_full.set);
  Eigen::Matrix<double, 10, B> dx_only = Eigen::Matrix<double, 10, B>::Zero();
  L::backward(p.set, c.set, io.set.x.map(), io.set.r.map(), dx_only, pig::nn::skip);
  L::backward(p.set, c.set, io.set.x.map(), io.set.r.map(), pig::nn::skip, g_only.set);
  CHECK((dx_only - io.set.dx.map()).cwiseAbs().maxCoeff() == 0.0);
  CHECK((g_only.buffer.flat() - g_full.buffer.flat()).cwiseAbs().maxCoeff() == 0.0);
}

}  // namespace test_layer_norm
