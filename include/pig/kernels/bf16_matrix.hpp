// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Bf16Matrix<Rows, Cols>: a bfloat16 copy of a float weight matrix and its
/// matrix-vector product y = W x (float x, float y, float accumulation), for
/// the batch-1 acting path (agent/policy.hpp with nn::Weights::Bf16).
///
/// Why. At batch 1 every dense weight is read once per step and none is read
/// again before the whole set (about 5 MB of float at Small) has gone through
/// the 1 MB L2, so the dense part of a control step is bound by how fast the
/// weights stream from L3 (docs/perf-log.md). Halving their bytes halves that
/// time. DreamerV3 runs its policy (and its training) with
/// `jax.compute_dtype: bfloat16`; here only the stored weights are rounded:
/// the activations and every sum stay float.
///
/// Rounding: to nearest, ties to even (bf16_round); NaN stays NaN, a finite
/// value beyond the largest bf16 becomes Inf, as the conversion instructions
/// do.
///
/// Layout: blocks of 16 rows; block r holds, for k = 0 .. Cols-1, the 16
/// weights W(16 r .. 16 r + 15, k) contiguously (rows past Rows are zero), so
/// one 32-byte load gives one column of a block and the product streams the
/// matrix once, front to back.
///
/// The sum, the same in every kernel: for each row i,
///
///     s_j = fma chain over k = j, j+4, j+8, ... < 4 floor(Cols/4)   (j = 0..3)
///     s_0 continues over the last Cols mod 4 columns, in order
///     (W x)_i = (s_0 + s_1) + (s_2 + s_3)
///
/// The AVX-512 kernel takes 16 rows per vector lane set, the AVX2 kernel 8,
/// the portable one a row at a time with std::fma: each lane does exactly the
/// scalar sequence, so all three give the same bits and a run is reproduced on
/// a machine with another instruction set (tests/nn/test_bf16.cpp compares
/// every kernel the machine has with the portable one). The kernel is chosen
/// once per process from the CPU (not from the compiler flags), so the
/// library imposes no flags on its users.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <new>
#include <type_traits>

#include "pig/core/error.hpp"
#include "pig/kernels/simd.hpp"
#include "pig/core/tensor.hpp"

namespace pig::nn {

/// The bits of the bf16 nearest to f (ties to even); NaN stays NaN.
inline std::uint16_t bf16_round(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<std::uint16_t>((u >> 16) | 0x0040u);  // quiet NaN
  u += 0x7fffu + ((u >> 16) & 1u);  // carries into the exponent, up to Inf, where it must
  return static_cast<std::uint16_t>(u >> 16);
}

/// The float a bf16 stands for (exact).
inline float bf16_to_float(std::uint16_t b) {
  const std::uint32_t u = static_cast<std::uint32_t>(b) << 16;
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

/// Which product kernel runs: the best the CPU has, or one named by a test.
using Bf16Kernel = SimdKernel;

namespace detail {

/// y(i) = (W x)(i) (or y(i) + (W x)(i) when accumulate) for the rows of one
/// 16-row block, rows [0, n) of it; w is the block's Cols x 16 column run.
inline void bf16_block_portable(const std::uint16_t* w, int cols, const float* x, float* y, int n, bool accumulate) {
  const int c4 = cols / 4 * 4;
  for (int r = 0; r < n; ++r) {
    float s[4] = {0.f, 0.f, 0.f, 0.f};
    for (int k = 0; k < c4; k += 4)
      for (int j = 0; j < 4; ++j) s[j] = std::fma(bf16_to_float(w[(k + j) * 16 + r]), x[k + j], s[j]);
    for (int k = c4; k < cols; ++k) s[0] = std::fma(bf16_to_float(w[k * 16 + r]), x[k], s[0]);
    const float v = (s[0] + s[1]) + (s[2] + s[3]);
    y[r] = accumulate ? y[r] + v : v;
  }
}

#if PIG_SIMD_X86
__attribute__((target("avx2,fma"))) inline __m256 bf16_load8(const std::uint16_t* p) {
  return _mm256_castsi256_ps(
      _mm256_slli_epi32(_mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))), 16));
}

