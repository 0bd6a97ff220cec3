// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// pig's own single-precision GEMM: C += alpha * A * B with A packed in
/// panels, and one summation order in every kernel. pig::gemm() sends its blocked float
/// products here (kernels/gemm.hpp); doubles stay on Eigen's GEBP kernel.
///
/// Why not Eigen's kernel for float? On the project's Zen 5 machine Eigen
/// 3.4's AVX-512 GEBP kernel reaches 131 GFLOP/s on a 1024^3 product, 57% of
/// the 229 GFLOP/s a register-only FMA loop issues (bench/README.md), and the
/// Small world-model update spends most of its time in it. A 32 x 12 register
/// tile (24 accumulators, two A loads and twelve broadcasts per depth step)
/// reaches about 200-210 GFLOP/s on the update's dense shapes (BM_Sgemm in
/// pig_bench), and the update takes 11% less time (bench/README.md).
///
/// The sum, the same in every kernel. The depth is cut into blocks of
/// kSgemmKc = 256 (a constant, so the cut depends on K only, never on the machine or on the
/// other extents); for each block, in order, and each output (i, j):
///
///     s = 0;  for k in the block, ascending:  s = fma(A(i, k), B(k, j), s)
///     C(i, j) = fma(alpha, s, C(i, j))
///
/// The AVX-512 and AVX2 kernels do that in vector lanes; the portable kernel
/// does it with std::fma. tests/core/test_gemm.cpp checks the three bit for
/// bit, so a run gives the same floats on any CPU (the fastest kernel is
/// chosen at run time, and the library imposes no flags), and neither the
/// packing, nor the row blocking, nor PackedLhs's reuse of a packed A can
/// change a bit.
///
/// Matrix-vector products (n = 1) take sgemv() below: the same sum, on A where
/// it lies, so a batch-1 layer gives the floats of one column of a batched one.
///
/// Layout. A is packed in panels of kMr = 32 rows: for each depth k the
/// panel's 32 values of column k, contiguous (rows past M are zero). B is not
/// packed: a tile broadcasts its 12 columns' values where they lie, column-
/// or row-major. (Packing B cost as much as the product itself where A has
/// few rows, as in the Winograd point products of 16-64 channels; a 12-column
/// slice of depth 256 stays in L1 either way.)

#include <cstddef>

#include "pig/kernels/linkage.hpp"
#include "pig/kernels/simd.hpp"

namespace pig {

/// Which micro-kernel runs: the best the CPU has, or one named by a test.
using SgemmKernel = SimdKernel;

namespace detail {

inline constexpr std::ptrdiff_t kSgemmMr = 32;  ///< rows of an A panel (two 16-float vectors)
inline constexpr std::ptrdiff_t kSgemmNr = 12;  ///< columns of a tile
/// Depth block: a 32 x 256 A panel (32 KiB) and the tile's 256 x 12 slice of
/// B (12 KiB) stay in Zen 5's 48 KiB L1 while a tile is summed.
inline constexpr std::ptrdiff_t kSgemmKc = 256;
/// Row block: the packed A block (256 x 256, 256 KiB) stays in the 1 MiB L2.
inline constexpr std::ptrdiff_t kSgemmMc = 256;
static_assert(kSgemmMc % kSgemmMr == 0, "sgemm's row block must hold whole panels");
/// Tiles of at most this many columns run two panels at once in AVX-512
/// (4 x 6 accumulators, four A vectors and a broadcast fit the 32 registers).
inline constexpr int kSgemmNarrow = 6;

/// A strided view of a matrix operand: element (r, c) at p[r * rs + c * cs].
struct SgemmOperand {
  const float* p;
  std::ptrdiff_t rs, cs;
  const float* at(std::ptrdiff_t r, std::ptrdiff_t c) const { return p + r * rs + c * cs; }
};

/// Packs rows [i0, i0 + rows) and depths [k0, k0 + depth) of A into
/// ceil(rows / kMr) panels of kMr * depth floats each, at dst + panel * kMr * depth.
PIG_KERNEL_FN void sgemm_pack_a(float* dst, const SgemmOperand& a, std::ptrdiff_t i0, std::ptrdiff_t k0,
                                std::ptrdiff_t rows, std::ptrdiff_t depth);

/// C (m x n, column-major, ldc) = fma(alpha, A * B, C) blockwise, the sum
/// in the file comment; A (m x k) and B (k x n) are strided views, and B is
/// read where it lies (row- or column-major).
/// `packed_a`, when given, is A already packed by sgemm_pack_a over all its
/// rows and its whole depth (PackedLhs), and A is not read.
/// Under a ParallelScope (core/thread_pool.hpp) a product of at least the
/// pool's min_split_macs() multiply-adds splits C by columns over that pool:
/// the same floats for any thread count.
/// `overwrite`: C's prior contents are not read (NaNs included) but taken as
/// +0, the floats of zeroing C first and accumulating (gemm's beta = 0), at
/// no pass over C: the first depth block's tiles write fma(alpha, s, +0).
PIG_KERNEL_FN void sgemm(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const SgemmOperand& a,
                         const SgemmOperand& b, float* c, std::ptrdiff_t ldc, float alpha,
                         const float* packed_a = nullptr, SgemmKernel kernel = simd_best(), bool overwrite = false);

/// y (m) = fma(alpha, A x, y) for a column-major A (m x k, column j at
/// a + j * lda) and x (x[d * xs]): sgemm()'s sum with n = 1 (the file
/// comment), without packing A. A batch-1 step's layers are matrix-vector
/// products whose weights stream from L3 once per call, so reading A where it
/// lies, column by column, is the whole cost; and the same sum as sgemm keeps
/// a batch-1 product's floats those of any column of a batched one.
PIG_KERNEL_FN void sgemv(std::ptrdiff_t m, std::ptrdiff_t k, const float* a, std::ptrdiff_t lda, const float* x,
                         std::ptrdiff_t xs, float* y, float alpha, SgemmKernel kernel = simd_best());

/// Allocates this thread's packing buffer of sgemm() now rather than at its
/// first product (pig::warm_up_gemm), and those of every thread of the pool a
/// ParallelScope lent this thread, so that nothing allocates later.
PIG_KERNEL_FN void sgemm_warm_up();

/// Floats of A (m x k) packed whole by sgemm_pack_a: rows rounded up to panels.
inline constexpr std::ptrdiff_t sgemm_packed_a_size(std::ptrdiff_t m, std::ptrdiff_t k) {
  return (m + kSgemmMr - 1) / kSgemmMr * kSgemmMr * k;
}

}  // namespace detail
}  // namespace pig

#if !PIG_COMPILED
#include "pig/kernels/sgemm_impl.hpp"
#endif
