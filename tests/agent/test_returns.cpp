// SPDX-License-Identifier: MIT
// λ-returns, their backward pass, discount weights, percentile normalisation
// and both Lagrangians, against sequences worked by hand (values in comments).

#include <doctest/doctest.h>

#include <Eigen/Core>
#include <numeric>
#include <vector>

#include "pig/agent/lagrangian.hpp"
#include "pig/agent/lambda_return.hpp"
#include "pig/agent/return_norm.hpp"

namespace test_returns {

using doctest::Approx;

TEST_CASE("lambda return: hand-computed sequence (H=3, lambda 0.5 and 1)") {
  Eigen::Matrix<double, 3, 1> r(1, 2, 3), d(0.9, 0.9, 0.9), R = Eigen::Matrix<double, 3, 1>::Zero();
  Eigen::Matrix<double, 4, 1> v(0.5, 1, 2, 4);
  pig::agent::lambda_return(r, v, d, 0.5, R);
  // R_2 = 3 + 0.9(0.5·4 + 0.5·4) = 6.6
  // R_1 = 2 + 0.9(0.5·2 + 0.5·6.6) = 5.87
  // R_0 = 1 + 0.9(0.5·1 + 0.5·5.87) = 4.0915
  CHECK(R(2) == Approx(6.6));
  CHECK(R(1) == Approx(5.87));
  CHECK(R(0) == Approx(4.0915));
  // λ = 1 is the discounted Monte-Carlo return bootstrapped at V_3:
  // 1 + 0.9·2 + 0.81·3 + 0.729·4 = 8.146
  pig::agent::lambda_return(r, v, d, 1.0, R);
  CHECK(R(0) == Approx(8.146));
  // λ = 0 is one-step TD: r_k + d_k V_{k+1}.
  pig::agent::lambda_return(r, v, d, 0.0, R);
  CHECK(R(0) == Approx(1 + 0.9 * 1));
  CHECK(R(2) == Approx(3 + 0.9 * 4));
}

TEST_CASE("lambda return: backward matches finite differences") {
  constexpr int H = 5, N = 3;
  Eigen::Matrix<double, H, N> r, d, R, dR, dr;
  Eigen::Matrix<double, H + 1, N> v, dv;
  r.setRandom();
  v.setRandom();
  d = (Eigen::Matrix<double, H, N>::Random().array() * 0.05 + 0.95).matrix();
  d(2, 1) = 0;  // a terminal inside the horizon cuts the paths through it
  dR.setRandom();
  const double lam = 0.95;
  auto loss = [&] {
    pig::agent::lambda_return(r, v, d, lam, R);
    return (R.array() * dR.array()).sum();
  };
  dr.setZero();
  dv.setZero();
  pig::agent::lambda_return_backward(dR, d, lam, dr, dv);
  const double h = 1e-6;
  for (int n = 0; n < N; ++n)
    for (int k = 0; k < H; ++k) {
      const double keep = r(k, n);
      r(k, n) = keep + h;
      const double lp = loss();
      r(k, n) = keep - h;
      const double lm = loss();
      r(k, n) = keep;
      CHECK(dr(k, n) == Approx((lp - lm) / (2 * h)).epsilon(1e-7));
    }
  for (int n = 0; n < N; ++n)
    for (int k = 0; k <= H; ++k) {
      const double keep = v(k, n);
      v(k, n) = keep + h;
      const double lp = loss();
      v(k, n) = keep - h;
      const double lm = loss();
      v(k, n) = keep;
      CHECK(dv(k, n) == Approx((lp - lm) / (2 * h)).epsilon(1e-7));
    }
  CHECK(dv(0, 0) == 0.0);  // V_0 never enters R
}

TEST_CASE("discount weights: cumulative products, terminal start") {
  Eigen::Matrix<double, 3, 2> d;
  d << 0.9, 0.5, 0.8, 0.5, 0.0, 0.5;
  Eigen::Matrix<double, 1, 2> c0(1.0, 0.0);
  Eigen::Matrix<double, 4, 2> w = Eigen::Matrix<double, 4, 2>::Zero();
  pig::agent::discount_weights(d, c0, w);
  CHECK(w(0, 0) == 1.0);
  CHECK(w(1, 0) == Approx(0.9));
  CHECK(w(2, 0) == Approx(0.72));
  CHECK(w(3, 0) == 0.0);
  CHECK(w.col(1).sum() == 0.0);
}

TEST_CASE("percentile: numpy linear interpolation") {
  std::vector<double> v(100);
  std::iota(v.begin(), v.end(), 0.0);
  std::vector<double> w = v;
  // numpy.percentile(arange(100), 5) = 4.95; 95 -> 94.05; 50 -> 49.5
  CHECK(pig::agent::percentile_inplace(w.data(), w.size(), 5.0) == Approx(4.95));
  CHECK(pig::agent::percentile_inplace(w.data(), w.size(), 95.0) == Approx(94.05));
  CHECK(pig::agent::percentile_inplace(w.data(), w.size(), 50.0) == Approx(49.5));
  double one[1] = {3.0};
  CHECK(pig::agent::percentile_inplace(one, 1, 95.0) == 3.0);
}

TEST_CASE("return normaliser: EMA of percentiles, scale floor 1") {
  std::vector<double> v(100);
  std::iota(v.begin(), v.end(), 0.0);
  pig::agent::ReturnNormalizer<double, 100> norm;
  double s = norm.update(v.data());
  // lo = 0.01·4.95, hi = 0.01·94.05: hi − lo = 0.891 < 1, so S = 1.
  CHECK(norm.lo() == Approx(0.0495));
  CHECK(norm.hi() == Approx(0.9405));
  CHECK(s == 1.0);
  s = norm.update(v.data());
  // lo_2 = 4.95 (1 − 0.99²) = 0.098505
  CHECK(norm.lo() == Approx(0.098505));
  for (int i = 0; i < 2000; ++i) s = norm.update(v.data());
  CHECK(s == Approx(94.05 - 4.95).epsilon(1e-6));
}

TEST_CASE("augmented Lagrangian: both branches by hand") {
  pig::agent::AugmentedLagrangian::Config c;
  c.cost_limit = 2.0;
  c.lambda0 = 0.5;
  c.mu0 = 0.1;
  c.growth = 1e-5;
  pig::agent::AugmentedLagrangian lag(c);
  // Active: g = 4 − 2 = 2, cond = 0.5 + 0.1·2 = 0.7 > 0
  // Ψ = 0.5·2 + 0.05·4 = 1.2, dΨ/dg = 0.7, λ' = 0.7, μ' = 0.1·1.00001
  auto s = lag.update(4.0);
  CHECK(s.active);
  CHECK(s.g == Approx(2.0));
  CHECK(s.psi == Approx(1.2));
  CHECK(s.dpsi_dg == Approx(0.7));
  CHECK(lag.lambda == Approx(0.7));
  CHECK(lag.mu == Approx(0.100001));
  // Inactive: λ = 0.1, μ = 0.1, g = 2 − 5 = −3: cond = −0.2, Ψ = −0.01/0.2 = −0.05, λ' = 0
  pig::agent::AugmentedLagrangian::Config c2 = c;
  c2.cost_limit = 5.0;
  c2.lambda0 = 0.1;
  pig::agent::AugmentedLagrangian lag2(c2);
  s = lag2.update(2.0);
  CHECK_FALSE(s.active);
  CHECK(s.psi == Approx(-0.05));
  CHECK(s.dpsi_dg == 0.0);
  CHECK(lag2.lambda == 0.0);
  // μ is capped at μ_max.
  pig::agent::AugmentedLagrangian::Config c3 = c;
  c3.mu0 = 0.999999999;
  pig::agent::AugmentedLagrangian lag3(c3);
  lag3.update(0.0);
  CHECK(lag3.mu == 1.0);
  // The estimators: pessimistic sums over the horizon, mean divides by H.
  const double cr[3] = {1.0, 2.0, 3.0};
  CHECK(lag.episode_cost(cr, 3) == Approx(6.0));
  c.estimator = pig::agent::CostEstimator::Mean;
  CHECK(pig::agent::AugmentedLagrangian(c).episode_cost(cr, 3) == Approx(2.0));
}

TEST_CASE("PID Lagrangian: two episodes by hand") {
  pig::agent::PidLagrangian::Config c;
  c.cost_limit = 2.0;
  c.kp = 0.1;
  c.ki = 0.1;
  c.kd = 0.01;
  pig::agent::PidLagrangian pid(c);
  // J = 4: δ = 2, I = 0.001 + 0.2 = 0.201, P = 0.05·2 = 0.1, Dc = 0.05·4 = 0.2,
  // D = 0.2 − 0 = 0.2, penalty = 0.01 + 0.201 + 0.002 = 0.213
  CHECK(pid.update(4.0) == Approx(0.213));
  // J = 0: δ = −2, I = 0.001, P = 0.095 − 0.1 = −0.005, Dc = 0.19, D = 0.19 − 0,
  // penalty = −0.0005 + 0.001 + 0.0019 = 0.0024
  CHECK(pid.update(0.0) == Approx(0.0024));
  // Negative combinations are clipped at 0.
  pig::agent::PidLagrangian::Config z = c;
  z.kp = 10.0;
  z.integral0 = 0.0;
  pig::agent::PidLagrangian pz(z);
  CHECK(pz.update(0.0) == 0.0);
}

TEST_CASE("PID Lagrangian: the actor's penalty prices g at the current penalty, only episodes move it") {
  pig::agent::PidLagrangian::Config c;
  c.cost_limit = 25.0;  // defaults: kp 0, ki 0.1, kd 0, I_0 0.001
  pig::agent::PidLagrangian pid(c);
  CHECK(pid.penalty == 0.0);
  // Before any episode the price is 0: no penalty, whatever the imagined cost.
  const auto s0 = pid.evaluate(40.0);
  CHECK(s0.g == Approx(15.0));
  CHECK(s0.psi == 0.0);
  CHECK(s0.dpsi_dg == 0.0);
  CHECK_FALSE(s0.active);
  // One episode of cost 30: I = 0.001 + 0.1·5 = 0.501 = penalty.
  CHECK(pid.update(30.0) == Approx(0.501));
  const auto s1 = pid.evaluate(40.0);
  CHECK(s1.lambda == Approx(0.501));
  CHECK(s1.psi == Approx(0.501 * 15.0));
  CHECK(s1.dpsi_dg == Approx(0.501));
  CHECK(s1.mu == 0.0);
  CHECK(s1.active);
  // evaluate() leaves the controller alone; below the limit Ψ is negative, its slope still the price.
  CHECK(pid.penalty == Approx(0.501));
  const auto s2 = pid.evaluate(5.0);
  CHECK(s2.psi == Approx(0.501 * -20.0));
  CHECK(s2.dpsi_dg == Approx(0.501));
  // The cap: penalty_max bounds it.
  c.penalty_max = 0.2;
  pig::agent::PidLagrangian capped(c);
  CHECK(capped.update(30.0) == Approx(0.2));
}

}  // namespace test_returns
