// SPDX-License-Identifier: MIT
// pig::gemm against a naive triple loop, for every transpose combination, for
// the GEMV, lazy and blocked paths; no allocation after warm-up; and results
// that do not depend on the cache sizes of the machine.

#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "pig/pig.hpp"

namespace test_gemm {

namespace {

template <class S, int M, int N, int K, bool TA, bool TB>
struct GemmSet {
  using Scalar = S;
  pig::Tensor<S, TA ? K : M, TA ? M : K> a;
  pig::Tensor<S, TB ? N : K, TB ? K : N> b;
  pig::Tensor<S, M, N> c;
  template <class F>
  void each(F&& f) {
    f("a", a);
    f("b", b);
    f("c", c);
  }
};

template <class S, int M, int N, int K, bool TA, bool TB>
void check_gemm(double tol) {
  using Set = GemmSet<S, M, N, K, TA, TB>;
  auto t = std::make_unique<pig::Bound<Set>>();
  auto& s = t->set;
  pig::Rng rng(M * 131 + N * 7 + K);
  for (int i = 0; i < s.a.size; ++i) s.a.data[i] = static_cast<S>(rng.uniform(-1, 1));
  for (int i = 0; i < s.b.size; ++i) s.b.data[i] = static_cast<S>(rng.uniform(-1, 1));
  for (int i = 0; i < s.c.size; ++i) s.c.data[i] = static_cast<S>(rng.uniform(-1, 1));
  std::vector<double> c0(s.c.data, s.c.data + s.c.size);
  const S alpha = S(0.75), beta = S(-0.5);
  auto A = [&](int i, int k) { return TA ? double(s.a(k, i)) : double(s.a(i, k)); };
  auto B = [&](int k, int j) { return TB ? double(s.b(j, k)) : double(s.b(k, j)); };
  auto run = [&](S be) {
    if constexpr (TA && TB)
      pig::gemm(s.c.map(), s.a.map().transpose(), s.b.map().transpose(), alpha, be);
    else if constexpr (TA)
      pig::gemm(s.c.map(), s.a.map().transpose(), s.b.map(), alpha, be);
    else if constexpr (TB)
      pig::gemm(s.c.map(), s.a.map(), s.b.map().transpose(), alpha, be);
    else
      pig::gemm(s.c.map(), s.a.map(), s.b.map(), alpha, be);
  };
  run(beta);
  double worst = 0;
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < N; ++j) {
      double ref = beta * c0[j * M + i];
      for (int k = 0; k < K; ++k) ref += alpha * A(i, k) * B(k, j);
      worst = std::max(worst, std::abs(ref - double(s.c(i, j))));
    }
  CHECK(worst < tol);
  // beta == 0 ignores C entirely, even NaN.
  for (int i = 0; i < s.c.size; ++i) s.c.data[i] = std::numeric_limits<S>::quiet_NaN();
  run(S(0));
  CHECK(s.c.map().allFinite());
  // Warm: no allocation.
  pig::test::AllocScope scope;
  for (int r = 0; r < 3; ++r) run(beta);
  CHECK(scope.count() == 0);
}

}  // namespace

TEST_CASE_TEMPLATE("gemm matches a naive loop on all paths and transposes", S, float, double) {
  const double tol = std::is_same_v<S, float> ? 2e-4 : 1e-11;
  pig::warm_up_gemm<S>();
  check_gemm<S, 37, 1, 53, false, false>(tol);   // GEMV
  check_gemm<S, 40, 1, 33, true, false>(tol);    // transposed GEMV (backward dx)
  check_gemm<S, 5, 7, 3, false, false>(tol);     // lazy
  check_gemm<S, 67, 45, 81, false, false>(tol);  // blocked
  check_gemm<S, 64, 48, 96, true, false>(tol);
  check_gemm<S, 33, 70, 65, false, true>(tol);   // weight gradient dW = dy x^T
  check_gemm<S, 50, 31, 29, true, true>(tol);
  check_gemm<S, 300, 260, 700, false, false>(tol * 4);  // larger than one cache block
}

