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
/// constructors so nothing allocates later), with cache-derived block sizes
/// clamped to the scratch capacity.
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
    Eigen::internal::computeProductBlockingSizes<S, S, 1, Eigen::Index>(k, m, n, Eigen::Index(1));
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
    Eigen::internal::computeProductBlockingSizes<S, S, 1, Eigen::Index>(kc, mc, nc, Eigen::Index(1));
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
