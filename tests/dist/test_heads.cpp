// SPDX-License-Identifier: MIT
// Bernoulli, the Normal actor head and the MSE losses: literal values and
// finite-difference checks of every backward.

#include <doctest/doctest.h>

#include <cmath>

#include "alloc_counter.hpp"
#include "dist_test_util.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/dist/bernoulli.hpp"
#include "pig/dist/mse.hpp"
#include "pig/dist/normal_head.hpp"

namespace test_heads {

TEST_CASE("bernoulli: literal loss, mode, mean and gradient") {
  using Bern = pig::Bernoulli<double>;
  Eigen::Matrix<double, 2, 3> l, t;
  l << 0.0, 3.0, -2.0,  //
      1.5, -0.5, 40.0;
  t << 1.0, 0.0, 1.0,  //
      0.0, 1.0, 1.0;
  Eigen::Matrix<double, 1, 3> loss = Eigen::Matrix<double, 1, 3>::Zero();
  Bern::loss(l, t, loss);
  // By hand: -log sigmoid(0) = ln 2; -log(1 - sigmoid(1.5)) = ln(1 + e^1.5) = 1.7014132.
  CHECK(loss(0) == doctest::Approx(std::log(2.0) + 1.7014132780).epsilon(1e-9));
  // -log(1 - sigmoid(3)) = ln(1 + e^3) = 3.0485874; -log sigmoid(-0.5) = ln(1 + e^0.5) = 0.9740770.
  CHECK(loss(1) == doctest::Approx(3.0485873516 + 0.9740769842).epsilon(1e-9));
  // -log sigmoid(-2) = ln(1 + e^2) = 2.1269280; -log sigmoid(40) = ln(1 + e^-40) ~ 4.248e-18.
  CHECK(loss(2) == doctest::Approx(2.1269280110).epsilon(1e-9));

  Eigen::Matrix<double, 2, 3> m = Eigen::Matrix<double, 2, 3>::Zero(), p = m;
  Bern::mode(l, m);
  CHECK(m(0, 0) == 0.0);  // p = 0.5 exactly is not > 0.5
  CHECK(m(0, 1) == 1.0);
  CHECK(m(1, 1) == 0.0);
  Bern::mean(l, p);
  CHECK(p(0, 0) == 0.5);
  CHECK(p(1, 0) == doctest::Approx(0.8175744762));

  Eigen::Matrix<double, 2, 3> x;
  pig::test::fill_uniform(x, 31, -3, 3);
  const Eigen::Matrix<double, 1, 3> w(0.3, -1.0, 2.0);
  Eigen::Matrix<double, 2, 3> dx = Eigen::Matrix<double, 2, 3>::Zero();
  Bern::loss_backward(x, t, w, dx);
  pig::test::expect_gradient(x, dx, [&] {
    Eigen::Matrix<double, 1, 3> v = Eigen::Matrix<double, 1, 3>::Zero();
    Bern::loss(x, t, v);
    return v.dot(w);
  });
}

namespace {
constexpr int A = 3, NB = 2;
using Head = pig::NormalHead<double, A, NB>;
using In = Eigen::Matrix<double, 2 * A, NB>;
using Act = Eigen::Matrix<double, A, NB>;
using Row = Eigen::Matrix<double, 1, NB>;
}  // namespace

TEST_CASE("normal head: literal mean, std, entropy and log-prob") {
  pig::Bound<Head::Cache> cache;
  In x = In::Zero();
  x.bottomRows<A>().setConstant(-2.0);  // sigmoid(-2 + 2) = 0.5 -> std = 0.9 * 0.5 + 0.1 = 0.55
  Head::params(x, cache.set);
  CHECK(cache.set.mean(0, 0) == 0.0);
  CHECK(cache.set.stddev(1, 1) == doctest::Approx(0.55).epsilon(1e-15));
  Row h = Row::Zero(), lp = Row::Zero();
  Head::entropy(cache.set, h);
  // By hand: 0.5 ln(2 pi e 0.55^2) = 0.8211015 per dim, 3 dims.
  CHECK(h(0) == doctest::Approx(3 * 0.8211015324).epsilon(1e-9));
  Act a = Act::Constant(0.3);
  Head::log_prob(cache.set, a, lp);
  // By hand: -0.5 (0.3/0.55)^2 - ln 0.55 - 0.5 ln 2pi = -0.4698619 per dim.
  CHECK(lp(1) == doctest::Approx(3 * -0.4698618630).epsilon(1e-9));
  // std stays in [0.1, 1.0] for extreme inputs.
  x.bottomRows<A>() << -100, 0, 100, -100, 0, 100;
  Head::params(x, cache.set);
  // Comma initialisation is row-major: row 0 of the std half is (-100, 0), row 1 is (100, -100).
  CHECK(cache.set.stddev(0, 0) == doctest::Approx(0.1));
  CHECK(cache.set.stddev(1, 0) == doctest::Approx(1.0));
  CHECK(cache.set.stddev(1, 1) == doctest::Approx(0.1));
}

TEST_CASE("normal head: sample, log-prob and entropy gradients match finite differences") {
  pig::Bound<Head::Cache> cache;
  In x;
  pig::test::fill_uniform(x, 32, -1.5, 1.5);
  Act c;
  pig::test::fill_uniform(c, 33, -1, 1);
  const Row w(0.8, -1.2);

  // Sample: loss = sum c .* a(x), the same eps on every evaluation (reseeded rng).
  auto sample_loss = [&] {
    pig::Rng rng(5);
    Act a = Act::Zero();
    Head::forward(x, rng, cache.set, a);
    return c.cwiseProduct(a).sum();
  };
  sample_loss();
  In dx = In::Zero();
  Head::sample_backward(cache.set, c, dx);
  pig::test::expect_gradient(x, dx, sample_loss);
  // Both halves get gradient: mean rows through tanh, std rows through eps.
  CHECK(dx.topRows<A>().cwiseAbs().minCoeff() > 0);
  CHECK(dx.bottomRows<A>().cwiseAbs().minCoeff() > 0);

  // Log-prob of a fixed action.
  Act a;
  pig::test::fill_uniform(a, 34, -1, 1);
  auto lp_loss = [&] {
    Head::params(x, cache.set);
    Row v = Row::Zero();
    Head::log_prob(cache.set, a, v);
    return v.dot(w);
  };
  lp_loss();
  In dlp = In::Zero();
  Head::log_prob_backward(cache.set, a, w, dlp);
  pig::test::expect_gradient(x, dlp, lp_loss);

  // Entropy: only the std rows get gradient.
  auto h_loss = [&] {
    Head::params(x, cache.set);
    Row v = Row::Zero();
    Head::entropy(cache.set, v);
    return v.dot(w);
  };
  h_loss();
  In dh = In::Zero();
  Head::entropy_backward(cache.set, w, dh);
  pig::test::expect_gradient(x, dh, h_loss);
  CHECK(dh.topRows<A>().cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("normal head: same seed gives the same actions, a = mean + std * eps, nothing allocates") {
  using H = pig::NormalHead<float, 4, 8>;
  pig::Bound<H::Cache> c1, c2;
  Eigen::Matrix<float, 8, 8> x;
  pig::test::fill_uniform(x, 35);
  Eigen::Matrix<float, 4, 8> a1 = Eigen::Matrix<float, 4, 8>::Zero(), a2 = a1, m = a1;
  pig::Rng r1(7), r2(7);
  H::forward(x, r1, c1.set, a1);
  H::forward(x, r2, c2.set, a2);
  CHECK(a1 == a2);
  // a = mean + std * eps with the cached pieces.
  CHECK((a1.array() - (c1.set.mean.map().array() + c1.set.stddev.map().array() * c1.set.eps.map().array()))
            .abs()
            .maxCoeff() == 0.0f);
  H::mode(x, m);
  CHECK(m == c1.set.mean.map());
  // Zero allocations on the forward/backward path.
  Eigen::Matrix<float, 8, 8> dx = Eigen::Matrix<float, 8, 8>::Zero();
  Eigen::Matrix<float, 1, 8> h = Eigen::Matrix<float, 1, 8>::Zero(), ones = Eigen::Matrix<float, 1, 8>::Ones();
  pig::test::AllocScope scope;
  H::forward(x, r1, c1.set, a1);
  H::sample_backward(c1.set, a1, dx);
  H::log_prob(c1.set, a1, h);
  H::log_prob_backward(c1.set, a1, ones, dx);
  H::entropy(c1.set, h);
  H::entropy_backward(c1.set, ones, dx);
  CHECK(scope.count() == 0);
}

TEST_CASE("mse and symlog-mse: literal values and gradients") {
  Eigen::Matrix<double, 2, 2> pred, target;
  pred << 1.0, 3.0,  //
      2.0, 0.0;
  target << 0.0, std::exp(1.0) - 1.0,  //
      0.0, -(std::exp(2.0) - 1.0);
  Eigen::Matrix<double, 1, 2> loss = Eigen::Matrix<double, 1, 2>::Zero();
  pig::Mse::loss(pred, target, loss);
  CHECK(loss(0) == doctest::Approx(5.0));  // 1 + 4
  // symlog targets: col 1 is (1, -2): (3 - 1)^2 + (0 + 2)^2 = 8.
  pig::SymlogMse::loss(pred, target, loss);
  CHECK(loss(0) == doctest::Approx(5.0));
  CHECK(loss(1) == doctest::Approx(8.0));
  Eigen::Matrix<double, 2, 2> y = Eigen::Matrix<double, 2, 2>::Zero();
  pig::SymlogMse::mean(pred, y);
  CHECK(y(0, 1) == doctest::Approx(std::exp(3.0) - 1.0));

  Eigen::Matrix<double, 4, 3> p, t;
  pig::test::fill_uniform(p, 36, -3, 3);
  pig::test::fill_uniform(t, 37, -30, 30);
  const Eigen::Matrix<double, 1, 3> w(1.0, -0.5, 2.0);
  Eigen::Matrix<double, 4, 3> dp = Eigen::Matrix<double, 4, 3>::Zero(), ds = dp;
  pig::Mse::backward(p, t, w, dp);
  pig::test::expect_gradient(p, dp, [&] {
    Eigen::Matrix<double, 1, 3> v = Eigen::Matrix<double, 1, 3>::Zero();
    pig::Mse::loss(p, t, v);
    return v.dot(w);
  });
  pig::SymlogMse::backward(p, t, w, ds);
  pig::test::expect_gradient(p, ds, [&] {
    Eigen::Matrix<double, 1, 3> v = Eigen::Matrix<double, 1, 3>::Zero();
    pig::SymlogMse::loss(p, t, v);
    return v.dot(w);
  });
}

TEST_CASE("bernoulli and mse: float forward and backward allocate nothing") {
  using M = Eigen::Matrix<float, 32, 16>;
  using R = Eigen::Matrix<float, 1, 16>;
  M x, t, dx = M::Zero(), m = M::Zero();
  R loss = R::Zero(), ones = R::Ones();
  pig::test::fill_uniform(x, 38, -3, 3);
  pig::test::fill_uniform(t, 39, 0, 1);
  auto run = [&] {
    pig::Bernoulli<float>::loss(x, t, loss);
    pig::Bernoulli<float>::loss_backward(x, t, ones, dx);
    pig::Bernoulli<float>::mode(x, m);
    pig::Bernoulli<float>::mean(x, m);
    pig::Mse::loss(x, t, loss);
    pig::Mse::backward(x, t, ones, dx);
    pig::SymlogMse::loss(x, t, loss);
    pig::SymlogMse::backward(x, t, ones, dx);
    pig::SymlogMse::mean(x, m);
  };
  run();
  pig::test::AllocScope scope;
  run();
  CHECK(scope.count() == 0);
  CHECK(dx.allFinite());
}

}  // namespace test_heads