namespace {

/// C = A * B (and C = A^T * B^T) under Eigen's cache sizes as they are, then
/// under other machines' sizes: every entry must be the same float bit for bit.
template <class S, int M, int N, int K>
void check_cache_independent() {
  using Set = GemmSet<S, M, N, K, false, false>;
  using SetT = GemmSet<S, M, N, K, true, true>;
  auto t = std::make_unique<pig::Bound<Set>>();
  auto tt = std::make_unique<pig::Bound<SetT>>();
  auto& s = t->set;
  auto& st = tt->set;
  pig::Rng rng(M + 3 * N + 5 * K);
  for (int i = 0; i < s.a.size; ++i) s.a.data[i] = st.a.data[i] = static_cast<S>(rng.normal());
  for (int i = 0; i < s.b.size; ++i) s.b.data[i] = st.b.data[i] = static_cast<S>(rng.normal());
  std::ptrdiff_t l1 = 0, l2 = 0, l3 = 0;
  Eigen::internal::manage_caching_sizes(Eigen::GetAction, &l1, &l2, &l3);
  pig::gemm(s.c.map(), s.a.map(), s.b.map());
  pig::gemm(st.c.map(), st.a.map().transpose(), st.b.map().transpose());
  const std::vector<S> ref(s.c.data, s.c.data + s.c.size), ref_t(st.c.data, st.c.data + st.c.size);
  // Caches of other machines: a small L1 and L2, and a 48 KiB L1 with a large L2 and L3.
  const std::ptrdiff_t others[2][3] = {{16 * 1024, 256 * 1024, 4 << 20}, {48 * 1024, 2 << 20, 32 << 20}};
  for (const auto& c : others) {
    CAPTURE(c[0]);
    Eigen::setCpuCacheSizes(c[0], c[1], c[2]);
    pig::gemm(s.c.map(), s.a.map(), s.b.map());
    pig::gemm(st.c.map(), st.a.map().transpose(), st.b.map().transpose());
    CHECK(std::memcmp(ref.data(), s.c.data, sizeof(S) * s.c.size) == 0);
    CHECK(std::memcmp(ref_t.data(), st.c.data, sizeof(S) * st.c.size) == 0);
  }
  Eigen::setCpuCacheSizes(l1, l2, l3);
}

}  // namespace

TEST_CASE_TEMPLATE("gemm gives the same floats whatever the machine's cache sizes", S, float, double) {
  // Depths past one L1 block (the conv weight gradients reduce over P*N = 2048 columns, the
  // posterior over deter + embed = 2304 rows): Eigen's own heuristic would cut them differently.
  check_cache_independent<S, 64, 256, 1024>();
  check_cache_independent<S, 16, 48, 2048>();
  check_cache_independent<S, 256, 64, 2304>();
  check_cache_independent<S, 300, 260, 700>();
}

