// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// gemm(C, A, B, alpha, beta): C = alpha * A * B + beta * C without allocating
/// and without putting packing buffers on the stack.
///
/// Why not `C.noalias() = A * B` on fixed-size maps? For fixed sizes Eigen
/// picks a blocking object whose packing buffers are arrays of
/// (rows + cols) * depth scalars *on the stack* with no cache blocking (kc =
/// depth): 8 MiB for a 256 x 4096 x 256 product, which overflows a thread stack
/// and is slow. For dynamic sizes it heap-allocates its packing buffers on
/// every product. Here the same Eigen GEBP kernels run on raw pointers with a
/// blocking object that points into a per-thread scratch allocated once
/// (warm_up_gemm() allocates it eagerly; model workspaces call it in their
/// constructors so nothing allocates later), with the block sizes of
/// gemm_blocking() clamped to the scratch capacity.
///
/// Why not Eigen's own block sizes? Its heuristic reads the cache sizes of the
/// machine it runs on, and the depth block kc sets the order in which each
/// entry's products are summed, so the same binary gave different floats on
/// machines whose caches differ, and a training run could not be reproduced
/// on another machine from its seed. gemm_blocking() is the same
/// heuristic evaluated with fixed nominal cache sizes, so the block sizes are a
/// function of the shape and the build only: same build, same result, on any
/// machine (tests/core/test_gemm.cpp checks it by changing Eigen's cache sizes).
///
/// Operands are any Eigen expressions with direct linear access and unit inner
/// stride: Maps of Tensors, their blocks of whole columns, and `.transpose()`
/// of those (a transposed column-major map is row-major; the kernel reads it
/// in place). Matrix-vector products (one column) and tiny products go through
/// Eigen's own allocation-free paths instead.

#include <Eigen/Core>
#include <algorithm>
#include <cstdlib>
#include <new>

#include "pig/core/config.hpp"
#include "pig/core/tensor.hpp"