__attribute__((target("avx2,fma"))) inline void bf16_block_avx2(const std::uint16_t* w, int cols, const float* x,
                                                                 float* y, int n, bool accumulate) {
  const int c4 = cols / 4 * 4;
  for (int half = 0; half < 2 && half * 8 < n; ++half) {
    const std::uint16_t* wh = w + half * 8;
    __m256 s0 = _mm256_setzero_ps(), s1 = s0, s2 = s0, s3 = s0;
    for (int k = 0; k < c4; k += 4) {
      s0 = _mm256_fmadd_ps(bf16_load8(wh + (k + 0) * 16), _mm256_set1_ps(x[k + 0]), s0);
      s1 = _mm256_fmadd_ps(bf16_load8(wh + (k + 1) * 16), _mm256_set1_ps(x[k + 1]), s1);
      s2 = _mm256_fmadd_ps(bf16_load8(wh + (k + 2) * 16), _mm256_set1_ps(x[k + 2]), s2);
      s3 = _mm256_fmadd_ps(bf16_load8(wh + (k + 3) * 16), _mm256_set1_ps(x[k + 3]), s3);
    }
    for (int k = c4; k < cols; ++k) s0 = _mm256_fmadd_ps(bf16_load8(wh + k * 16), _mm256_set1_ps(x[k]), s0);
    const __m256 v = _mm256_add_ps(_mm256_add_ps(s0, s1), _mm256_add_ps(s2, s3));
    alignas(32) float t[8];
    _mm256_store_ps(t, v);
    const int m = n - half * 8 < 8 ? n - half * 8 : 8;
    for (int r = 0; r < m; ++r) y[half * 8 + r] = accumulate ? y[half * 8 + r] + t[r] : t[r];
  }
}

// The zero-masked forms: GCC 12's unmasked ones start from an "undefined"
// register that -Wmaybe-uninitialized reports in every caller.
__attribute__((target("avx512f"))) inline __m512 bf16_load16(const std::uint16_t* p) {
  const __mmask16 all = 0xffff;
  return _mm512_castsi512_ps(_mm512_maskz_slli_epi32(
      all, _mm512_maskz_cvtepu16_epi32(all, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p))), 16));
}

__attribute__((target("avx512f"))) inline void bf16_block_avx512(const std::uint16_t* w, int cols, const float* x,
                                                                  float* y, int n, bool accumulate) {
  const int c4 = cols / 4 * 4;
  __m512 s0 = _mm512_setzero_ps(), s1 = s0, s2 = s0, s3 = s0;
  for (int k = 0; k < c4; k += 4) {
    s0 = _mm512_fmadd_ps(bf16_load16(w + (k + 0) * 16), _mm512_set1_ps(x[k + 0]), s0);
    s1 = _mm512_fmadd_ps(bf16_load16(w + (k + 1) * 16), _mm512_set1_ps(x[k + 1]), s1);
    s2 = _mm512_fmadd_ps(bf16_load16(w + (k + 2) * 16), _mm512_set1_ps(x[k + 2]), s2);
    s3 = _mm512_fmadd_ps(bf16_load16(w + (k + 3) * 16), _mm512_set1_ps(x[k + 3]), s3);
  }
  for (int k = c4; k < cols; ++k) s0 = _mm512_fmadd_ps(bf16_load16(w + k * 16), _mm512_set1_ps(x[k]), s0);
  const __m512 v = _mm512_add_ps(_mm512_add_ps(s0, s1), _mm512_add_ps(s2, s3));
  const __mmask16 m = simd_lanes16(n);
  if (accumulate)
    _mm512_mask_storeu_ps(y, m, _mm512_add_ps(_mm512_maskz_loadu_ps(m, y), v));
  else
    _mm512_mask_storeu_ps(y, m, v);
}
#endif

/// Deleter of storage from ::operator new[](bytes, std::align_val_t{64}).
template <class T>
struct AlignedDelete {
  void operator()(T* p) const { ::operator delete[](p, std::align_val_t{64}); }
};

}  // namespace detail

template <int Rows, int Cols>
class Bf16Matrix {
  static_assert(Rows > 0 && Cols > 0, "Bf16Matrix: sizes must be positive.");