namespace {

template <class S, int M, int K, int N, int Nc, bool TA>
struct PackedSet {
  using Scalar = S;
  using Packed = pig::PackedLhs<S, M, K, N>;
  pig::Tensor<S, TA ? K : M, TA ? M : K> a;
  pig::Tensor<S, Packed::size> packed;
  pig::Tensor<S, K, Nc> b;
  pig::Tensor<S, M, Nc> c, c_ref;
  template <class F>
  void each(F&& f) {
    f("a", a);
    f("packed", packed);
    f("b", b);
    f("c", c);
    f("c_ref", c_ref);
  }
};

/// PackedLhs<M, K, N>::product against gemm() on B of Nc columns: bit for bit
/// when Nc == N (the packing's own shape), against a naive loop otherwise, for
/// beta = 0 (C ignored, NaNs included) and a general alpha and beta; and no
/// allocation once warm.
template <class S, int M, int K, int N, int Nc, bool TA>
void check_packed() {
  using Set = PackedSet<S, M, K, N, Nc, TA>;
  using Packed = typename Set::Packed;
  CAPTURE(M);
  CAPTURE(K);
  CAPTURE(N);
  CAPTURE(Nc);
  auto t = std::make_unique<pig::Bound<Set>>();
  auto& s = t->set;
  pig::Rng rng(M * 17 + K * 5 + N + Nc);
  for (int i = 0; i < s.a.size; ++i) s.a.data[i] = static_cast<S>(rng.normal());
  for (int i = 0; i < s.b.size; ++i) s.b.data[i] = static_cast<S>(rng.normal());
  auto A = [&]() {
    if constexpr (TA)
      return s.a.map().transpose();
    else
      return s.a.map();
  };
  Packed::pack(A(), s.packed.data);
  for (S beta : {S(0), S(-0.5)}) {
    const S alpha = beta == S(0) ? S(1) : S(0.75);
    for (int i = 0; i < s.c.size; ++i)
      s.c.data[i] = s.c_ref.data[i] = beta == S(0) ? std::numeric_limits<S>::quiet_NaN() : static_cast<S>(rng.normal());
    const std::vector<double> c0(s.c.data, s.c.data + s.c.size);
    Packed::product(s.c.map(), s.packed.data, s.b.map(), alpha, beta);
    // Bit for bit on the packing's own shape, and for floats on any column
    // count (pig's kernel sums each output the same way whatever the shape);
    // where gemm() does not block, A is kept column-major, which Eigen's small
    // products may round differently from a transposed (row-major) A, so that
    // case is held to the loop.
    if constexpr ((Nc == N || (std::is_same_v<S, float> && Packed::blocked)) && (Packed::blocked || !TA)) {
      pig::gemm(s.c_ref.map(), A(), s.b.map(), alpha, beta);
      CHECK(std::memcmp(s.c.data, s.c_ref.data, sizeof(S) * s.c.size) == 0);
    } else {
      double worst = 0;
      for (int i = 0; i < M; ++i)
        for (int j = 0; j < Nc; ++j) {
          double ref = beta == S(0) ? 0.0 : beta * c0[j * M + i];
          for (int k = 0; k < K; ++k) ref += alpha * double(TA ? s.a(k, i) : s.a(i, k)) * double(s.b(k, j));
          worst = std::max(worst, std::abs(ref - double(s.c(i, j))));
        }
      CHECK(worst < (std::is_same_v<S, float> ? 1e-3 : 1e-10));
    }
  }
  pig::test::AllocScope scope;
  Packed::product(s.c.map(), s.packed.data, s.b.map());
  CHECK(scope.count() == 0);
}

}  // namespace

TEST_CASE_TEMPLATE("packed left operand: the same floats as gemm, without repacking", S, float, double) {
  pig::warm_up_gemm<S>();
  // The encoder's im2col stages at batch 1 (Cout x 16 Cin) * (16 Cin x pixels).
  check_packed<S, 16, 48, 1024, 1024, false>();
  check_packed<S, 64, 512, 64, 64, false>();
  check_packed<S, 128, 1024, 16, 16, false>();  // depth past one L1 block: two depth blocks
  // A Winograd point product at batch 1 (Cf x 4C) * (4C x tiles), and a transposed A.
  check_packed<S, 128, 256, 4, 4, false>();
  check_packed<S, 37, 53, 45, 45, true>();       // rows that are no multiple of a packet
  check_packed<S, 700, 260, 300, 300, false>();  // several row blocks of the output
  // Another column count than the packing's (a batch's last, smaller block).
  check_packed<S, 64, 512, 64, 40, false>();
  check_packed<S, 37, 53, 45, 90, true>();
  // Shapes gemm() does not block: A is kept as it is.
  check_packed<S, 40, 33, 1, 1, false>();
  check_packed<S, 5, 3, 7, 7, true>();
  static_assert(!pig::PackedLhs<float, 5, 3, 7>::blocked && pig::PackedLhs<float, 5, 3, 7>::size == 15);
  static_assert(pig::PackedLhs<float, 128, 1024, 16>::blocked && pig::PackedLhs<float, 128, 1024, 16>::size >= 128 * 1024);
}

