// SPDX-License-Identifier: MIT
// TwoHot: the algo.md §11 encoding vectors, zero-init mean, loss and mean gradients.

#include <doctest/doctest.h>

#include <cmath>

#include "alloc_counter.hpp"
#include "dist_test_util.hpp"
#include "pig/dist/two_hot.hpp"

namespace test_two_hot {

namespace {
using TH = pig::TwoHot<double>;
using Logits = Eigen::Matrix<double, 255, 3>;
using Row = Eigen::Matrix<double, 1, 3>;
}  // namespace

TEST_CASE("two-hot: bins are linspace(-20, 20, 255), exactly antisymmetric") {
  const auto& b = TH::bins();
  CHECK(b(0) == -20.0);
  CHECK(b(254) == 20.0);
  CHECK(b(127) == 0.0);
  CHECK(b(1) - b(0) == doctest::Approx(0.15748).epsilon(1e-4));  // 40 / 254
  for (int i = 0; i < 255; ++i) CHECK(b(i) == -b(254 - i));
}

TEST_CASE("two-hot: encoding vectors of algo.md §11") {
  // x = 0 -> bin 127, weight 1.
  auto e = TH::encode_one(0.0);
  CHECK(e.below == 127);
  CHECK(e.w_below == doctest::Approx(1.0).epsilon(1e-3));
  CHECK(e.w_above == doctest::Approx(0.0));
  // x = 1 (symlog 0.69315) -> bins 131 / 132 with weights 0.5985 / 0.4015.
  e = TH::encode_one(1.0);
  CHECK(e.below == 131);
  CHECK(e.above == 132);
  CHECK(e.w_below == doctest::Approx(0.5985).epsilon(1e-3));
  CHECK(e.w_above == doctest::Approx(0.4015).epsilon(1e-3));
  // x = -3 (symlog -1.38629) -> bins 118 / 119 with weights 0.803 / 0.197.
  e = TH::encode_one(-3.0);
  CHECK(e.below == 118);
  CHECK(e.above == 119);
  CHECK(e.w_below == doctest::Approx(0.803).epsilon(1e-3));
  CHECK(e.w_above == doctest::Approx(0.197).epsilon(1e-3));
  // Beyond the range all weight goes to the edge bin.
  e = TH::encode_one(1e12);
  CHECK(e.below == 254);
  CHECK(e.above == 254);
  CHECK(e.w_below == 1.0);
  e = TH::encode_one(-1e12);
  CHECK(e.below == 0);
  CHECK(e.w_below == 1.0);

  // The dense encoding places the same weights.
  Row x(0.0, 1.0, -3.0);
  Logits t = Logits::Zero();
  TH::encode(x, t);
  CHECK(t(127, 0) == doctest::Approx(1.0).epsilon(1e-3));
  CHECK(t(131, 1) == doctest::Approx(0.5985).epsilon(1e-3));
  CHECK(t(132, 1) == doctest::Approx(0.4015).epsilon(1e-3));
  CHECK(t(118, 2) == doctest::Approx(0.803).epsilon(1e-3));
  CHECK(t(119, 2) == doctest::Approx(0.197).epsilon(1e-3));
  for (int c = 0; c < 3; ++c) CHECK(t.col(c).sum() == doctest::Approx(1.0));
}

TEST_CASE("two-hot: a NaN target gives a NaN loss, not an edge bin") {
  const Logits z = Logits::Zero();
  Row loss = Row::Zero();
  TH::loss(z, Row(0.0, std::nan(""), 1.0), loss);
  CHECK(std::isfinite(loss(0)));
  CHECK(std::isnan(loss(1)));
  CHECK(std::isfinite(loss(2)));
}

TEST_CASE("two-hot: zero logits predict exactly 0, and the loss is ln 255") {
  Eigen::Matrix<float, 255, 4> zf = Eigen::Matrix<float, 255, 4>::Zero();
  Eigen::Matrix<float, 1, 4> mf = Eigen::Matrix<float, 1, 4>::Ones();
  pig::TwoHot<float>::mean(zf, mf);
  for (int c = 0; c < 4; ++c) CHECK(mf(c) == 0.0f);
  const Logits z = Logits::Zero();
  Row m = Row::Ones(), loss = Row::Zero();
  TH::mean(z, m);
  for (int c = 0; c < 3; ++c) CHECK(m(c) == 0.0);
  // Uniform softmax: -sum t log(1/255) = ln 255 = 5.5412635 for any in-range target.
  TH::loss(z, Row(0.0, 1.0, -3.0), loss);
  for (int c = 0; c < 3; ++c) CHECK(loss(c) == doctest::Approx(5.5412635452).epsilon(1e-10));
}

TEST_CASE("two-hot: a peaked distribution predicts symexp of its bin") {
  Logits l = Logits::Zero();
  l(131, 0) = 100.0;  // b_131 = -20 + 131 * 40/254 = 0.6299213; symexp = e^0.6299213 - 1 = 0.8774627
  l(0, 1) = 100.0;    // b_0 = -20; symexp = -(e^20 - 1) = -4.85165194e8
  l(127, 2) = 100.0;  // b_127 = 0
  Row m = Row::Zero();
  TH::mean(l, m);
  CHECK(m(0) == doctest::Approx(0.8774627417).epsilon(1e-9));
  CHECK(m(1) == doctest::Approx(-4.85165194e8).epsilon(1e-8));
  CHECK(std::abs(m(2)) < 1e-30);
}

TEST_CASE("two-hot: loss gradient softmax - target matches finite differences") {
  Logits l;
  pig::test::fill_uniform(l, 21, -2, 2);
  const Row x(0.37, -12.0, 4000.0);
  const Row w(1.0, 0.5, -2.0);
  Logits dl = Logits::Zero();
  TH::loss_backward(l, x, w, dl);
  pig::test::expect_gradient(l, dl, [&] {
    Row v = Row::Zero();
    TH::loss(l, x, v);
    return v.dot(w);
  }, 1e-6, 1e-4);  // larger step: the loss (~5 per column) would swamp 1e-6 steps in rounding
}

TEST_CASE("two-hot: mean gradient matches finite differences") {
  Logits l;
  pig::test::fill_uniform(l, 22, -3, 3);
  l(200, 1) += 4.0;  // push one column's mean well away from 0, where symexp' = e^|m| matters
  const Row w(1.0, -0.7, 0.3);
  Logits dl = Logits::Zero();
  TH::mean_backward(l, w, dl);
  pig::test::expect_gradient(l, dl, [&] {
    Row v = Row::Zero();
    TH::mean(l, v);
    return v.dot(w);
  }, 1e-6, 1e-4);
}

TEST_CASE("two-hot: small bin counts and float instantiate, nothing allocates") {
  using T63 = pig::TwoHot<float, 63>;
  CHECK(T63::bins()(31) == 0.0f);
  using T = pig::TwoHot<float>;
  Eigen::Matrix<float, 255, 16> l, dl = Eigen::Matrix<float, 255, 16>::Zero();
  Eigen::Matrix<float, 1, 16> x, loss = Eigen::Matrix<float, 1, 16>::Zero(), m = loss, ones;
  ones.setOnes();
  pig::test::fill_uniform(l, 23, -1, 1);
  pig::test::fill_uniform(x, 24, -50, 50);
  auto run = [&] {
    T::loss(l, x, loss);
    T::loss_backward(l, x, ones, dl);
    T::mean(l, m);
    T::mean_backward(l, ones, dl);
  };
  run();
  pig::test::AllocScope scope;
  run();
  CHECK(scope.count() == 0);
  CHECK(dl.allFinite());
}

}  // namespace test_two_hot
