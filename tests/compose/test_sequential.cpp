// SPDX-License-Identifier: MIT
// Sequential and the MLP: forward against naive loops, finite-difference
// gradients through mixed chains and nested MLP blocks, tensor names, skip
// tags, output-layer init, float against double.

#include <doctest/doctest.h>

#include <cmath>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "nn_test_util.hpp"
#include "pig/nn/mlp.hpp"
#include "pig/nn/sequential.hpp"

namespace test_sequential {

namespace {

using pig::test::fill_uniform;

// Naive loops for one Linear_LN_SiLU block: y = silu(LN(W x)), x: (in x B).
std::vector<double> naive_block(const std::vector<double>& x, int in, int out, int B, const double* w,
                                const double* scale, const double* bias) {
  std::vector<double> y(static_cast<std::size_t>(out) * B);
  std::vector<double> h(out);
  for (int j = 0; j < B; ++j) {
    for (int i = 0; i < out; ++i) {
      h[i] = 0;
      for (int k = 0; k < in; ++k) h[i] += w[k * out + i] * x[j * in + k];
    }
    double mean = 0, var = 0;
    for (int i = 0; i < out; ++i) mean += h[i] / out;
    for (int i = 0; i < out; ++i) var += (h[i] - mean) * (h[i] - mean) / out;
    for (int i = 0; i < out; ++i) {
      const double n = scale[i] * (h[i] - mean) / std::sqrt(var + 1e-3) + bias[i];
      y[j * out + i] = n / (1 + std::exp(-n));
    }
  }
  return y;
}

}  // namespace

TEST_CASE("mlp: forward matches naive loops (batch 1, odd, 16, 64)") {
  auto run = [](auto batch_tag) {
    constexpr int B = decltype(batch_tag)::value;
    using M = pig::nn::Mlp<double, 13, 24, 9>;
    pig::Rng rng(31 + B);
    auto p = std::make_unique<pig::Bound<M::Params>>();
    auto c = std::make_unique<pig::Bound<M::Cache<B>>>();
    pig::Bound<pig::test::LayerIO<double, 13, 9, B>> io;
    M::init(p->set, rng);
    auto& b0 = M::at<0>(p->set);
    auto& b1 = M::at<1>(p->set);
    fill_uniform(M::Layer<0>::at<1>(b0).scale, rng, 0.5, 1.5);
    fill_uniform(M::Layer<1>::at<1>(b1).bias, rng);
    fill_uniform(io.set.x, rng, -2, 2);
    M::forward(p->set, io.set.x.map(), io.set.y.map(), c->set);
    std::vector<double> x(io.set.x.data, io.set.x.data + io.set.x.size);
    const auto& d0 = M::Layer<0>::at<0>(b0);
    const auto& n0 = M::Layer<0>::at<1>(b0);
    const auto& d1 = M::Layer<1>::at<0>(b1);
    const auto& n1 = M::Layer<1>::at<1>(b1);
    const auto h = naive_block(x, 13, 24, B, d0.w.data, n0.scale.data, n0.bias.data);
    const auto y = naive_block(h, 24, 9, B, d1.w.data, n1.scale.data, n1.bias.data);
    double worst = 0;
    for (int i = 0; i < 9 * B; ++i) worst = std::max(worst, std::abs(y[i] - io.set.y.data[i]));
    INFO("B=", B);
    CHECK(worst < 1e-12);
  };
  run(std::integral_constant<int, 1>{});
  run(std::integral_constant<int, 7>{});
  run(std::integral_constant<int, 16>{});
  run(std::integral_constant<int, 64>{});
}

TEST_CASE("mlp: names its tensors by layer index, UniformMlp is the repeated-width Mlp") {
  using M = pig::nn::Mlp<float, 5, 8, 3>;
  pig::Bound<M::Params> p;
  std::vector<std::string> names;
  for (const auto& t : p.buffer.tensors()) names.push_back(t.name);
  const std::vector<std::string> want = {"0.0.w", "0.1.scale", "0.1.bias", "1.0.w", "1.1.scale", "1.1.bias"};
  CHECK(names == want);
  CHECK(p.buffer.num_values() == 8 * 5 + 16 + 3 * 8 + 6);
  static_assert(std::is_same_v<pig::nn::UniformMlp<float, 5, 8, 3>, pig::nn::Mlp<float, 5, 8, 8, 8>>);
  static_assert(M::in_size == 5 && M::out_size == 3);
}

TEST_CASE("sequential: backward matches central differences") {
  SUBCASE("MLP of two Linear_LN_SiLU blocks, batch 5") {
    using M = pig::nn::Mlp<double, 7, 10, 6>;
    auto r = pig::test::check_layer<M, 5>(41, [](auto& p, pig::Rng& rng) {
      fill_uniform(M::Layer<1>::at<1>(M::at<1>(p)).bias, rng);
    });
    CHECK(r.input.max_rel_error < 1e-6);
    CHECK(r.params.max_rel_error < 1e-6);
    CHECK(r.input.nonzero == r.input.checked);
    CHECK(r.params.nonzero > 0.95 * (7 * 10 + 10 * 6 + 32));
  }
  SUBCASE("mixed chain Dense -> Tanh -> Dense(no bias) -> Sigmoid, batch 1") {
    using C = pig::nn::Sequential<pig::nn::Dense<double, 5, 8>, pig::nn::Tanh<double, 8>,
                                  pig::nn::Dense<double, 8, 3, false>, pig::nn::Sigmoid<double, 3>>;
    auto r = pig::test::check_layer<C, 1>(42);
    CHECK(r.input.max_rel_error < 1e-6);
    CHECK(r.params.max_rel_error < 1e-6);
    CHECK(r.params.nonzero == 5 * 8 + 8 + 8 * 3);
  }
  SUBCASE("MlpHead (trunk + output Dense with bias), batch 4") {
    using H = pig::nn::MlpHead<double, 6, 4, 8, 8>;
    auto r = pig::test::check_layer<H, 4>(43, [](auto& p, pig::Rng& rng) { H::init(p, rng, 1.0); });
    CHECK(r.input.max_rel_error < 1e-6);
    CHECK(r.params.max_rel_error < 1e-6);
    CHECK(r.input.nonzero == r.input.checked);
  }
}

TEST_CASE("mlp head: outscale 0 predicts exactly zero, outscale 1 does not") {
  using H = pig::nn::MlpHead<float, 6, 4, 8>;
  pig::Rng rng(44);
  pig::Bound<H::Params> p;
  pig::Bound<H::Cache<3>> c;
  pig::Bound<pig::test::LayerIO<float, 6, 4, 3>> io;
  fill_uniform(io.set.x, rng);
  H::init(p.set, rng, 0.0);
  H::forward(p.set, io.set.x.map(), io.set.y.map(), c.set);
  CHECK(io.set.y.flat().cwiseAbs().maxCoeff() == 0.0f);
  H::init(p.set, rng, 1.0);
  H::forward(p.set, io.set.x.map(), io.set.y.map(), c.set);
  CHECK(io.set.y.flat().cwiseAbs().maxCoeff() > 0.0f);
}

TEST_CASE("sequential: skip tags give the same halves as a full backward") {
  using M = pig::nn::Mlp<double, 9, 12, 5>;
  constexpr int B = 6;
  pig::Rng rng(45);
  pig::Bound<M::Params> p;
  pig::Bound<M::Grads> g_full, g_only;
  pig::Bound<M::Cache<B>> c;
  pig::Bound<M::Workspace<B>> ws;
  pig::Bound<pig::test::LayerIO<double, 9, 5, B>> io;
  M::init(p.set, rng);
  fill_uniform(io.set.x, rng);
  fill_uniform(io.set.r, rng);
  auto& s = io.set;
  M::forward(p.set, s.x.map(), s.y.map(), c.set);
  M::backward(p.set, c.set, ws.set, s.x.map(), s.y.map(), s.r.map(), s.dx.map(), g_full.set);
  Eigen::Matrix<double, 9, B> dx_only = Eigen::Matrix<double, 9, B>::Zero();
  M::backward(p.set, c.set, ws.set, s.x.map(), s.y.map(), s.r.map(), dx_only, pig::nn::skip);
  M::backward(p.set, c.set, ws.set, s.x.map(), s.y.map(), s.r.map(), pig::nn::skip, g_only.set);
  CHECK((dx_only - s.dx.map()).cwiseAbs().maxCoeff() == 0.0);
  CHECK((g_only.buffer.flat() - g_full.buffer.flat()).cwiseAbs().maxCoeff() == 0.0);
  CHECK(g_full.buffer.flat().cwiseAbs().maxCoeff() > 0.0);
}

TEST_CASE("mlp: float instantiation agrees with double") {
  using Md = pig::nn::Mlp<double, 20, 32, 16>;
  using Mf = pig::nn::Mlp<float, 20, 32, 16>;
  constexpr int B = 16;
  pig::Rng rng(46);
  pig::Bound<Md::Params> pd;
  pig::Bound<Mf::Params> pf;
  pig::Bound<Md::Grads> gd;
  pig::Bound<Mf::Grads> gf;
  pig::Bound<Md::Cache<B>> cd;
  pig::Bound<Mf::Cache<B>> cf;
  pig::Bound<Md::Workspace<B>> wd;
  pig::Bound<Mf::Workspace<B>> wf;
  pig::Bound<pig::test::LayerIO<double, 20, 16, B>> iod;
  pig::Bound<pig::test::LayerIO<float, 20, 16, B>> iof;
  Md::init(pd.set, rng);
  fill_uniform(iod.set.x, rng);
  fill_uniform(iod.set.r, rng);
  pig::test::copy_cast(pd.set, pf.set);
  pig::test::copy_cast(iod.set, iof.set);
  Md::forward(pd.set, iod.set.x.map(), iod.set.y.map(), cd.set);
  Mf::forward(pf.set, iof.set.x.map(), iof.set.y.map(), cf.set);
  Md::backward(pd.set, cd.set, wd.set, iod.set.x.map(), iod.set.y.map(), iod.set.r.map(), iod.set.dx.map(), gd.set);
  Mf::backward(pf.set, cf.set, wf.set, iof.set.x.map(), iof.set.y.map(), iof.set.r.map(), iof.set.dx.map(), gf.set);
  auto rel = [](const auto& a, const auto& b) {
    return (a.template cast<double>() - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
  };
  CHECK(rel(iof.set.y.map(), iod.set.y.map()) < 1e-5);
  CHECK(rel(iof.set.dx.map(), iod.set.dx.map()) < 1e-4);
  pig::Bound<Md::Grads> gfd;  // the float gradients in double layout
  pig::test::copy_cast(gf.set, gfd.set);
  CHECK(rel(gfd.buffer.flat(), gd.buffer.flat()) < 1e-4);
}

}  // namespace test_sequential