namespace {

/// The sum kernels/sgemm.hpp defines, written from its comment on unpacked
/// operands: depth blocks of kSgemmKc in order, each summed from 0 by fma in
/// ascending depth, then C = fma(alpha, s, C).
std::vector<float> sgemm_definition(int m, int n, int k, const std::vector<float>& a, bool ta,
                                    const std::vector<float>& b, bool tb, std::vector<float> c, float alpha) {
  const int kc = static_cast<int>(pig::detail::kSgemmKc);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < m; ++i)
      for (int k0 = 0; k0 < k; k0 += kc) {
        float s = 0.0f;
        for (int d = k0; d < std::min(k, k0 + kc); ++d)
          s = std::fma(ta ? a[i * k + d] : a[d * m + i], tb ? b[d * n + j] : b[j * k + d], s);
        c[j * m + i] = std::fma(alpha, s, c[j * m + i]);
      }
  return c;
}

/// Calls f(kernel) for every kernel form this CPU runs, with the kernel
/// captured for failure messages; returns how many ran.
template <class F>
int each_kernel(F&& f) {
  int kernels = 0;
  for (pig::SgemmKernel kernel : {pig::SgemmKernel::Portable, pig::SgemmKernel::Avx2, pig::SgemmKernel::Avx512}) {
    if (!pig::simd_available(kernel)) continue;
    CAPTURE(static_cast<int>(kernel));
    ++kernels;
    f(kernel);
  }
  return kernels;
}

/// detail::sgemm with every kernel the CPU has, on A (m x k) and B (k x n),
/// each column-major or transposed (row-major): the definition's floats, bit
/// for bit.
void check_sgemm_kernels(int m, int n, int k, bool ta, bool tb) {
  CAPTURE(m);
  CAPTURE(n);
  CAPTURE(k);
  CAPTURE(ta);
  CAPTURE(tb);
  pig::Rng rng(m * 7 + n * 3 + k + (ta ? 1000 : 0) + (tb ? 2000 : 0));
  std::vector<float> a(static_cast<std::size_t>(m) * k), b(static_cast<std::size_t>(k) * n),
      c0(static_cast<std::size_t>(m) * n);
  for (float& x : a) x = static_cast<float>(rng.normal());
  for (float& x : b) x = static_cast<float>(rng.normal());
  for (float& x : c0) x = static_cast<float>(rng.normal());
  const float alpha = 0.75f;
  const std::vector<float> want = sgemm_definition(m, n, k, a, ta, b, tb, c0, alpha);
  // Row-major operands are the transposed maps gemm() passes for A^T and x^T.
  const pig::detail::SgemmOperand av = ta ? pig::detail::SgemmOperand{a.data(), k, 1}
                                          : pig::detail::SgemmOperand{a.data(), 1, m};
  const pig::detail::SgemmOperand bv = tb ? pig::detail::SgemmOperand{b.data(), n, 1}
                                          : pig::detail::SgemmOperand{b.data(), 1, k};
  // overwrite: C's prior contents (NaN here) are not read; the floats are
  // those of accumulating onto +0.
  const std::vector<float> want0 =
      sgemm_definition(m, n, k, a, ta, b, tb, std::vector<float>(c0.size(), 0.0f), alpha);
  CHECK(each_kernel([&](pig::SgemmKernel kernel) {
          std::vector<float> c = c0;
          pig::detail::sgemm(m, n, k, av, bv, c.data(), m, alpha, nullptr, kernel);
          CHECK(std::memcmp(c.data(), want.data(), sizeof(float) * c.size()) == 0);
          std::vector<float> w(c0.size(), std::numeric_limits<float>::quiet_NaN());
          pig::detail::sgemm(m, n, k, av, bv, w.data(), m, alpha, nullptr, kernel, true);
          CHECK(std::memcmp(w.data(), want0.data(), sizeof(float) * w.size()) == 0);
        }) >= 1);
}

}  // namespace

