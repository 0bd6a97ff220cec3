// SPDX-License-Identifier: MIT
// OneHotCategorical: unimix probabilities, KL / entropy / log-prob and their
// gradients, straight-through sampling, balanced KL with free bits.

#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "alloc_counter.hpp"
#include "dist_test_util.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/dist/onehot_categorical.hpp"

namespace test_onehot_categorical {

namespace {

constexpr int G = 3, K = 4, B = 2;
using Cat = pig::OneHotCategorical<double, G, K>;
using Logits = Eigen::Matrix<double, G * K, B>;
using Row = Eigen::Matrix<double, 1, B>;

// Reference mixed probability written out with plain loops (not the library's helpers).
double ref_prob(const Logits& l, int g, int k, int b) {
  double mx = -1e300, z = 0;
  for (int j = 0; j < K; ++j) mx = std::max(mx, l(g * K + j, b));
  for (int j = 0; j < K; ++j) z += std::exp(l(g * K + j, b) - mx);
  return 0.99 * std::exp(l(g * K + k, b) - mx) / z + 0.01 / K;
}
double ref_kl(const Logits& p, const Logits& q, int b) {
  double s = 0;
  for (int g = 0; g < G; ++g)
    for (int k = 0; k < K; ++k) {
      const double a = ref_prob(p, g, k, b), c = ref_prob(q, g, k, b);
      s += a * std::log(a / c);
    }
  return s;
}

}  // namespace

TEST_CASE("categorical: unimix probabilities and log-probs match a loop reference") {
  Logits l;
  pig::test::fill_uniform(l, 1, -3, 3);
  Logits p = Logits::Zero(), lp = Logits::Zero();
  Cat::probs(l, p);
  Cat::log_probs(l, lp);
  for (int b = 0; b < B; ++b)
    for (int g = 0; g < G; ++g) {
      CHECK(p.block<K, 1>(g * K, b).sum() == doctest::Approx(1.0).epsilon(1e-12));
      for (int k = 0; k < K; ++k) {
        CHECK(p(g * K + k, b) == doctest::Approx(ref_prob(l, g, k, b)).epsilon(1e-12));
        CHECK(lp(g * K + k, b) == doctest::Approx(std::log(ref_prob(l, g, k, b))).epsilon(1e-12));
        CHECK(p(g * K + k, b) >= 0.01 / K);
      }
    }
}

TEST_CASE("categorical: KL and entropy literal values (K = 2, one group)") {
  using C2 = pig::OneHotCategorical<double, 1, 2>;
  Eigen::Matrix<double, 2, 1> p(0.0, 0.0), q(std::log(3.0), 0.0);
  Eigen::Matrix<double, 1, 1> kl = Eigen::Matrix<double, 1, 1>::Zero(), h = kl;
  // By hand: softmax(q) = (0.75, 0.25) -> mixed (0.7475, 0.2525); p mixed = (0.5, 0.5).
  // KL = 0.5 ln(0.5/0.7475) + 0.5 ln(0.5/0.2525) = 0.1405353.
  C2::kl(p, q, kl);
  CHECK(kl(0) == doctest::Approx(0.1405353214).epsilon(1e-9));
  // H(q) = -(0.7475 ln 0.7475 + 0.2525 ln 0.2525) = 0.5650650.
  C2::entropy(q, h);
  CHECK(h(0) == doctest::Approx(0.5650650455).epsilon(1e-9));
  // KL(p || p) = 0 and H(uniform) = ln 2.
  C2::kl(p, p, kl);
  CHECK(std::abs(kl(0)) < 1e-15);
  C2::entropy(p, h);
  CHECK(h(0) == doctest::Approx(std::log(2.0)));
}

TEST_CASE("categorical: KL sums over groups and matches the loop reference") {
  Logits p, q;
  pig::test::fill_uniform(p, 2, -2, 2);
  pig::test::fill_uniform(q, 3, -2, 2);
  Row kl = Row::Zero();
  Cat::kl(p, q, kl);
  for (int b = 0; b < B; ++b) CHECK(kl(b) == doctest::Approx(ref_kl(p, q, b)).epsilon(1e-12));
}

TEST_CASE("categorical: KL gradients w.r.t. both logits match finite differences") {
  Logits p, q;
  pig::test::fill_uniform(p, 4, -2, 2);
  pig::test::fill_uniform(q, 5, -2, 2);
  const Row w(0.7, -1.3);  // upstream per-column weights
  Logits dp = Logits::Zero(), dq = Logits::Zero();
  Cat::kl_backward(p, q, w, dp, dq);
  auto loss = [&] {
    Row k = Row::Zero();
    Cat::kl(p, q, k);
    return k.dot(w);
  };
  pig::test::expect_gradient(p, dp, loss);
  pig::test::expect_gradient(q, dq, loss);
}

TEST_CASE("categorical: entropy and log-prob gradients match finite differences") {
  Logits l;
  pig::test::fill_uniform(l, 6, -2, 2);
  const Row w(1.1, -0.4);
  Logits dl = Logits::Zero();
  Cat::entropy_backward(l, w, dl);
  pig::test::expect_gradient(l, dl, [&] {
    Row h = Row::Zero();
    Cat::entropy(l, h);
    return h.dot(w);
  });

  Logits z = Logits::Zero();
  pig::Rng rng(3);
  Cat::sample(l, rng, z);
  Row lp = Row::Zero();
  Cat::log_prob(l, z, lp);
  for (int b = 0; b < B; ++b) {
    double ref = 0;
    for (int g = 0; g < G; ++g)
      for (int k = 0; k < K; ++k)
        if (z(g * K + k, b) == 1.0) ref += std::log(ref_prob(l, g, k, b));
    CHECK(lp(b) == doctest::Approx(ref).epsilon(1e-12));
  }
  Logits dlp = Logits::Zero();
  Cat::log_prob_backward(l, z, w, dlp);
  pig::test::expect_gradient(l, dlp, [&] {
    Row v = Row::Zero();
    Cat::log_prob(l, z, v);
    return v.dot(w);
  });
}

TEST_CASE("categorical: straight-through backward is the Jacobian of the mixed softmax") {
  Logits l, c;
  pig::test::fill_uniform(l, 7, -2, 2);
  pig::test::fill_uniform(c, 8, -1, 1);  // dL/dz
  Logits dl = Logits::Zero();
  Cat::sample_backward(l, c, dl);
  // Surrogate with the one-hot frozen: z = const + p(l), so L = sum c .* p(l) + const.
  pig::test::expect_gradient(l, dl, [&] {
    Logits p = Logits::Zero();
    Cat::probs(l, p);
    return c.cwiseProduct(p).sum();
  });
  // The same backward accumulates: a second call doubles the gradient.
  Logits twice = dl;
  Cat::sample_backward(l, c, twice);
  CHECK((twice - 2 * dl).cwiseAbs().maxCoeff() < 1e-15);
}

TEST_CASE("categorical: balanced KL with free bits, both sides of the threshold") {
  Logits post, prior;
  pig::test::fill_uniform(post, 9, -3, 3);
  pig::test::fill_uniform(prior, 10, -3, 3);
  Row kl_ref;
  for (int b = 0; b < B; ++b) kl_ref(b) = ref_kl(post, prior, b);
  REQUIRE(kl_ref(0) != kl_ref(1));
  const Row w(0.9, 1.7);

  SUBCASE("below the threshold: loss is the constant, gradients exactly zero") {
    pig::BalancedKlConfig<double> cfg;
    cfg.free = kl_ref.maxCoeff() + 0.5;
    Row loss = Row::Zero(), kl = Row::Zero();
    Cat::balanced_kl(cfg, post, prior, loss, kl);
    for (int b = 0; b < B; ++b) {
      CHECK(kl(b) == doctest::Approx(kl_ref(b)).epsilon(1e-12));
      CHECK(loss(b) == doctest::Approx(0.6 * cfg.free).epsilon(1e-12));
    }
    Logits dpost = Logits::Zero(), dprior = Logits::Zero();
    Cat::balanced_kl_backward(cfg, post, prior, w, dpost, dprior);
    CHECK(dpost.cwiseAbs().maxCoeff() == 0.0);
    CHECK(dprior.cwiseAbs().maxCoeff() == 0.0);
  }

  SUBCASE("above the threshold: dyn trains only the prior, rep only the posterior") {
    pig::BalancedKlConfig<double> cfg;
    cfg.free = 0.5 * kl_ref.minCoeff();
    Row loss = Row::Zero(), kl = Row::Zero();
    Cat::balanced_kl(cfg, post, prior, loss, kl);
    for (int b = 0; b < B; ++b) CHECK(loss(b) == doctest::Approx(0.6 * kl_ref(b)).epsilon(1e-12));
    Logits dpost = Logits::Zero(), dprior = Logits::Zero();
    Cat::balanced_kl_backward(cfg, post, prior, w, dpost, dprior);
    // Surrogates with the stop-gradient side frozen (gradients.md §4):
    // rep = 0.1 max(free, KL[post || const prior]), dyn = 0.5 max(free, KL[const post || prior]).
    auto surrogate = [&](double scale) {
      Row k = Row::Zero();
      Cat::kl(post, prior, k);
      return scale * k.cwiseMax(cfg.free).dot(w);
    };
    pig::test::expect_gradient(post, dpost, [&] { return surrogate(0.1); });
    pig::test::expect_gradient(prior, dprior, [&] { return surrogate(0.5); });
  }

  SUBCASE("threshold between the columns: only the column above gets gradient") {
    pig::BalancedKlConfig<double> cfg;
    cfg.free = 0.5 * (kl_ref(0) + kl_ref(1));
    const int hi = kl_ref(0) > kl_ref(1) ? 0 : 1;
    Logits dpost = Logits::Zero(), dprior = Logits::Zero();
    Cat::balanced_kl_backward(cfg, post, prior, w, dpost, dprior);
    CHECK(dpost.col(1 - hi).cwiseAbs().maxCoeff() == 0.0);
    CHECK(dprior.col(1 - hi).cwiseAbs().maxCoeff() == 0.0);
    CHECK(dpost.col(hi).cwiseAbs().maxCoeff() > 0.0);
    CHECK(dprior.col(hi).cwiseAbs().maxCoeff() > 0.0);
    // The active column equals the plain KL gradient scaled by rep / dyn.
    Logits kp = Logits::Zero(), kq = Logits::Zero();
    Row wh = Row::Zero();
    wh(hi) = w(hi);
    Cat::kl_backward(post, prior, wh, kp, kq);
    CHECK((dpost - 0.1 * kp).cwiseAbs().maxCoeff() < 1e-15);
    CHECK((dprior - 0.5 * kq).cwiseAbs().maxCoeff() < 1e-15);
  }
}

TEST_CASE("categorical: the prepared-cache path matches the raw-logit path") {
  Logits post, prior, c;
  pig::test::fill_uniform(post, 15, -3, 3);
  pig::test::fill_uniform(prior, 16, -3, 3);
  pig::test::fill_uniform(c, 17, -1, 1);
  pig::Bound<Cat::Cache<B>> cp, cq;
  Cat::prepare(post, cp.set);
  Cat::prepare(prior, cq.set);
  Logits lp = Logits::Zero();
  Cat::log_probs(post, lp);
  CHECK((cp.set.logp.map() - lp).cwiseAbs().maxCoeff() < 1e-15);

  const Row w(0.6, -1.4);
  pig::BalancedKlConfig<double> cfg;
  cfg.free = 0.0;
  Row r1 = Row::Zero(), r2 = Row::Zero(), k1 = Row::Zero(), k2 = Row::Zero();
  auto close = [](const auto& a, const auto& b) { return (a - b).cwiseAbs().maxCoeff() < 1e-13; };
  Cat::kl(post, prior, r1);
  Cat::kl(cp.set, cq.set, r2);
  CHECK(close(r1, r2));
  Cat::balanced_kl(cfg, post, prior, r1, k1);
  Cat::balanced_kl(cfg, cp.set, cq.set, r2, k2);
  CHECK(close(r1, r2));
  CHECK(close(k1, k2));
  Cat::entropy(post, r1);
  Cat::entropy(cp.set, r2);
  CHECK(close(r1, r2));

  Logits z1 = Logits::Zero(), z2 = Logits::Zero();
  pig::Rng a(4), b(4);
  Cat::sample(post, a, z1);
  Cat::sample(cp.set, b, z2);
  CHECK(z1 == z2);
  Cat::log_prob(post, z1, r1);
  Cat::log_prob(cp.set, z1, r2);
  CHECK(close(r1, r2));
  Cat::mode(post, z1);
  Cat::mode(cp.set, z2);
  CHECK(z1 == z2);

  Logits d1 = Logits::Zero(), d2 = Logits::Zero(), e1 = Logits::Zero(), e2 = Logits::Zero();
  Cat::sample_backward(post, c, d1);
  Cat::sample_backward(cp.set, c, d2);
  CHECK(close(d1, d2));
  Cat::entropy_backward(post, w, d1);
  Cat::entropy_backward(cp.set, w, d2);
  CHECK(close(d1, d2));
  Cat::log_prob_backward(post, z1, w, d1);
  Cat::log_prob_backward(cp.set, z1, w, d2);
  CHECK(close(d1, d2));
  Cat::kl_backward(post, prior, w, d1, e1);
  Cat::kl_backward(cp.set, cq.set, w, d2, e2);
  CHECK(close(d1, d2));
  CHECK(close(e1, e2));
  Cat::balanced_kl_backward(cfg, post, prior, w, d1, e1);
  Cat::balanced_kl_backward(cfg, cp.set, cq.set, w, d2, e2);
  CHECK(close(d1, d2));
  CHECK(close(e1, e2));
  CHECK(d1.cwiseAbs().maxCoeff() > 0);
}

TEST_CASE("categorical: sample frequencies match the mixed probabilities") {
  using C1 = pig::OneHotCategorical<double, 1, 4>;
  Eigen::Matrix<double, 4, 1> l(std::log(1.0), std::log(2.0), std::log(3.0), std::log(4.0));
  // By hand: softmax = (0.1, 0.2, 0.3, 0.4); mixed p = 0.99 s + 0.0025.
  const double p[4] = {0.1015, 0.2005, 0.2995, 0.3985};
  pig::Rng rng(11);
  const int n = 200000;
  int hist[4] = {0, 0, 0, 0};
  Eigen::Matrix<double, 4, 1> z = Eigen::Matrix<double, 4, 1>::Zero();
  for (int i = 0; i < n; ++i) {
    C1::sample(l, rng, z);
    REQUIRE(z.sum() == 1.0);
    for (int k = 0; k < 4; ++k) hist[k] += z(k) == 1.0;
  }
  for (int k = 0; k < 4; ++k) {
    const double f = hist[k] / double(n);
    CHECK(std::abs(f - p[k]) < 5 * std::sqrt(p[k] * (1 - p[k]) / n));
  }
}

TEST_CASE("categorical: same seed gives bit-identical samples, mode picks the argmax") {
  using C = pig::OneHotCategorical<float, 8, 8>;
  Eigen::Matrix<float, 64, 4> l, za, zb, zc;
  za.setZero();
  zb.setZero();
  zc.setZero();
  pig::test::fill_uniform(l, 12, -2, 2);
  pig::Rng a(99), b(99), c(100);
  C::sample(l, a, za);
  C::sample(l, b, zb);
  C::sample(l, c, zc);
  CHECK(za == zb);
  CHECK(za != zc);
  Eigen::Matrix<float, 64, 4> m = Eigen::Matrix<float, 64, 4>::Zero();
  C::mode(l, m);
  for (int col = 0; col < 4; ++col)
    for (int g = 0; g < 8; ++g) {
      Eigen::Index arg;
      l.block<8, 1>(g * 8, col).maxCoeff(&arg);
      CHECK(m(g * 8 + arg, col) == 1.0f);
      CHECK(m.block<8, 1>(g * 8, col).sum() == 1.0f);
    }
}

TEST_CASE("categorical: forward and backward allocate nothing") {
  using C = pig::OneHotCategorical<float, 16, 16>;
  using L = Eigen::Matrix<float, 256, 8>;
  using R = Eigen::Matrix<float, 1, 8>;
  L post, prior, z = L::Zero(), dpost, dprior;
  R loss = R::Zero(), kl = R::Zero(), h = R::Zero(), ones = R::Ones();
  pig::test::fill_uniform(post, 13, -2, 2);
  pig::test::fill_uniform(prior, 14, -2, 2);
  dpost.setZero();
  dprior.setZero();
  pig::Rng rng(1);
  pig::BalancedKlConfig<float> cfg;
  cfg.free = 0.0f;
  auto run = [&] {
    C::sample(post, rng, z);
    C::sample_backward(post, z, dpost);
    C::balanced_kl(cfg, post, prior, loss, kl);
    C::balanced_kl_backward(cfg, post, prior, ones, dpost, dprior);
    C::entropy(prior, h);
    C::entropy_backward(prior, ones, dprior);
    C::log_prob(post, z, h);
    C::log_prob_backward(post, z, ones, dpost);
    C::mode(prior, z);
  };
  pig::Bound<C::Cache<8>> cp, cq;
  auto run_cached = [&] {
    C::prepare(post, cp.set);
    C::prepare(prior, cq.set);
    C::sample(cp.set, rng, z);
    C::sample_backward(cp.set, z, dpost);
    C::balanced_kl(cfg, cp.set, cq.set, loss, kl);
    C::balanced_kl_backward(cfg, cp.set, cq.set, ones, dpost, dprior);
  };
  run();  // warm-up
  run_cached();
  pig::test::AllocScope scope;
  for (int i = 0; i < 3; ++i) {
    run();
    run_cached();
  }
  CHECK(scope.count() == 0);
  CHECK(dpost.allFinite());
}

}  // namespace test_onehot_categorical