 public:
  static constexpr int rows = Rows, cols = Cols;
  static constexpr int blocks = (Rows + 15) / 16;
  static constexpr std::size_t stored = static_cast<std::size_t>(blocks) * Cols * 16;  ///< bf16 values
  static constexpr std::size_t bytes = stored * sizeof(std::uint16_t);

  /// Allocates the storage (once; pack and the products allocate nothing).
  Bf16Matrix()
      : w_(static_cast<std::uint16_t*>(::operator new[](bytes, std::align_val_t{64}))) {
    std::memset(w_.get(), 0, bytes);
  }

  /// Rounds any (Rows x Cols) float expression into the matrix.
  template <class M>
  void pack(const Eigen::MatrixBase<M>& m) {
    static_assert(int(M::RowsAtCompileTime) == Rows && int(M::ColsAtCompileTime) == Cols,
                  "Bf16Matrix::pack: the matrix must be Rows x Cols.");
    // The offset is written out rather than index(): with the division and
    // remainder of index() in the inner loop GCC 12 leaves the loop scalar,
    // and a Small policy's freeze became many times slower (docs/perf-log.md,
    // "the encoder's convolutions as bf16 dot products").
    for (int b = 0; b < blocks; ++b)
      for (int k = 0; k < Cols; ++k) {
        std::uint16_t* dst = w_.get() + (static_cast<std::size_t>(b) * Cols + k) * 16;
        for (int r = 0; r < 16 && b * 16 + r < Rows; ++r) dst[r] = bf16_round(static_cast<float>(m(b * 16 + r, k)));
      }
  }

  /// The stored (rounded) weight W(i, k), as a float.
  float at(int i, int k) const {
    PIG_CHECK(i >= 0 && i < Rows && k >= 0 && k < Cols, "Bf16Matrix::at: index out of range");
    return bf16_to_float(w_.get()[index(i, k)]);
  }

  /// y = W x (accumulate: y += W x), column by column; x (Cols x B), y (Rows x B),
  /// both float with contiguous columns.
  template <class X, class Y>
  void product(const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y_, bool accumulate = false,
               Bf16Kernel kernel = simd_best()) const {
    static_assert(int(X::RowsAtCompileTime) == Cols && int(Y::RowsAtCompileTime) == Rows,
                  "Bf16Matrix::product: x must have Cols rows and y Rows rows.");
    static_assert(int(X::ColsAtCompileTime) == int(Y::ColsAtCompileTime), "Bf16Matrix::product: x and y need the same columns.");
    static_assert(std::is_same_v<typename X::Scalar, float> && std::is_same_v<typename Y::Scalar, float>,
                  "Bf16Matrix::product: x and y are float.");
    static_assert(int(X::InnerStrideAtCompileTime) == 1 && int(Y::InnerStrideAtCompileTime) == 1,
                  "Bf16Matrix::product: x and y need contiguous columns.");
    Y& y = out(y_);
    PIG_CHECK(simd_available(kernel), "Bf16Matrix::product: this CPU lacks the requested kernel");
    for (Eigen::Index c = 0; c < x.cols(); ++c) {
      const float* xc = x.derived().data() + c * x.derived().outerStride();
      float* yc = y.data() + c * y.outerStride();
      for (int b = 0; b < blocks; ++b) {
        const std::uint16_t* w = w_.get() + static_cast<std::size_t>(b) * Cols * 16;
        const int n = Rows - b * 16 < 16 ? Rows - b * 16 : 16;
        switch (kernel) {
#if PIG_SIMD_X86
          case Bf16Kernel::Avx512:
            detail::bf16_block_avx512(w, Cols, xc, yc + b * 16, n, accumulate);
            break;
          case Bf16Kernel::Avx2:
            detail::bf16_block_avx2(w, Cols, xc, yc + b * 16, n, accumulate);
            break;
#endif
          default:
            detail::bf16_block_portable(w, Cols, xc, yc + b * 16, n, accumulate);
        }
      }
    }
  }

 private:
  /// Where W(i, k) is stored (the layout of the file comment).
  static std::size_t index(int i, int k) { return (static_cast<std::size_t>(i / 16) * Cols + k) * 16 + i % 16; }

  std::unique_ptr<std::uint16_t, detail::AlignedDelete<std::uint16_t>> w_;
};

}  // namespace pig::nn
