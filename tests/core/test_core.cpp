// SPDX-License-Identifier: MIT
// Core: tensor sets and their single buffer, the RNG, symlog, the allocation
// counter and the gradient checker themselves.

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <vector>

#include "alloc_counter.hpp"
#include "gradcheck.hpp"
#include "pig/pig.hpp"

namespace test_core {

namespace {

struct Inner {
  using Scalar = float;
  pig::Tensor<float, 3, 5> w;
  pig::Tensor<float, 7> b;
  template <class F>
  void each(F&& f) {
    f("w", w);
    f("b", b);
  }
};
struct Outer {
  using Scalar = float;
  Inner a;
  std::array<Inner, 2> blocks;
  pig::Tensor<float, 1, 1> s;
  template <class F>
  void each(F&& f) {
    f("a", a);
    f("blocks", blocks);
    f("s", s);
  }
};

}  // namespace

TEST_CASE("tensor set: one aligned buffer, names in order, disjoint slices") {
  pig::Bound<Outer> p;
  const auto& t = p.buffer.tensors();
  REQUIRE(t.size() == 7);
  CHECK(t[0].name == "a.w");
  CHECK(t[1].name == "a.b");
  CHECK(t[2].name == "blocks.0.w");
  CHECK(t[5].name == "blocks.1.b");
  CHECK(t[6].name == "s");
  CHECK(t[0].rows == 3);
  CHECK(t[0].cols == 5);
  CHECK(p.buffer.num_values() == 3 * (15 + 7) + 1);
  // Every tensor starts on a 64-byte boundary, and slices do not overlap.
  pig::for_each_tensor(p.set, [](const std::string& name, auto& x) {
    INFO(name);
    CHECK(reinterpret_cast<std::uintptr_t>(x.data) % pig::kTensorAlignBytes == 0);
  });
  for (std::size_t i = 1; i < t.size(); ++i)
    CHECK(t[i].offset >= t[i - 1].offset + static_cast<std::size_t>(t[i - 1].rows * t[i - 1].cols));
  // Buffer starts zeroed; a write through one view lands in the flat buffer.
  CHECK(p.buffer.flat().cwiseAbs().sum() == 0.0f);
  p.set.blocks[1].w.map()(2, 4) = 5.0f;
  CHECK(p.buffer.data()[t[4].offset + 4 * 3 + 2] == 5.0f);
}

TEST_CASE("tensor set: moving a Bound keeps the views valid") {
  pig::Bound<Outer> p;
  p.set.s(0) = 3.0f;
  pig::Bound<Outer> q(std::move(p));
  CHECK(q.set.s(0) == 3.0f);
  CHECK(q.set.s.data == q.buffer.data() + q.buffer.tensors()[6].offset);
}

TEST_CASE("tensor: checked mode refuses an index outside the shape (an overrun ASan cannot see)") {
  pig::Bound<Outer> p;
  auto& w = p.set.blocks[0].w;  // 3 x 5, the next tensor's slice right after it in the buffer
  w(2, 4) = 1.0f;
  CHECK(w.col(4)(2) == 1.0f);
#if PIG_CHECKED_TENSORS
  CHECK_THROWS_AS(w(3, 0), pig::Error);  // row 3 of column 0 is still inside w's slice
  CHECK_THROWS_AS(w(0, 5), pig::Error);  // column 5 is the next tensor's memory
  CHECK_THROWS_AS(w(-1, 0), pig::Error);
  CHECK_THROWS_AS(w.col(5), pig::Error);
  CHECK_THROWS_WITH_AS(w(0, 5), "Tensor<3, 5>: index (0, 5) out of range", pig::Error);
#else
  MESSAGE("PIG_CHECKED_TENSORS is off in this build (NDEBUG): the index checks are not compiled");
#endif
}

TEST_CASE("rng: same seed same stream, different seeds differ, state round trip") {
  pig::Rng a(42), b(42), c(43);
  std::vector<std::uint64_t> va, vb, vc;
  for (int i = 0; i < 100; ++i) {
    va.push_back(a.next_u64());
    vb.push_back(b.next_u64());
    vc.push_back(c.next_u64());
  }
  CHECK(va == vb);
  CHECK(va != vc);
  pig::Rng d(5);
  d.normal();  // leaves a spare behind
  const auto st = d.state();
  const double x1 = d.normal(), x2 = d.uniform();
  pig::Rng e(0);
  e.set_state(st);
  CHECK(e.normal() == x1);
  CHECK(e.uniform() == x2);
}

TEST_CASE("rng: uniform, normal and categorical draws have the right moments") {
  pig::Rng r(1);
  const int n = 200000;
  double su = 0, sn = 0, sn2 = 0;
  std::uint64_t below_hist[3] = {0, 0, 0};
  int cat_hist[3] = {0, 0, 0};
  const float w[3] = {1.0f, 2.0f, 7.0f};
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    REQUIRE(u >= 0.0);
    REQUIRE(u < 1.0);
    su += u;
    const double z = r.normal();
    sn += z;
    sn2 += z * z;
    ++below_hist[r.below(3)];
    ++cat_hist[r.categorical(w, 3)];
  }
  // 5-sigma bands of the sample means.
  CHECK(std::abs(su / n - 0.5) < 5 * std::sqrt(1.0 / 12 / n));
  CHECK(std::abs(sn / n) < 5 * std::sqrt(1.0 / n));
  CHECK(std::abs(sn2 / n - 1.0) < 5 * std::sqrt(2.0 / n));
  for (int k = 0; k < 3; ++k) CHECK(std::abs(below_hist[k] / double(n) - 1.0 / 3) < 0.006);
  CHECK(std::abs(cat_hist[0] / double(n) - 0.1) < 0.004);
  CHECK(std::abs(cat_hist[1] / double(n) - 0.2) < 0.005);
  CHECK(std::abs(cat_hist[2] / double(n) - 0.7) < 0.005);
}