TEST_CASE("sgemm: every kernel gives the floats of the documented sum, bit for bit") {
  pig::warm_up_gemm<float>();
  // Every row tail of a 32-row panel (one and two vectors) and column tail of a 12-column one.
  for (int m : {1, 15, 16, 17, 31, 32, 33})
    for (int n : {1, 5, 11, 12, 13}) check_sgemm_kernels(m, n, 19, false, false);
  // Depths past one block (256), with a partial last block; transposed operands.
  check_sgemm_kernels(37, 29, 600, false, false);
  check_sgemm_kernels(40, 26, 513, true, false);
  check_sgemm_kernels(33, 25, 300, false, true);
  check_sgemm_kernels(35, 14, 257, true, true);
  // Narrow tiles (at most kSgemmNarrow columns) take two panels at once: a
  // whole pair, a pair with a short second panel, and a lone last panel.
  for (int n : {1, 4, 6, 7}) {
    check_sgemm_kernels(64, n, 40, false, false);
    check_sgemm_kernels(97, n, 300, false, true);
    check_sgemm_kernels(128, n, 256, true, false);
  }
  // Several row blocks (256 rows) and column blocks (3072 columns).
  check_sgemm_kernels(530, 20, 40, false, false);
  check_sgemm_kernels(530, 3, 40, false, false);
  check_sgemm_kernels(9, 3100, 30, false, true);
  // The sum is the definition's, not any other order: summing the depth
  // blocks in one chain instead changes some floats of a long product.
  {
    const int m = 16, n = 12, k = 1024;
    pig::Rng rng(5);
    std::vector<float> a(m * k), b(k * n), c(m * n, 0.0f);
    for (float& x : a) x = static_cast<float>(rng.normal());
    for (float& x : b) x = static_cast<float>(rng.normal());
    pig::detail::sgemm(m, n, k, {a.data(), 1, m}, {b.data(), 1, k}, c.data(), m, 1.0f);
    int differ = 0;
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < m; ++i) {
        float s = 0.0f;
        for (int d = 0; d < k; ++d) s = std::fma(a[d * m + i], b[j * k + d], s);
        differ += s != c[j * m + i];
      }
    CHECK(differ > 0);
  }
}

