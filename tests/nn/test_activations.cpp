// SPDX-License-Identifier: MIT
// Activations: values by hand, finite-difference gradients (double), float
// forward against std:: functions, extreme inputs stay finite.

#include <doctest/doctest.h>

#include <cmath>

#include "nn_test_util.hpp"
#include "pig/nn/activations.hpp"

namespace test_activations {

TEST_CASE("activations: values by hand") {
  Eigen::Vector3d x(-2, 0, 1.5), y = Eigen::Vector3d::Zero();
  pig::nn::Silu<double, 3>::forward(x, y);
  CHECK(y(0) == doctest::Approx(-2 / (1 + std::exp(2.0))).epsilon(1e-14));
  CHECK(y(1) == 0.0);
  CHECK(y(2) == doctest::Approx(1.5 / (1 + std::exp(-1.5))).epsilon(1e-14));
  pig::nn::Tanh<double, 3>::forward(x, y);
  CHECK(y(0) == doctest::Approx(std::tanh(-2.0)).epsilon(1e-14));
  CHECK(y(2) == doctest::Approx(std::tanh(1.5)).epsilon(1e-14));
  pig::nn::Sigmoid<double, 3>::forward(x, y);
  CHECK(y(0) == doctest::Approx(1 / (1 + std::exp(2.0))).epsilon(1e-14));
  CHECK(y(1) == 0.5);
}

TEST_CASE("activations: float forward matches std:: reference and stays finite at extremes") {
  Eigen::Matrix<float, 9, 1> x, y = Eigen::Matrix<float, 9, 1>::Zero();
  x << -100.f, -20.f, -3.f, -0.5f, 0.f, 0.25f, 2.f, 30.f, 100.f;
  pig::nn::Silu<float, 9>::forward(x, y);
  for (int i = 0; i < 9; ++i) {
    const double ref = double(x(i)) / (1 + std::exp(-double(x(i))));
    CHECK(std::isfinite(y(i)));
    CHECK(std::abs(y(i) - ref) <= 1e-5 * (1 + std::abs(ref)));
  }
  pig::nn::Tanh<float, 9>::forward(x, y);
  for (int i = 0; i < 9; ++i) CHECK(std::abs(y(i) - std::tanh(double(x(i)))) < 1e-6);
  pig::nn::Sigmoid<float, 9>::forward(x, y);
  for (int i = 0; i < 9; ++i) CHECK(std::abs(y(i) - 1 / (1 + std::exp(-double(x(i))))) < 1e-6);
}

TEST_CASE_TEMPLATE("activations: backward matches central differences", L, pig::nn::Silu<double, 11>,
                   pig::nn::Tanh<double, 11>, pig::nn::Sigmoid<double, 11>) {
  auto r = pig::test::check_layer<L, 6>(21);
  CHECK(r.input.max_rel_error < 1e-6);
  CHECK(r.input.nonzero == r.input.checked);
  CHECK(r.params.checked == 0);
}

}  // namespace test_activations