TEST_CASE("symlog/symexp: values by hand, inverse pair, derivative") {
  CHECK(pig::symlog(0.0) == 0.0);
  CHECK(pig::symlog(std::exp(1.0) - 1.0) == doctest::Approx(1.0));
  CHECK(pig::symlog(-(std::exp(2.0) - 1.0)) == doctest::Approx(-2.0));
  for (double x : {-50.0, -3.0, -0.1, 0.0, 0.2, 7.0, 1e4}) CHECK(pig::symexp(pig::symlog(x)) == doctest::Approx(x));
  const double h = 1e-6;
  for (double x : {-2.0, 0.5, 3.0})
    CHECK(pig::symlog_grad(x) == doctest::Approx((pig::symlog(x + h) - pig::symlog(x - h)) / (2 * h)).epsilon(1e-6));
  CHECK(pig::sigmoid(-800.0) >= 0.0);
  CHECK(pig::sigmoid(800.0) == 1.0);
  CHECK(pig::softplus(1000.0) == doctest::Approx(1000.0));
}

TEST_CASE("all_finite: every position of NaN and +-Inf is caught, extreme finite values pass") {
  // 12288 = one 64x64x3 frame, the size the policy checks each step; the odd
  // size covers a vector tail after the packets.
  Eigen::Matrix<float, Eigen::Dynamic, 1> big = Eigen::Matrix<float, Eigen::Dynamic, 1>::Constant(12288, 0.5f);
  Eigen::Matrix<float, 37, 1> odd = Eigen::Matrix<float, 37, 1>::Constant(-2.0f);
  CHECK(pig::all_finite(big));
  CHECK(pig::all_finite(odd));
  // The largest and smallest floats and a denormal are finite (x * 0 must not overflow).
  big(0) = std::numeric_limits<float>::max();
  big(1) = std::numeric_limits<float>::lowest();
  big(2) = std::numeric_limits<float>::denorm_min();
  odd(36) = -std::numeric_limits<float>::max();
  CHECK(pig::all_finite(big));
  CHECK(pig::all_finite(odd));
  const float bad[] = {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                       -std::numeric_limits<float>::infinity()};
  for (float b : bad) {
    for (int i : {0, 5, 15, 16, 4095, 12287}) {
      const float keep = big(i);
      big(i) = b;
      CHECK_MESSAGE(!pig::all_finite(big), "value ", b, " at ", i);
      big(i) = keep;
    }
    for (int i = 0; i < 37; ++i) {
      const float keep = odd(i);
      odd(i) = b;
      CHECK_MESSAGE(!pig::all_finite(odd), "value ", b, " at ", i);
      odd(i) = keep;
    }
  }
  // +Inf and -Inf together (their sum alone would be NaN too, but so is each one).
  big(7) = bad[1];
  big(8) = bad[2];
  CHECK(!pig::all_finite(big));
  // A block of a larger matrix: only its own coefficients count.
  Eigen::Matrix<double, 8, 8> m = Eigen::Matrix<double, 8, 8>::Ones();
  m(7, 7) = std::numeric_limits<double>::quiet_NaN();
  CHECK(pig::all_finite(m.topLeftCorner<7, 7>()));
  CHECK(!pig::all_finite(m));
  CHECK(pig::all_finite(Eigen::Matrix<float, Eigen::Dynamic, 1>()));
}

TEST_CASE("alloc counter fires on operator new and on malloc") {
  pig::test::AllocScope s;
  auto* v = new std::vector<int>(10);
  CHECK(s.count() >= 2);  // the vector object and its storage
  delete v;
  if (pig::test::counts_malloc()) {
    pig::test::AllocScope m;
    void* p = std::malloc(64);
    // Keep the compiler from eliding the malloc/free pair.
    asm volatile("" : : "g"(p) : "memory");
    CHECK(m.count() == 1);
    std::free(p);
  }
  pig::test::AllocScope none;
  int x = 0;
  for (int i = 0; i < 10; ++i) x += i;
  CHECK(none.count() == 0);
  CHECK(x == 45);
}

TEST_CASE("gradcheck accepts the right gradient and rejects a wrong one") {
  std::vector<double> x = {0.3, -1.2, 2.0};
  auto loss = [&] { return x[0] * x[0] * x[1] + std::sin(x[2]); };
  std::vector<double> good = {2 * x[0] * x[1], x[0] * x[0], std::cos(x[2])};
  auto r = pig::test::check_gradient(x.data(), good.data(), 3, loss);
  CHECK(r.max_rel_error < 1e-7);
  CHECK(r.nonzero == 3);
  std::vector<double> bad = good;
  bad[2] *= 1.01;
  auto rb = pig::test::check_gradient(x.data(), bad.data(), 3, loss);
  CHECK(rb.max_rel_error > 1e-3);
  CHECK(rb.worst_index == 2);
}

}  // namespace test_core
