// SPDX-License-Identifier: MIT
// Adam (hand-worked two steps), global-norm clipping, non-finite rejection, EMA.

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <string>

#include "alloc_counter.hpp"
#include "dist_test_util.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/optim/adam.hpp"
#include "pig/optim/clip.hpp"
#include "pig/optim/ema.hpp"

namespace test_optim {

namespace {

template <class S>
struct Two {
  using Scalar = S;
  pig::Tensor<S, 1> a;  // (1)
  pig::Tensor<S, 1> b;  // (1), in its own aligned slice: padding lies between a and b
  template <class F>
  void each(F&& f) {
    f("a", a);
    f("b", b);
  }
};

struct Big {
  using Scalar = float;
  pig::Tensor<float, 64, 33> w;
  pig::Tensor<float, 64> bias;
  template <class F>
  void each(F&& f) {
    f("w", w);
    f("bias", bias);
  }
};

}  // namespace

TEST_CASE("adam: two steps against a hand-worked update") {
  // lr 0.1, b1 0.9, b2 0.999, eps 1e-8, no clipping; p0 = (1, -2).
  // Step 1, g = (0.5, -1):  m = (0.05, -0.1), v = (0.00025, 0.001);
  //   m_hat = m / 0.1 = (0.5, -1), v_hat = v / 0.001 = (0.25, 1);
  //   update = m_hat / (sqrt(v_hat) + 1e-8) = (0.5 / 0.50000001, -1 / 1.00000001);
  //   p1 = (1 - 0.0999999980, -2 + 0.0999999990) = (0.900000002, -1.900000001).
  // Step 2, g = (1, 0):  m = 0.9 m + 0.1 g = (0.145, -0.09), v = 0.999 v + 0.001 g^2 = (0.00124975, 0.000999);
  //   bias corrections 1 - 0.9^2 = 0.19, 1 - 0.999^2 = 0.001999;
  //   m_hat = (0.7631579, -0.4736842), v_hat = (0.6251876, 0.4997499), sqrt = (0.7906880, 0.7069299);
  //   update = (0.9651820, -0.6700589);  p2 = (0.8034818, -1.8329941).
  pig::AdamConfig cfg;
  cfg.lr = 0.1;
  cfg.eps = 1e-8;
  cfg.clip = 0;
  pig::AdamGroup<Two<double>> opt("test", cfg);
  pig::Bound<Two<double>> p, g;
  p.set.a(0) = 1.0;
  p.set.b(0) = -2.0;
  g.set.a(0) = 0.5;
  g.set.b(0) = -1.0;
  pig::AdamStats st = opt.step(p, g);
  CHECK(st.step == 1);
  CHECK(st.grad_norm == doctest::Approx(std::sqrt(1.25)));
  CHECK(st.clip_scale == 1.0);
  CHECK(p.set.a(0) == doctest::Approx(0.900000002).epsilon(1e-12));
  CHECK(p.set.b(0) == doctest::Approx(-1.900000001).epsilon(1e-12));
  g.set.a(0) = 1.0;
  g.set.b(0) = 0.0;
  st = opt.step(p, g);
  CHECK(st.step == 2);
  CHECK(opt.m().set.a(0) == doctest::Approx(0.145).epsilon(1e-12));
  CHECK(opt.v().set.b(0) == doctest::Approx(0.000999).epsilon(1e-12));
  CHECK(p.set.a(0) == doctest::Approx(0.8034818).epsilon(1e-7));
  CHECK(p.set.b(0) == doctest::Approx(-1.8329941).epsilon(1e-7));
  // The gradients are read, not modified.
  CHECK(g.set.a(0) == 1.0);
  // The padding between the two tensors' aligned slices stays zero.
  for (std::size_t i = 1; i < p.buffer.tensors()[1].offset; ++i) CHECK(p.buffer.data()[i] == 0.0);

  // float gives the same numbers to float precision.
  pig::AdamGroup<Two<float>> optf("test_f", cfg);
  pig::Bound<Two<float>> pf, gf;
  pf.set.a(0) = 1.0f;
  pf.set.b(0) = -2.0f;
  gf.set.a(0) = 0.5f;
  gf.set.b(0) = -1.0f;
  optf.step(pf, gf);
  gf.set.a(0) = 1.0f;
  gf.set.b(0) = 0.0f;
  optf.step(pf, gf);
  CHECK(pf.set.a(0) == doctest::Approx(0.8034818).epsilon(1e-6));
  CHECK(pf.set.b(0) == doctest::Approx(-1.8329941).epsilon(1e-6));
}

TEST_CASE("clip: global norm over all tensors, by hand") {
  pig::Bound<Two<double>> g;
  g.set.a(0) = 3.0;
  g.set.b(0) = -4.0;
  CHECK(pig::global_norm(g.buffer) == 5.0);
  // Below the threshold nothing changes.
  CHECK(pig::clip_by_global_norm(g.buffer, 10.0) == 5.0);
  CHECK(g.set.a(0) == 3.0);
  // Above it, scale by 1/5: (0.6, -0.8), norm 1; the pre-clip norm is returned.
  CHECK(pig::clip_by_global_norm(g.buffer, 1.0) == 5.0);
  CHECK(g.set.a(0) == doctest::Approx(0.6));
  CHECK(g.set.b(0) == doctest::Approx(-0.8));
  CHECK(pig::global_norm(g.buffer) == doctest::Approx(1.0));
  CHECK(pig::clip_scale(5.0, 0.0) == 1.0);  // 0 disables clipping
}

TEST_CASE("clip: huge but finite float gradients do not overflow the norm") {
  pig::Bound<Two<float>> g;
  g.set.a(0) = 3e30f;
  g.set.b(0) = 4e30f;  // squares overflow float, not double
  CHECK(pig::global_norm(g.buffer) == doctest::Approx(5e30));
  CHECK(pig::clip_by_global_norm(g.buffer, 1.0) == doctest::Approx(5e30));
  CHECK(g.set.a(0) == doctest::Approx(0.6f));
}

TEST_CASE("adam: clipping applies before the moments") {
  pig::AdamConfig cfg;
  cfg.lr = 0.1;
  cfg.clip = 1.0;
  pig::AdamGroup<Two<double>> opt("clipped", cfg);
  pig::Bound<Two<double>> p, g;
  g.set.a(0) = 3.0;
  g.set.b(0) = 4.0;
  const pig::AdamStats st = opt.step(p, g);
  CHECK(st.grad_norm == 5.0);
  CHECK(st.clip_scale == doctest::Approx(0.2));
  // m = 0.1 * clipped g = 0.1 * (0.6, 0.8); v = 0.001 * (0.36, 0.64).
  CHECK(opt.m().set.a(0) == doctest::Approx(0.06));
  CHECK(opt.m().set.b(0) == doctest::Approx(0.08));
  CHECK(opt.v().set.b(0) == doctest::Approx(0.00064));
}

TEST_CASE("adam and clip reject non-finite gradients and leave everything unchanged") {
  pig::AdamGroup<Two<double>> opt("world_model");
  pig::Bound<Two<double>> p, g;
  p.set.a(0) = 1.0;
  p.set.b(0) = 2.0;
  g.set.a(0) = 0.1;
  g.set.b(0) = 0.2;
  opt.step(p, g);
  const double a1 = p.set.a(0), b1 = p.set.b(0), m1 = opt.m().set.b(0), v1 = opt.v().set.b(0);
  g.set.b(0) = std::numeric_limits<double>::quiet_NaN();
  std::string msg;
  try {
    opt.step(p, g);
  } catch (const pig::Error& e) {
    msg = e.what();
  }
  INFO(msg);
  CHECK(msg.find("world_model") != std::string::npos);
  CHECK(msg.find("non-finite") != std::string::npos);
  CHECK(msg.find("'b'") != std::string::npos);
  CHECK(p.set.a(0) == a1);
  CHECK(p.set.b(0) == b1);
  CHECK(opt.m().set.b(0) == m1);
  CHECK(opt.v().set.b(0) == v1);
  CHECK(opt.steps() == 1);

  g.set.b(0) = std::numeric_limits<double>::infinity();
  CHECK_THROWS_AS(pig::clip_by_global_norm(g.buffer, 1.0), pig::Error);
  CHECK(g.set.a(0) == 0.1);
}

TEST_CASE("ema: first update copies, then slow = 0.02 fast + 0.98 slow") {
  pig::Ema<Two<double>> ema;
  pig::Bound<Two<double>> fast;
  fast.set.a(0) = 1.0;
  fast.set.b(0) = 2.0;
  ema.update(fast);
  CHECK(ema.slow().set.a(0) == 1.0);
  CHECK(ema.slow().set.b(0) == 2.0);
  fast.set.a(0) = 3.0;
  fast.set.b(0) = -2.0;
  ema.update(fast);
  // By hand: 0.02 * 3 + 0.98 * 1 = 1.04;  0.02 * -2 + 0.98 * 2 = 1.92.
  CHECK(ema.slow().set.a(0) == doctest::Approx(1.04).epsilon(1e-14));
  CHECK(ema.slow().set.b(0) == doctest::Approx(1.92).epsilon(1e-14));
  CHECK(ema.updates() == 2);
  CHECK_THROWS_AS(pig::Ema<Two<double>>(0.0), pig::Error);
}

TEST_CASE("adam, clip and ema steps allocate nothing") {
  pig::AdamGroup<Big> opt("big");
  pig::Ema<Big> ema;
  pig::Bound<Big> p, g;
  Eigen::Map<Eigen::VectorXf> gv(g.buffer.data(), static_cast<Eigen::Index>(g.buffer.size()));
  pig::test::fill_uniform(gv, 41, -1, 1);
  opt.step(p, g);
  ema.update(p);
  ema.update(p);
  pig::test::AllocScope scope;
  for (int i = 0; i < 5; ++i) {
    opt.step(p, g);
    pig::clip_by_global_norm(g.buffer, 1000.0);
    ema.update(p);
  }
  CHECK(scope.count() == 0);
  CHECK(p.buffer.flat().allFinite());
}

}  // namespace test_optim
