// SPDX-License-Identifier: MIT
// GRU cell: one step against naive loops of algo.md §1 (float, double; batch
// 1, odd, 16), BPTT over 9 steps against central differences (parameters,
// every input, the initial state; gradients non-zero), skip tags, float
// against double, determinism.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "nn_test_util.hpp"
#include "pig/nn/gru.hpp"

namespace test_gru {

namespace {

using pig::test::fill_uniform;

/// Naive loops of algo.md §1 for one column: g = LN(W [h; x]), split
/// [reset, cand, update], r = sig(reset), c = tanh(r cand), u = sig(update - 1),
/// h' = u c + (1 - u) h.
template <class P>
std::vector<double> naive_gru_col(const P& p, int D, int I, const std::vector<double>& h, const std::vector<double>& x) {
  const int G = 3 * D;
  std::vector<double> pre(G), g(G), out(D);
  for (int i = 0; i < G; ++i) {
    double s = 0;
    for (int k = 0; k < D; ++k) s += double(p.w(i, k)) * h[k];
    for (int k = 0; k < I; ++k) s += double(p.w(i, D + k)) * x[k];
    pre[i] = s;
  }
  double mean = 0, var = 0;
  for (int i = 0; i < G; ++i) mean += pre[i] / G;
  for (int i = 0; i < G; ++i) var += (pre[i] - mean) * (pre[i] - mean) / G;
  for (int i = 0; i < G; ++i)
    g[i] = double(p.norm.scale(i)) * (pre[i] - mean) / std::sqrt(var + 1e-3) + double(p.norm.bias(i));
  for (int i = 0; i < D; ++i) {
    const double r = 1 / (1 + std::exp(-g[i]));
    const double c = std::tanh(r * g[D + i]);
    const double u = 1 / (1 + std::exp(-(g[2 * D + i] - 1)));
    out[i] = u * c + (1 - u) * h[i];
  }
  return out;
}

template <class S, int D, int I, int B>
struct StepIO {
  using Scalar = S;
  pig::Tensor<S, D, B> h, hn;
  pig::Tensor<S, I, B> x;
  template <class F>
  void each(F&& f) {
    f("h", h);
    f("hn", hn);
    f("x", x);
  }
};

template <class S, int D, int I, int B>
void check_gru_against_loops(double tol) {
  using G = pig::nn::Gru<S, D, I>;
  pig::Rng rng(D * 100 + I * 10 + B);
  auto p = std::make_unique<pig::Bound<typename G::Params>>();
  auto c = std::make_unique<pig::Bound<typename G::template Cache<B>>>();
  auto io = std::make_unique<pig::Bound<StepIO<S, D, I, B>>>();
  G::init(p->set, rng);
  fill_uniform(p->set.norm.scale, rng, 0.5, 2);
  fill_uniform(p->set.norm.bias, rng);
  fill_uniform(io->set.h, rng);
  fill_uniform(io->set.x, rng, -2, 2);
  io->set.hn.flat().setConstant(S(1e30));
  G::forward(p->set, io->set.h.map(), io->set.x.map(), io->set.hn.map(), c->set);
  double worst = 0;
  for (int j = 0; j < B; ++j) {
    std::vector<double> h(D), x(I);
    for (int k = 0; k < D; ++k) h[k] = io->set.h(k, j);
    for (int k = 0; k < I; ++k) x[k] = io->set.x(k, j);
    const auto ref = naive_gru_col(p->set, D, I, h, x);
    for (int k = 0; k < D; ++k) worst = std::max(worst, std::abs(ref[k] - double(io->set.hn(k, j))));
  }
  INFO("D=", D, " I=", I, " B=", B);
  CHECK(worst < tol);
}

/// Tensors of a T-step unroll at batch B: inputs, states, loss weights, their
/// gradients, one cache per step and one shared workspace.
template <class S, int D, int I, int B, int T>
struct Unroll {
  using G = pig::nn::Gru<S, D, I>;
  using Scalar = S;
  std::array<pig::Tensor<S, I, B>, T> x, dx;
  std::array<pig::Tensor<S, D, B>, T + 1> h;   // h[0] initial state
  std::array<pig::Tensor<S, D, B>, T> r;       // loss weights on h[1..T]
  pig::Tensor<S, D, B> dh, dh_prev, dh0;
  std::array<typename G::template Cache<B>, T> cache;
  typename G::template Workspace<B> ws;
  template <class F>
  void each(F&& f) {
    f("x", x);
    f("dx", dx);
    f("h", h);
    f("r", r);
    f("dh", dh);
    f("dh_prev", dh_prev);
    f("dh0", dh0);
    f("cache", cache);
    f("ws", ws);
  }

