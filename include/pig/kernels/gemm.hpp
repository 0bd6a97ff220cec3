// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// gemm(C, A, B, alpha, beta): C = alpha * A * B + beta * C without allocating
/// and without putting packing buffers on the stack.
///
/// Float products that gemm() blocks run pig's own kernel (kernels/sgemm.hpp):
/// faster than Eigen's on the project's machine, and summed in one documented
/// order on every CPU. Float matrix-vector products with a column-major A
/// (the layers of a batch-1 step) run its sgemv on the same sum. Doubles (the
/// gradient checks) run Eigen's GEBP kernel as below.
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
/// in place). Other matrix-vector products (one column with a row-major A, one
/// row, or doubles) and tiny products go through Eigen's own allocation-free
/// paths instead.

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <type_traits>

#include "pig/core/config.hpp"
#include "pig/kernels/dispatch.hpp"
#include "pig/kernels/sgemm.hpp"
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
constexpr void gemm_blocking(Eigen::Index& k, Eigen::Index& m, Eigen::Index& n) {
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

/// Capacities (scalars) of the packing scratch for A and B: the block sizes
/// Eigen chooses for a large product are bounded by the cache sizes; twice
/// those covers every product (others are clamped).
template <class S>
constexpr Eigen::Index scratch_cap(bool for_a) {
  Eigen::Index k = 1 << 14, m = 1 << 14, n = 1 << 14;
  gemm_blocking<S>(k, m, n);
  return std::max<Eigen::Index>(2 * (for_a ? m : n) * k, 1 << 16);
}

/// gemm()'s block sizes for an (m x k) * (k x n) product: gemm_blocking()'s,
/// clamped to the scratch capacities.
struct GemmBlocks {
  Eigen::Index kc, mc, nc;
};
template <class S>
constexpr GemmBlocks gemm_blocks(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
  Eigen::Index kc = k, mc = m, nc = n;
  gemm_blocking<S>(kc, mc, nc);
  // Any positive block sizes are valid for the kernel; clamp to capacity.
  if (mc * kc > scratch_cap<S>(true)) mc = std::max<Eigen::Index>(1, scratch_cap<S>(true) / kc);
  if (kc * nc > scratch_cap<S>(false)) nc = std::max<Eigen::Index>(1, scratch_cap<S>(false) / kc);
  return {kc, mc, nc};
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
    cap_a_ = scratch_cap<S>(true);
    cap_b_ = scratch_cap<S>(false);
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
    const GemmBlocks b = gemm_blocks<S>(m, n, k);
    this->m_blockA = s.a();
    this->m_blockB = s.b();
    this->m_mc = b.mc;
    this->m_nc = b.nc;
    this->m_kc = b.kc;
  }
};

/// C = beta * C ahead of a kernel that accumulates into C; beta == 0 clears
/// C (NaNs included) instead of multiplying it.
template <class DC>
void scale_for_accumulate(DC& C, typename DC::Scalar beta) {
  using S = typename DC::Scalar;
  if (beta == S(0))
    C.setZero();
  else if (beta != S(1))
    C *= beta;
}

/// The strided view sgemm() reads of a direct-access float operand.
template <class D>
SgemmOperand sgemm_operand(const Eigen::MatrixBase<D>& m) {
  if constexpr (D::IsRowMajor)
    return {m.derived().data(), m.outerStride(), 1};
  else
    return {m.derived().data(), 1, m.outerStride()};
}

}  // namespace detail