namespace pig {

namespace detail {

/// Nominal cache sizes for gemm_blocking(): a 32 KiB L1 data cache and the
/// 512 KiB L2 Eigen reads on the project's machines (AMD EPYC, Eigen 3.4), so
/// the blocks there are the ones Eigen would pick. Any fixed values keep
/// results machine-independent; these only tune speed.
inline constexpr Eigen::Index kNominalL1 = 32 * 1024;
inline constexpr Eigen::Index kNominalL2 = 512 * 1024;
/// Eigen's fixed share of L2/L3 for the column blocks (GeneralBlockPanelKernel.h).
inline constexpr Eigen::Index kNominalBlockL2 = 1572864;

/// Block sizes (kc, mc, nc) for a (m x k) * (k x n) product on one thread,
/// in place, as Eigen 3.4's evaluateProductBlockingSizesHeuristic computes
/// them but from the nominal cache sizes above rather than the machine's.
/// kc is a multiple of 8 unless it is the whole depth; mc of the kernel's mr
/// and nc of its nr unless they are the whole extent.
template <class S>
void gemm_blocking(Eigen::Index& k, Eigen::Index& m, Eigen::Index& n) {
  using Traits = Eigen::internal::gebp_traits<S, S>;
  using Index = Eigen::Index;
  constexpr Index mr = Traits::mr, nr = Traits::nr;
  static_assert((nr & (nr - 1)) == 0, "gemm_blocking assumes the kernel's nr is a power of two.");
#ifdef EIGEN_VECTORIZE_AVX512
  constexpr Index l1 = 4 * kNominalL1;  // as Eigen: kc would be too small for 16-wide packets
#else
  constexpr Index l1 = kNominalL1;
#endif
  constexpr Index l2 = kNominalL2;
  if (std::max(k, std::max(m, n)) < 48) return;
  constexpr Index k_peeling = 8;
  constexpr Index k_div = mr * Index(sizeof(S)) + nr * Index(sizeof(S));
  constexpr Index k_sub = mr * nr * Index(sizeof(S));
  // kc: an (mr x kc) panel of A and a (kc x nr) panel of B fit in L1; when the
  // depth is cut, the cut keeps the number of sweeps and evens out the blocks.
  const Index max_kc = std::max<Index>(((l1 - k_sub) / k_div) & ~(k_peeling - 1), 1);
  const Index old_k = k;
  if (k > max_kc)
    k = (k % max_kc) == 0 ? max_kc
                          : max_kc - k_peeling * ((max_kc - 1 - (k % max_kc)) / (k_peeling * (k / max_kc + 1)));
  // nc: a (kc x nc) block of B fits in half of the L2 share.
  const Index lhs_bytes = m * k * Index(sizeof(S));
  const Index remaining_l1 = l1 - k_sub - lhs_bytes;
  const Index max_nc = remaining_l1 >= nr * Index(sizeof(S)) * k
                           ? remaining_l1 / (k * Index(sizeof(S)))
                           : (3 * kNominalBlockL2) / (2 * 2 * max_kc * Index(sizeof(S)));
  const Index nc = std::min<Index>(kNominalBlockL2 / (2 * k * Index(sizeof(S))), max_nc) & ~(nr - 1);
  if (n > nc) {
    n = (n % nc) == 0 ? nc : nc - nr * ((nc - (n % nc)) / (nr * (n / nc + 1)));
  } else if (old_k == k) {
    // No blocking yet (kc = k, nc = n): block the rows so that A's block stays in L1 or L2.
    const Index problem_size = k * n * Index(sizeof(S));
    Index actual_lm = kNominalBlockL2, max_mc = m;
    if (problem_size <= 1024) {
      actual_lm = l1;
    } else if (problem_size <= 32768) {
      actual_lm = l2;
      max_mc = std::min<Index>(576, max_mc);
    }
    Index mc = std::min<Index>(actual_lm / (3 * k * Index(sizeof(S))), max_mc);
    if (mc > mr)
      mc -= mc % mr;
    else if (mc == 0)
      return;
    m = (m % mc) == 0 ? mc : mc - mr * ((mc - (m % mc)) / (mr * (m / mc + 1)));
  }
}

/// Per-thread packing scratch for the GEBP kernel: one allocation per thread
/// for the life of the thread.
template <class S>
class GemmScratch {
 public:
  static GemmScratch& get() {
    thread_local GemmScratch s;
    return s;
  }
  S* a() { return a_; }
  S* b() { return b_; }
  Eigen::Index cap_a() const { return cap_a_; }
  Eigen::Index cap_b() const { return cap_b_; }
  ~GemmScratch() {
    std::free(a_);
    std::free(b_);
  }
  GemmScratch(const GemmScratch&) = delete;
  GemmScratch& operator=(const GemmScratch&) = delete;