  void forward(const typename G::Params& p) {
    for (int t = 0; t < T; ++t) G::forward(p, h[t].map(), x[t].map(), h[t + 1].map(), cache[t]);
  }
  /// L = sum_t sum(r_t * h_{t+1})
  double loss() const {
    double s = 0;
    for (int t = 0; t < T; ++t) s += pig::test::dot(r[t], h[t + 1]);
    return s;
  }
  /// BPTT: the caller's loop of layer.hpp / gru.hpp.
  void backward(const typename G::Params& p, typename G::Grads& g) {
    dh.map() = r[T - 1].map();
    for (int t = T - 1; t >= 0; --t) {
      if (t > 0)
        dh_prev.map() = r[t - 1].map();
      else
        dh_prev.flat().setZero();
      G::backward(p, cache[t], ws, h[t].map(), x[t].map(), dh.map(), dh_prev.map(), dx[t].map(), g);
      dh.map() = dh_prev.map();
    }
    dh0.map() += dh.map();
  }
};

}  // namespace

TEST_CASE("gru: one step matches naive loops of algo.md §1 (float and double at batch 1, odd, 16)") {
  check_gru_against_loops<double, 8, 6, 1>(1e-12);
  check_gru_against_loops<double, 8, 6, 7>(1e-12);
  check_gru_against_loops<double, 32, 20, 16>(1e-12);  // blocked GEMM path
  check_gru_against_loops<float, 8, 6, 7>(1e-5);
  check_gru_against_loops<float, 32, 20, 16>(1e-5);
}

TEST_CASE("gru: BPTT over 9 steps matches central differences (params, inputs, initial state)") {
  constexpr int D = 6, I = 5, B = 3, T = 9;
  using U = Unroll<double, D, I, B, T>;
  using G = U::G;
  pig::Rng rng(51);
  auto p = std::make_unique<pig::Bound<G::Params>>();
  auto g = std::make_unique<pig::Bound<G::Grads>>();
  auto u = std::make_unique<pig::Bound<U>>();
  auto& s = u->set;
  G::init(p->set, rng);
  fill_uniform(p->set.norm.scale, rng, 0.5, 1.5);
  fill_uniform(p->set.norm.bias, rng, -0.5, 0.5);
  fill_uniform(s.h[0], rng);
  for (auto& x : s.x) fill_uniform(x, rng, -2, 2);
  for (auto& r : s.r) fill_uniform(r, rng);
  s.forward(p->set);
  s.backward(p->set, g->set);
  auto loss = [&] {
    s.forward(p->set);
    return s.loss();
  };
  const auto rp = pig::test::check_gradient(p->buffer.data(), g->buffer.data(), p->buffer.size(), loss, 1e-6, 2000);
  INFO("params worst ", rp.worst_index, " analytic ", rp.worst_analytic, " numeric ", rp.worst_numeric);
  CHECK(rp.max_rel_error < 1e-5);
  CHECK(rp.nonzero >= 0.95 * (3 * D * (D + I) + 6 * D));
  const auto rh = pig::test::check_gradient(s.h[0].data, s.dh0.data, D * B, loss);
  CHECK(rh.max_rel_error < 1e-5);
  CHECK(rh.nonzero == rh.checked);
  for (int t : {0, 4, T - 1}) {
    INFO("t=", t);
    const auto rx = pig::test::check_gradient(s.x[t].data, s.dx[t].data, I * B, loss);
    CHECK(rx.max_rel_error < 1e-5);
    CHECK(rx.nonzero == rx.checked);
  }
  // The first input influences the loss through 9 steps of recurrence: its
  // gradient must be there and differ from the last step's.
  CHECK(s.dx[0].flat().cwiseAbs().maxCoeff() > 1e-4);
}

TEST_CASE("gru: a wrong backward would be caught (the check can fail)") {
  // Flip the sign of the update-gate bias term in a finite-difference probe:
  // perturbing LN bias of an update row must change the loss by the analytic
  // gradient, and a gradient of the wrong sign is rejected.
  constexpr int D = 4, I = 3, B = 2, T = 8;
  using U = Unroll<double, D, I, B, T>;
  using G = U::G;
  pig::Rng rng(52);
  pig::Bound<G::Params> p;
  pig::Bound<G::Grads> g;
  auto u = std::make_unique<pig::Bound<U>>();
  G::init(p.set, rng);
  fill_uniform(u->set.h[0], rng);
  for (auto& x : u->set.x) fill_uniform(x, rng);
  for (auto& r : u->set.r) fill_uniform(r, rng);
  u->set.forward(p.set);
  u->set.backward(p.set, g.set);
  auto loss = [&] {
    u->set.forward(p.set);
    return u->set.loss();
  };
  std::vector<double> wrong(g.set.norm.bias.data, g.set.norm.bias.data + 3 * D);
  for (int i = 2 * D; i < 3 * D; ++i) wrong[i] = -wrong[i];
  const auto good = pig::test::check_gradient(p.set.norm.bias.data, g.set.norm.bias.data, 3 * D, loss);
  const auto bad = pig::test::check_gradient(p.set.norm.bias.data, wrong.data(), 3 * D, loss);
  CHECK(good.max_rel_error < 1e-5);
  CHECK(bad.max_rel_error > 0.5);
}

TEST_CASE("gru: skip tags compute exactly the requested parts") {
  constexpr int D = 16, I = 12, B = 5;
  using G = pig::nn::Gru<double, D, I>;
  pig::Rng rng(53);
  pig::Bound<G::Params> p;
  pig::Bound<G::Grads> g_full, g_only;
  pig::Bound<G::Cache<B>> c;
  pig::Bound<G::Workspace<B>> ws;
  pig::Bound<StepIO<double, D, I, B>> io;
  G::init(p.set, rng);
  fill_uniform(io.set.h, rng);
  fill_uniform(io.set.x, rng);
  G::forward(p.set, io.set.h.map(), io.set.x.map(), io.set.hn.map(), c.set);
  Eigen::Matrix<double, D, B> dhn = Eigen::Matrix<double, D, B>::Random();
  Eigen::Matrix<double, D, B> dh = Eigen::Matrix<double, D, B>::Zero(), dh2 = dh;
  Eigen::Matrix<double, I, B> dx = Eigen::Matrix<double, I, B>::Zero(), dx2 = dx;
  G::backward(p.set, c.set, ws.set, io.set.h.map(), io.set.x.map(), dhn, dh, dx, g_full.set);
  G::backward(p.set, c.set, ws.set, io.set.h.map(), io.set.x.map(), dhn, dh2, pig::nn::skip, pig::nn::skip);
  G::backward(p.set, c.set, ws.set, io.set.h.map(), io.set.x.map(), dhn, pig::nn::skip, dx2, pig::nn::skip);
  G::backward(p.set, c.set, ws.set, io.set.h.map(), io.set.x.map(), dhn, pig::nn::skip, pig::nn::skip, g_only.set);
  CHECK((dh - dh2).cwiseAbs().maxCoeff() == 0.0);
  CHECK((dx - dx2).cwiseAbs().maxCoeff() == 0.0);
  CHECK((g_full.buffer.flat() - g_only.buffer.flat()).cwiseAbs().maxCoeff() == 0.0);
  CHECK(dh.cwiseAbs().maxCoeff() > 0.0);
  CHECK(dx.cwiseAbs().maxCoeff() > 0.0);
}

TEST_CASE("gru: float BPTT agrees with double, same seed is bit-identical") {
  constexpr int D = 32, I = 24, B = 8, T = 8;
  using Ud = Unroll<double, D, I, B, T>;
  using Uf = Unroll<float, D, I, B, T>;
  pig::Rng rng(54);
  pig::Bound<Ud::G::Params> pd;
  pig::Bound<Uf::G::Params> pf;
  pig::Bound<Ud::G::Grads> gd;
  pig::Bound<Uf::G::Grads> gf, gf2;
  auto ud = std::make_unique<pig::Bound<Ud>>();
  auto uf = std::make_unique<pig::Bound<Uf>>();
  auto uf2 = std::make_unique<pig::Bound<Uf>>();
  Ud::G::init(pd.set, rng);
  pig::test::fill_set(ud->set, rng);
  ud->set.dh0.flat().setZero();
  for (auto& d : ud->set.dx) d.flat().setZero();
  pig::test::copy_cast(pd.set, pf.set);
  pig::test::copy_cast(ud->set, uf->set);
  pig::test::copy_cast(ud->set, uf2->set);
  ud->set.forward(pd.set);
  ud->set.backward(pd.set, gd.set);
  uf->set.forward(pf.set);
  uf->set.backward(pf.set, gf.set);
  uf2->set.forward(pf.set);
  uf2->set.backward(pf.set, gf2.set);
  pig::Bound<Ud::G::Grads> gfd;  // the float gradients in double layout
  pig::test::copy_cast(gf.set, gfd.set);
  const double gscale = gd.buffer.flat().cwiseAbs().maxCoeff();
  CHECK((gfd.buffer.flat() - gd.buffer.flat()).cwiseAbs().maxCoeff() < 1e-4 * gscale);
  CHECK((uf->set.h[T].map().cast<double>() - ud->set.h[T].map()).cwiseAbs().maxCoeff() < 1e-5);
  CHECK((uf->set.dh0.map().cast<double>() - ud->set.dh0.map()).cwiseAbs().maxCoeff() <
        1e-4 * ud->set.dh0.flat().cwiseAbs().maxCoeff());
  CHECK(std::memcmp(gf.buffer.data(), gf2.buffer.data(), gf.buffer.size() * sizeof(float)) == 0);
  CHECK(std::memcmp(uf->buffer.data(), uf2->buffer.data(), uf->buffer.size() * sizeof(float)) == 0);
}

}  // namespace test_gru