/// Allocates this thread's GEMM packing scratch now rather than at the first
/// product. Workspaces call it in their constructors.
template <class S = DefaultScalar>
void warm_up_gemm() {
  if constexpr (std::is_same_v<S, float>)
    detail::sgemm_warm_up();
  else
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
  // The form comes from the dispatch table (kernels/dispatch.hpp).
  constexpr dispatch::GemmForm form = dispatch::gemm_form<S>(M, N, K, dispatch::gemv_operands<DC, DA, DB>);
  if constexpr (form == dispatch::GemmForm::Sgemv) {
    // A float matrix-vector product on sgemm's sum (kernels/sgemm.hpp).
    detail::scale_for_accumulate(C, beta);
    detail::sgemv(M, K, A.derived().data(), A.outerStride(), B.derived().data(), B.innerStride(), C.data(), alpha);
  } else if constexpr (form == dispatch::GemmForm::Lazy) {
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
    if constexpr (std::is_same_v<S, float>) {
      // beta = 0: sgemm writes C without a pass to zero it first (the same floats).
      if (beta != S(0)) detail::scale_for_accumulate(C, beta);
      detail::sgemm(M, N, K, detail::sgemm_operand(A), detail::sgemm_operand(B), C.data(), C.outerStride(), alpha,
                    nullptr, dispatch::simd_kernel(), beta == S(0));
    } else {
      detail::scale_for_accumulate(C, beta);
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
}

/// A constant left operand A (M x K), packed once for products A * B with B
/// of N columns, so that each product skips the packing of A that gemm() does
/// on every call. For a controller's convolution kernels at batch 1 that
/// packing is a copy of every weight per step (the 8x8x64 -> 128 kernel is
/// 512 KiB), as long as the product itself.
///
/// For floats, pack() lays A out in sgemm's 32-row panels over the whole
/// depth (kernels/sgemm.hpp), and product() gives gemm()'s floats for a B of any
/// column count: the kernel's sum does not depend on the blocking.
/// For doubles, pack() lays A out in the blocks gemm() would make for an
/// (M x K) * (K x N) product, in the order gemm()'s loop visits them (row
/// blocks outer, depth blocks inner), so product() with an N-column B runs the
/// same kernels on the same packed panels and gives the same values as
/// gemm(C, A, B, alpha, beta); a B of another column count is multiplied with
/// the same row and depth blocks (any blocking is valid for the kernel):
/// deterministic, though not always bit-equal to gemm() of that shape.
/// (Shapes gemm() does not block keep A column-major; for a transposed A,
/// Eigen's small products may round those differently.)
/// The packed form is `size` scalars in storage the caller owns (a workspace
/// tensor).
template <class S, int M, int K, int N>
struct PackedLhs {
  static_assert(M > 0 && K > 0 && N > 0, "PackedLhs: sizes must be positive.");

 private:
  using Traits = Eigen::internal::gebp_traits<S, S>;
  /// gemm()'s blocks for (M x K) * (K x N), with mc and nc cut to the extents as its loop does.
  static constexpr detail::GemmBlocks blocks() {
    detail::GemmBlocks b = detail::gemm_blocks<S>(M, N, K);
    b.mc = std::min<Eigen::Index>(M, b.mc);
    b.nc = std::min<Eigen::Index>(N, b.nc);
    return b;
  }
  static constexpr detail::GemmBlocks kBlocks = blocks();
  /// The kernel reads packed A with aligned loads, so every block starts aligned.
  static constexpr Eigen::Index kAlign = static_cast<Eigen::Index>(kTensorAlignBytes / sizeof(S));
  static constexpr Eigen::Index aligned(Eigen::Index n) { return (n + kAlign - 1) / kAlign * kAlign; }
  /// Calls f(i2, k2, rows, depth, offset) for every (row block, depth block)
  /// in gemm()'s loop order, offset being where that block starts in the
  /// packed form; returns the packed form's length. pack() and product()
  /// both walk A through it, so they agree on every offset.
  template <class F>
  static constexpr Eigen::Index each_block(F&& f) {
    Eigen::Index offset = 0;
    for (Eigen::Index i2 = 0; i2 < M; i2 += kBlocks.mc) {
      const Eigen::Index amc = std::min<Eigen::Index>(i2 + kBlocks.mc, M) - i2;
      for (Eigen::Index k2 = 0; k2 < K; k2 += kBlocks.kc) {
        const Eigen::Index akc = std::min<Eigen::Index>(k2 + kBlocks.kc, K) - k2;
        f(i2, k2, amc, akc, offset);
        offset += aligned(amc * akc);
      }
    }
    return offset;
  }
  static constexpr Eigen::Index packed_size() {
    return each_block([](Eigen::Index, Eigen::Index, Eigen::Index, Eigen::Index, Eigen::Index) {});
  }

 public:
  /// Whether product() uses the packed panels: the shapes gemm() sends to
  /// Eigen's GEBP kernel. Matrix-vector and tiny products read A in place.
  static constexpr bool blocked = dispatch::gemm_blocked(M, N, K);
  /// Scalars of the packed form (float: rows padded to whole 32-row panels;
  /// double: blocks padded to alignment); dst of pack() must be aligned to
  /// kTensorAlignBytes, as Tensor storage is.
  static constexpr int size = !blocked                     ? M * K
                              : std::is_same_v<S, float> ? static_cast<int>(detail::sgemm_packed_a_size(M, K))
                                                         : static_cast<int>(packed_size());
  /// dst (size scalars) = A in packed form (A unpacked, column-major, when !blocked).
  template <class DA>
  static void pack(const Eigen::MatrixBase<DA>& A, S* dst) {
    static_assert(DA::RowsAtCompileTime == M && DA::ColsAtCompileTime == K, "PackedLhs::pack: A must be M x K.");
    static_assert(std::is_same_v<typename DA::Scalar, S>, "PackedLhs::pack: A must have the scalar type S.");
    if constexpr (!blocked) {
      Eigen::Map<Eigen::Matrix<S, M, K>> unpacked(dst);
      unpacked = A;
    } else {
      static_assert(static_cast<int>(Eigen::internal::traits<DA>::Flags & Eigen::DirectAccessBit) != 0,
                    "PackedLhs::pack: A must be a map, block or transpose with direct memory access.");
      eigen_assert(A.innerStride() == 1);
      eigen_assert(reinterpret_cast<std::uintptr_t>(dst) % kTensorAlignBytes == 0);
      if constexpr (std::is_same_v<S, float>) {
        detail::sgemm_pack_a(dst, detail::sgemm_operand(A), 0, 0, M, K);
      } else {
        constexpr int Order = DA::IsRowMajor ? Eigen::RowMajor : Eigen::ColMajor;
        using Mapper = Eigen::internal::const_blas_data_mapper<S, Eigen::Index, Order>;
        Eigen::internal::gemm_pack_lhs<S, Eigen::Index, Mapper, Traits::mr, Traits::LhsProgress,
                                       typename Traits::LhsPacket4Packing, Order>
            pack_lhs;
        const Mapper lhs(A.derived().data(), A.outerStride());
        each_block([&](Eigen::Index i2, Eigen::Index k2, Eigen::Index amc, Eigen::Index akc, Eigen::Index offset) {
          pack_lhs(dst + offset, lhs.getSubMapper(i2, k2), akc, amc);
        });
      }
    }
  }

  /// C = alpha * A * B + beta * C with A from pack(); B (K x Nc), C (M x Nc).
  /// When beta == 0, C's previous contents are ignored (NaNs included).
  template <class DC, class DB>
  static void product(const Eigen::MatrixBase<DC>& C_, const S* packed, const Eigen::MatrixBase<DB>& B, S alpha = 1,
                      S beta = 0) {
    constexpr int Nc = DC::ColsAtCompileTime;
    static_assert(DC::RowsAtCompileTime == M && DB::RowsAtCompileTime == K && DB::ColsAtCompileTime == Nc &&
                      Nc != Eigen::Dynamic,
                  "PackedLhs::product: C must be M x Nc and B K x Nc, sizes known at compile time.");
    static_assert(!DC::IsRowMajor || M == 1, "PackedLhs::product: C must be column-major.");
    DC& C = out(C_);
    if constexpr (!blocked) {
      gemm(C, Eigen::Map<const Eigen::Matrix<S, M, K>>(packed), B, alpha, beta);
    } else {
      static_assert(static_cast<int>(Eigen::internal::traits<DB>::Flags & Eigen::DirectAccessBit) != 0,
                    "PackedLhs::product: B must be a map, block or transpose with direct memory access.");
      eigen_assert(B.innerStride() == 1 && C.innerStride() == 1);
      if constexpr (std::is_same_v<S, float>) {
        // Every kernel sums each output in the same order whatever the column
        // count, so this gives gemm()'s floats for any Nc (kernels/sgemm.hpp);
        // beta = 0 writes C without zeroing it first, as in gemm().
        if (beta != S(0)) detail::scale_for_accumulate(C, beta);
        detail::sgemm(M, Nc, K, detail::SgemmOperand{nullptr, 0, 0}, detail::sgemm_operand(B), C.data(),
                      C.outerStride(), alpha, packed, dispatch::simd_kernel(),
                      beta == S(0));
      } else {
        detail::scale_for_accumulate(C, beta);
        constexpr int RhsOrder = DB::IsRowMajor ? Eigen::RowMajor : Eigen::ColMajor;
        using RhsMapper = Eigen::internal::const_blas_data_mapper<S, Eigen::Index, RhsOrder>;
        using ResMapper = Eigen::internal::blas_data_mapper<S, Eigen::Index, Eigen::ColMajor, Eigen::Unaligned, 1>;
        Eigen::internal::gemm_pack_rhs<S, Eigen::Index, RhsMapper, Traits::nr, RhsOrder> pack_rhs;
        Eigen::internal::gebp_kernel<S, S, Eigen::Index, ResMapper, Traits::mr, Traits::nr, false, false> gebp;
        const RhsMapper rhs(B.derived().data(), B.outerStride());
        const ResMapper res(C.data(), C.outerStride());
        const Eigen::Index nc = std::min<Eigen::Index>(kBlocks.nc, Nc);
        S* blockB = detail::GemmScratch<S>::get().b();
        // The loop of Eigen's general_matrix_matrix_product::run (sequential
        // path), with A's panels read from `packed` instead of packed here.
        const bool pack_rhs_once = kBlocks.mc != M && kBlocks.kc == K && nc == Nc;
        each_block([&](Eigen::Index i2, Eigen::Index k2, Eigen::Index amc, Eigen::Index akc, Eigen::Index offset) {
          for (Eigen::Index j2 = 0; j2 < Nc; j2 += nc) {
            const Eigen::Index anc = std::min<Eigen::Index>(j2 + nc, Nc) - j2;
            if (!pack_rhs_once || i2 == 0) pack_rhs(blockB, rhs.getSubMapper(k2, j2), akc, anc);
            gebp(res.getSubMapper(i2, j2), packed + offset, blockB, amc, akc, anc, alpha);
          }
        });
      }
    }
  }
};

}  // namespace pig