TEST_CASE("sgemm: split over a pool of 2 and 3 threads, the serial floats bit for bit, no allocation once warm") {
  // Shapes over the default split threshold: panel and tile counts that divide
  // the threads evenly and not, partial last panels and tiles, transposed
  // operands, overwrite, several row and depth blocks, and A packed once (PackedLhs).
  struct Shape {
    int m, n, k;
    bool ta, tb;
  };
  // The first four split by rows (whole 32-row panels for every thread), the
  // last two, with one or two panels, by columns.
  const Shape shapes[] = {{256, 300, 300, false, false}, {300, 1024, 64, true, false}, {97, 611, 513, false, true},
                          {530, 25, 700, true, true},    {40, 600, 300, true, false},   {20, 1000, 300, false, true}};
  for (const Shape& sh : shapes) {
    CAPTURE(sh.m);
    CAPTURE(sh.n);
    CAPTURE(sh.k);
    REQUIRE(std::int64_t(sh.m) * sh.n * sh.k >= pig::ThreadPool::kDefaultMinSplitMacs);
    pig::Rng rng(sh.m + sh.n + sh.k);
    std::vector<float> a(std::size_t(sh.m) * sh.k), b(std::size_t(sh.k) * sh.n), c0(std::size_t(sh.m) * sh.n);
    for (float& x : a) x = static_cast<float>(rng.normal());
    for (float& x : b) x = static_cast<float>(rng.normal());
    for (float& x : c0) x = static_cast<float>(rng.normal());
    const pig::detail::SgemmOperand av = sh.ta ? pig::detail::SgemmOperand{a.data(), sh.k, 1}
                                               : pig::detail::SgemmOperand{a.data(), 1, sh.m};
    const pig::detail::SgemmOperand bv = sh.tb ? pig::detail::SgemmOperand{b.data(), sh.n, 1}
                                               : pig::detail::SgemmOperand{b.data(), 1, sh.k};
    // The kernels read packed panels with aligned loads, as PackedLhs lays them out.
    const std::size_t packed_bytes = sizeof(float) * std::size_t(pig::detail::sgemm_packed_a_size(sh.m, sh.k));
    std::unique_ptr<float, decltype(&std::free)> packed(
        static_cast<float*>(std::aligned_alloc(pig::kTensorAlignBytes, packed_bytes)), &std::free);
    REQUIRE(packed);
    pig::detail::sgemm_pack_a(packed.get(), av, 0, 0, sh.m, sh.k);
    auto product = [&](bool overwrite) {
      std::vector<float> c = c0;
      pig::detail::sgemm(sh.m, sh.n, sh.k, av, bv, c.data(), sh.m, 0.75f, nullptr, pig::simd_best(), overwrite);
      return c;
    };
    const std::vector<float> serial = product(false), serial0 = product(true);
    for (int threads : {2, 3}) {
      CAPTURE(threads);
      pig::ThreadPool pool(threads);
      pig::ParallelScope scope(&pool);
      pig::warm_up_gemm<float>();
      std::vector<float> c = c0, w(c0.size(), std::numeric_limits<float>::quiet_NaN()), p = c0;
      {
        pig::test::AllocScope allocs;
        pig::detail::sgemm(sh.m, sh.n, sh.k, av, bv, c.data(), sh.m, 0.75f);
        pig::detail::sgemm(sh.m, sh.n, sh.k, av, bv, w.data(), sh.m, 0.75f, nullptr, pig::simd_best(), true);
        pig::detail::sgemm(sh.m, sh.n, sh.k, av, bv, p.data(), sh.m, 0.75f, packed.get());
        CHECK(allocs.count() == 0);
      }
      CHECK(std::memcmp(c.data(), serial.data(), sizeof(float) * c.size()) == 0);
      CHECK(std::memcmp(w.data(), serial0.data(), sizeof(float) * w.size()) == 0);
      CHECK(std::memcmp(p.data(), serial.data(), sizeof(float) * p.size()) == 0);
    }
  }
}

TEST_CASE("thread pool: task i runs on thread i % size, every task once, a task's exception reaches the caller") {
  for (int threads : {1, 2, 3}) {
    CAPTURE(threads);
    pig::ThreadPool pool(threads);
    std::vector<std::thread::id> ran(7);
    std::vector<int> times(7, 0);
    auto record = [&](int i) {
      ran[std::size_t(i)] = std::this_thread::get_id();
      ++times[std::size_t(i)];
    };
    pool.parallel_for(7, record);
    for (int i = 0; i < 7; ++i) {
      CHECK(times[std::size_t(i)] == 1);
      CHECK(ran[std::size_t(i)] == ran[std::size_t(i % threads)]);
    }
    CHECK(ran[0] == std::this_thread::get_id());
    for (int i = 1; i < threads; ++i) CHECK(ran[std::size_t(i)] != ran[0]);
    auto fail = [](int i) {
      if (i == 4) throw pig::Error("task 4");
    };
    CHECK_THROWS_WITH_AS(pool.parallel_for(6, fail), "task 4", pig::Error);
    pool.parallel_for(7, record);  // still usable after a failed run
    for (int i = 0; i < 7; ++i) CHECK(times[std::size_t(i)] == 2);
  }
}

