// SPDX-License-Identifier: MIT
#pragma once
// Shared helpers of the dist/optim/io tests: random fills and a gradient check
// of an Eigen matrix against a scalar loss, in double.

#include <doctest/doctest.h>

#include <Eigen/Core>
#include <cstdint>

#include "gradcheck.hpp"
#include "pig/core/rng.hpp"

namespace pig::test {

/// Fills m with uniform values in [lo, hi) from a seeded generator.
template <class M>
void fill_uniform(M& m, std::uint64_t seed, double lo = -1.0, double hi = 1.0) {
  pig::Rng r(seed);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<typename M::Scalar>(r.uniform(lo, hi));
}

/// Checks that the analytic gradient g of loss() w.r.t. x matches central
/// differences (step eps, relative tolerance tol), and that the gradient is not
/// identically zero.
template <class M, class G, class Loss>
void expect_gradient(M& x, const G& g, Loss&& loss, double tol = 1e-6, double eps = 1e-6) {
  const GradCheckResult r = check_gradient(x.data(), g.data(), static_cast<std::size_t>(x.size()), loss, eps);
  INFO("worst index " << r.worst_index << ": analytic " << r.worst_analytic << " numeric " << r.worst_numeric);
  CHECK(r.max_rel_error < tol);
  CHECK(r.nonzero > 0);
}

}  // namespace pig::test