 private:
  GemmScratch() {
    // The block sizes Eigen chooses for a large product are bounded by the
    // cache sizes; twice those covers every product (others are clamped).
    Eigen::Index k = 1 << 14, m = 1 << 14, n = 1 << 14;
    gemm_blocking<S>(k, m, n);
    cap_a_ = std::max<Eigen::Index>(2 * m * k, 1 << 16);
    cap_b_ = std::max<Eigen::Index>(2 * k * n, 1 << 16);
    a_ = alloc(cap_a_);
    b_ = alloc(cap_b_);
  }
  static S* alloc(Eigen::Index n) {
    const std::size_t bytes = (static_cast<std::size_t>(n) * sizeof(S) + kTensorAlignBytes - 1) / kTensorAlignBytes *
                              kTensorAlignBytes;
    void* p = std::aligned_alloc(kTensorAlignBytes, bytes);
    if (p == nullptr) throw std::bad_alloc();
    return static_cast<S*>(p);
  }
  S* a_ = nullptr;
  S* b_ = nullptr;
  Eigen::Index cap_a_ = 0, cap_b_ = 0;
};

/// Eigen's level-3 blocking with our scratch as the packing buffers.
template <class S>
class ScratchBlocking : public Eigen::internal::level3_blocking<S, S> {
 public:
  ScratchBlocking(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
    GemmScratch<S>& s = GemmScratch<S>::get();
    Eigen::Index kc = k, mc = m, nc = n;
    gemm_blocking<S>(kc, mc, nc);
    // Any positive block sizes are valid for the kernel; clamp to capacity.
    if (mc * kc > s.cap_a()) mc = std::max<Eigen::Index>(1, s.cap_a() / kc);
    if (kc * nc > s.cap_b()) nc = std::max<Eigen::Index>(1, s.cap_b() / kc);
    this->m_blockA = s.a();
    this->m_blockB = s.b();
    this->m_mc = mc;
    this->m_nc = nc;
    this->m_kc = kc;
  }
};

/// Below this many multiply-adds a coefficient-based (lazy) product beats
/// packing; Eigen uses a similar cut-off (EIGEN_GEMM_TO_COEFFBASED_THRESHOLD).
inline constexpr long kLazyProductMacs = 20 * 20 * 20;

}  // namespace detail

/// Allocates this thread's GEMM packing scratch now rather than at the first
/// product. Workspaces call it in their constructors.
template <class S = DefaultScalar>
void warm_up_gemm() {
  (void)detail::GemmScratch<S>::get();
}

/// C = alpha * A * B + beta * C, sizes checked at compile time.
/// When beta == 0, C's previous contents are ignored (NaNs included).
template <class DC, class DA, class DB>
void gemm(const Eigen::MatrixBase<DC>& C_, const Eigen::MatrixBase<DA>& A, const Eigen::MatrixBase<DB>& B,
          typename DC::Scalar alpha = 1, typename DC::Scalar beta = 0) {
  using S = typename DC::Scalar;
  constexpr int M = DC::RowsAtCompileTime, N = DC::ColsAtCompileTime, K = DA::ColsAtCompileTime;
  static_assert(M != Eigen::Dynamic && N != Eigen::Dynamic && K != Eigen::Dynamic,
                "pig::gemm works on compile-time-sized operands.");
  static_assert(DA::RowsAtCompileTime == M, "gemm: rows of A must equal rows of C.");
  static_assert(DB::RowsAtCompileTime == K, "gemm: rows of B must equal columns of A.");
  static_assert(DB::ColsAtCompileTime == N, "gemm: columns of B must equal columns of C.");
  static_assert(!DC::IsRowMajor || M == 1, "gemm: C must be column-major.");
  DC& C = out(C_);
  if constexpr (N == 1 || M == 1 || static_cast<long>(M) * N * K <= detail::kLazyProductMacs) {
    // Matrix-vector and tiny products: Eigen's fixed-size paths allocate
    // nothing and keep only vector-sized temporaries.
    if (beta == S(0)) {
      if constexpr (N == 1 || M == 1)
        C.noalias() = alpha * (A * B);
      else
        C.noalias() = alpha * A.lazyProduct(B);
    } else {
      if (beta != S(1)) C *= beta;
      if constexpr (N == 1 || M == 1)
        C.noalias() += alpha * (A * B);
      else
        C.noalias() += alpha * A.lazyProduct(B);
    }
  } else {
    static_assert(static_cast<int>(Eigen::internal::traits<DA>::Flags & Eigen::DirectAccessBit) != 0 &&
                      static_cast<int>(Eigen::internal::traits<DB>::Flags & Eigen::DirectAccessBit) != 0,
                  "gemm: A and B must be maps, blocks or transposes with direct memory access.");
    eigen_assert(A.innerStride() == 1 && B.innerStride() == 1 && C.innerStride() == 1);
    if (beta == S(0))
      C.setZero();
    else if (beta != S(1))
      C *= beta;
    constexpr int LhsOrder = DA::IsRowMajor ? Eigen::RowMajor : Eigen::ColMajor;
    constexpr int RhsOrder = DB::IsRowMajor ? Eigen::RowMajor : Eigen::ColMajor;
    detail::ScratchBlocking<S> blocking(M, N, K);
    Eigen::internal::general_matrix_matrix_product<Eigen::Index, S, LhsOrder, false, S, RhsOrder, false,
                                                   Eigen::ColMajor, 1>::run(M, N, K, A.derived().data(),
                                                                            A.outerStride(), B.derived().data(),
                                                                            B.outerStride(), C.data(), 1,
                                                                            C.outerStride(), alpha, blocking,
                                                                            nullptr);
  }
}

}  // namespace pig