namespace {

/// detail::sgemv with every kernel the CPU has on a column-major A (m x k,
/// leading dimension lda >= m) and x read with stride xs: the definition's
/// floats for n = 1, bit for bit, the rows past m of A's columns untouched.
void check_sgemv_kernels(int m, int k, int lda, int xs) {
  CAPTURE(m);
  CAPTURE(k);
  CAPTURE(lda);
  CAPTURE(xs);
  pig::Rng rng(m * 5 + k * 3 + lda + xs);
  std::vector<float> a(static_cast<std::size_t>(lda) * k), x(static_cast<std::size_t>(k) * xs), y0(m);
  for (float& v : a) v = static_cast<float>(rng.normal());
  for (float& v : x) v = static_cast<float>(rng.normal());
  for (float& v : y0) v = static_cast<float>(rng.normal());
  std::vector<float> ad(static_cast<std::size_t>(m) * k), xd(k);
  for (int d = 0; d < k; ++d) {
    for (int i = 0; i < m; ++i) ad[static_cast<std::size_t>(d) * m + i] = a[static_cast<std::size_t>(d) * lda + i];
    xd[d] = x[static_cast<std::size_t>(d) * xs];
  }
  const float alpha = -1.25f;
  const std::vector<float> want = sgemm_definition(m, 1, k, ad, false, xd, false, y0, alpha);
  CHECK(each_kernel([&](pig::SgemmKernel kernel) {
          std::vector<float> y = y0;
          y.push_back(7.0f);  // a guard past the end of y
          pig::detail::sgemv(m, k, a.data(), lda, x.data(), xs, y.data(), alpha, kernel);
          CHECK(std::memcmp(y.data(), want.data(), sizeof(float) * m) == 0);
          CHECK(y[static_cast<std::size_t>(m)] == 7.0f);
        }) >= 1);
}

}  // namespace

TEST_CASE("sgemv: every kernel gives sgemm's floats for one column, bit for bit") {
  // Row tails of the 8- and 16-float vectors and of a pass (kSgemvRows);
  // depths of one, two and three blocks with partial last blocks.
  for (int m : {1, 7, 8, 9, 16, 17, 63, 64, 65, 255, 256, 257, 768})
    for (int k : {1, 19, 256, 300, 513}) check_sgemv_kernels(m, k, m, 1);
  // A block of a taller matrix (lda > m) and a strided x (a row of a matrix).
  check_sgemv_kernels(100, 300, 130, 1);
  check_sgemv_kernels(40, 70, 40, 3);
}

TEST_CASE("gemm: a float matrix-vector product is sgemm's column, and N = 1 products agree") {
  // gemm(y, W, x) takes detail::sgemv; its floats are those of the column of a
  // batched product gemm(Y, W, X) with x as one of X's columns, and beta
  // scales y first.
  constexpr int M = 40, K = 300, N = 5;
  pig::Rng rng(11);
  Eigen::Matrix<float, M, K> w;
  Eigen::Matrix<float, K, N> xs;
  for (int i = 0; i < w.size(); ++i) w.data()[i] = static_cast<float>(rng.normal());
  for (int i = 0; i < xs.size(); ++i) xs.data()[i] = static_cast<float>(rng.normal());
  Eigen::Matrix<float, M, N> ys = Eigen::Matrix<float, M, N>::Zero();
  pig::gemm(ys, w, xs);
  for (int j = 0; j < N; ++j) {
    Eigen::Matrix<float, M, 1> y;
    y.setConstant(std::numeric_limits<float>::quiet_NaN());  // beta = 0 ignores y
    pig::gemm(y, w, xs.col(j));
    CHECK(std::memcmp(y.data(), ys.col(j).data(), sizeof(float) * M) == 0);
  }
  Eigen::Matrix<float, M, 1> y = Eigen::Matrix<float, M, 1>::Ones(), want;
  pig::gemm(y, w, xs.col(2), 0.5f, 2.0f);
  want = Eigen::Matrix<float, M, 1>::Constant(2.0f);
  pig::detail::sgemv(M, K, w.data(), M, xs.col(2).data(), 1, want.data(), 0.5f);
  CHECK(std::memcmp(y.data(), want.data(), sizeof(float) * M) == 0);
  // And against the product in double: the same sum, not merely the same bits.
  const Eigen::Matrix<double, M, 1> ref = 0.5 * (w.cast<double>() * xs.col(2).cast<double>()).array() + 2.0;
  CHECK((y.cast<double>() - ref).cwiseAbs().maxCoeff() < 1e-3);
}

}  // namespace test_gemm
