// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Bf16Panels<M, K>: a bf16 copy of a float matrix W (M x K) and its product
/// Y = W X with X also in bf16 (K x N), summed in float by bf16 dot-product
/// steps: the convolutions of the batch-1 image encoder under
/// nn::Weights::Bf16Conv (nn/bf16_encoder.hpp).
///
/// Why. Those products are bound by arithmetic, not by the weights' bytes: a
/// float FMA does 16 multiply-adds per 512-bit instruction, VDPBF16PS
/// (AVX512_BF16) does 32, and on the project's Zen 5 machine it issues as
/// often (a register-only loop of each: docs/perf-log.md, "the encoder's
/// convolutions as bf16 dot products"). The price is that the image side of
/// each product is rounded to bf16 too, not only the kernel.
///
/// The sum, the same in every kernel. For each output (i, j), with pairs
/// p = 0 .. K/2 - 1 of adjacent depths (2p, 2p + 1), starting from 0:
///
///     s = ftz(fma(daz(W(i, 2p+1)), daz(X(2p+1, j)), s))
///     s = ftz(fma(daz(W(i, 2p)),   daz(X(2p, j)),   s))
///
/// where daz reads a bf16 subnormal as zero and ftz flushes a subnormal
/// result to zero (keeping its sign): the Intel SDM's definition of one
/// VDPBF16PS lane (odd element first, round to nearest even, MXCSR ignored).
/// The portable kernel does exactly that with std::fma; tests/nn/test_bf16.cpp
/// checks the two bit for bit on this machine (a scratch run of 3.2 M random
/// lanes, subnormals and NaNs included, found the instruction and that
/// definition equal, and the even-first order or a sum without the flushes
/// not). So a run gives the same bits on a CPU without AVX512_BF16, only
/// much slower there; the kernel is chosen from the CPU at run time, so the
/// library imposes no flags.
///
/// Layout: 16-row panels (rows past M are zero); panel b holds, for each pair
/// p, 16 32-bit words, word r = W(16b + r, 2p) | W(16b + r, 2p + 1) << 16:
/// one 64-byte load is one VDPBF16PS operand. X is bf16 with each column's
/// K values in a few contiguous runs (Bf16Operand): one run where X is
/// column-major (a Winograd tile's channels), or the 4 image rows of a
/// kernel-4 stride-2 patch read in place from a zero-padded image, so that
/// no im2col copy is made. Either way a column's pair p is one 32-bit word
/// to broadcast.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <new>

#include "pig/core/error.hpp"
#include "pig/kernels/simd.hpp"
#include "pig/kernels/bf16_matrix.hpp"

namespace pig::nn {

/// Which dot-product kernel runs: the best the CPU has, or one named by a test.
enum class Bf16DotKernel { Portable, Avx512Bf16 };

/// Where X's columns lie. Column j is `runs` runs of `run_pairs` pairs each,
/// run r starting at col(j) + r * run_stride (bf16 units); columns step by
/// col_stride, and every `per_row` columns by row_jump instead (a row of
/// output pixels). The depth order is the runs' order, then within each run.
struct Bf16Operand {
  const std::uint16_t* x = nullptr;
  std::ptrdiff_t col_stride = 0, row_jump = 0, run_stride = 0;
  int per_row = 1, runs = 1, run_pairs = 0;

  /// Column-major X with `depth` values per column, column j at x + j * ldx.
  static Bf16Operand columns(const std::uint16_t* x, int ldx, int depth) {
    Bf16Operand o;
    o.x = x;
    o.col_stride = ldx;
    o.per_row = std::numeric_limits<int>::max();
    o.run_pairs = depth / 2;
    return o;
  }

  /// The patches of a kernel-4, stride-2 convolution (nn/conv2d.hpp's
  /// K4S2Patches: depth (kh*4 + kw)*C + c, column i*(W/2) + j) read in place
  /// from an (H+2, W+2, C) channels-last image whose one-pixel border is zero:
  /// patch (i, j) is the 4C values at padded column 2j of each padded row 2i + kh.
  template <int H, int W, int C>
  static Bf16Operand k4s2_patches(const std::uint16_t* padded) {
    static_assert(H % 2 == 0 && W % 2 == 0, "Bf16Operand::k4s2_patches: even image sizes");
    Bf16Operand o;
    o.x = padded;
    o.col_stride = 2 * C;
    o.per_row = W / 2;
    o.run_stride = static_cast<std::ptrdiff_t>(W + 2) * C;
    o.row_jump = 2 * o.run_stride;
    o.runs = 4;
    o.run_pairs = 2 * C;
    return o;
  }

  int pairs() const { return runs * run_pairs; }
  /// The first run of columns j0 .. j0 + n - 1 (one division for all n).
  void cols(int j0, const std::uint16_t** out, int n) const {
    int i = j0 / per_row, j = j0 % per_row;
    for (int c = 0; c < n; ++c) {
      out[c] = x + static_cast<std::ptrdiff_t>(i) * row_jump + static_cast<std::ptrdiff_t>(j) * col_stride;
      if (++j == per_row) j = 0, ++i;
    }
  }
};

namespace detail {

/// A bf16 operand as VDPBF16PS reads it: subnormals as zero.
inline float bf16_dot_in(std::uint32_t b16) {
  const float f = bf16_to_float(static_cast<std::uint16_t>(b16));
  return std::fabs(f) < std::numeric_limits<float>::min() ? std::copysign(0.0f, f) : f;
}
/// A result as VDPBF16PS writes it: subnormals flushed to a zero of their sign.
inline float bf16_dot_ftz(float f) {
  return std::fabs(f) < std::numeric_limits<float>::min() ? std::copysign(0.0f, f) : f;
}
/// The pair of bf16 at p as one 32-bit word (the first in the low half);
/// memcpy, not a cast of p, keeps the read within the aliasing rules.
inline std::uint32_t bf16_pair(const std::uint16_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

/// One pair step of the file comment's sum.
inline float bf16_dot_step(float s, std::uint32_t w, std::uint32_t x) {
  s = bf16_dot_ftz(std::fma(bf16_dot_in(w >> 16), bf16_dot_in(x >> 16), s));
  return bf16_dot_ftz(std::fma(bf16_dot_in(w & 0xffffu), bf16_dot_in(x & 0xffffu), s));
}

/// Y (rows x cols) = W X. w: the panels of X's pairs holding the rows;
/// y: column j at y + j * ldy.
inline void bf16_dot_portable(const std::uint32_t* w, const Bf16Operand& x, float* y, int ldy, int rows, int cols) {
  const int pairs = x.pairs();
  for (int j = 0; j < cols; ++j) {
    const std::uint16_t* xc;
    x.cols(j, &xc, 1);
    for (int i = 0; i < rows; ++i) {
      const std::uint32_t* wr = w + static_cast<std::ptrdiff_t>(i / 16) * pairs * 16 + i % 16;
      float s = 0.0f;
      for (int r = 0, p = 0; r < x.runs; ++r)
        for (int q = 0; q < x.run_pairs; ++q, ++p)
          s = bf16_dot_step(s, wr[p * 16], bf16_pair(xc + r * x.run_stride + 2 * q));
      y[static_cast<std::ptrdiff_t>(j) * ldy + i] = s;
    }
  }
}

#if PIG_SIMD_X86
/// One register tile: R panels (16 R rows) by NC columns from j0, every pair.
template <int R, int NC>
__attribute__((target("avx512f,avx512bf16"))) inline void bf16_dot_tile(const std::uint32_t* w, const Bf16Operand& x,
                                                                        int j0, float* y, int ldy, int rows) {
  __m512 acc[R][NC];
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < NC; ++c) acc[r][c] = _mm512_setzero_ps();
  const std::uint16_t* xc[NC];
  x.cols(j0, xc, NC);
  const std::ptrdiff_t panel = static_cast<std::ptrdiff_t>(x.pairs()) * 16;
  const std::uint32_t* wp = w;
  for (int run = 0; run < x.runs; ++run)
    for (int q = 0; q < x.run_pairs; ++q, wp += 16) {
      __m512i wv[R];
      for (int r = 0; r < R; ++r) wv[r] = _mm512_load_si512(wp + r * panel);
      for (int c = 0; c < NC; ++c) {
        const __m512i xb = _mm512_set1_epi32(static_cast<int>(bf16_pair(xc[c] + run * x.run_stride + 2 * q)));
        for (int r = 0; r < R; ++r) acc[r][c] = _mm512_dpbf16_ps(acc[r][c], (__m512bh)wv[r], (__m512bh)xb);
      }
    }
  for (int r = 0; r < R; ++r) {
    const __mmask16 m = simd_lanes16(rows - 16 * r);
    for (int c = 0; c < NC; ++c) _mm512_mask_storeu_ps(y + static_cast<std::ptrdiff_t>(c) * ldy + 16 * r, m, acc[r][c]);
  }
}

/// bf16_dot_tile<R, c> for a tail of c < NC columns.
template <int R, int NC>
inline void bf16_dot_tail(const std::uint32_t* w, const Bf16Operand& x, int j0, float* y, int ldy, int rows, int c) {
  if constexpr (NC > 1) {
    if (c == NC - 1) return bf16_dot_tile<R, NC - 1>(w, x, j0, y, ldy, rows);
    bf16_dot_tail<R, NC - 1>(w, x, j0, y, ldy, rows, c);
  }
}

/// The product over a group of R panels, NC columns at a time.
template <int R, int NC>
inline void bf16_dot_group(const std::uint32_t* w, const Bf16Operand& x, float* y, int ldy, int rows, int cols) {
  auto yj = [&](int j) { return y + static_cast<std::ptrdiff_t>(j) * ldy; };
  int j = 0;
  for (; j + NC <= cols; j += NC) bf16_dot_tile<R, NC>(w, x, j, yj(j), ldy, rows);
  if (j < cols) bf16_dot_tail<R, NC>(w, x, j, yj(j), ldy, rows, cols - j);
}
#endif

inline bool bf16_dot_available(Bf16DotKernel k) {
#if PIG_SIMD_X86
  if (k == Bf16DotKernel::Avx512Bf16) return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bf16");
#endif
  return k == Bf16DotKernel::Portable;
}

inline Bf16DotKernel bf16_dot_best() {
  static const Bf16DotKernel best =
      bf16_dot_available(Bf16DotKernel::Avx512Bf16) ? Bf16DotKernel::Avx512Bf16 : Bf16DotKernel::Portable;
  return best;
}

}  // namespace detail

/// y[i] = bf16_round(x[i]) for i < n (the image side of a Bf16Panels product).
inline void bf16_round_into(const float* x, std::uint16_t* y, std::ptrdiff_t n) {
  for (std::ptrdiff_t i = 0; i < n; ++i) y[i] = bf16_round(x[i]);
}

template <int M, int K>
class Bf16Panels {
  static_assert(M > 0 && K > 0 && K % 2 == 0, "Bf16Panels: sizes must be positive and the depth even.");

 public:
  static constexpr int rows = M, depth = K;
  static constexpr int panels = (M + 15) / 16, pairs = K / 2;
  static constexpr std::size_t words = static_cast<std::size_t>(panels) * pairs * 16;

  /// Allocates the storage (once; pack and the products allocate nothing).
  Bf16Panels() : w_(static_cast<std::uint32_t*>(::operator new[](words * 4, std::align_val_t{64}))) {
    std::memset(w_.get(), 0, words * 4);
  }

  /// Rounds any (M x K) float expression into the panels.
  template <class Wd>
  void pack(const Eigen::MatrixBase<Wd>& m) {
    static_assert(int(Wd::RowsAtCompileTime) == M && int(Wd::ColsAtCompileTime) == K,
                  "Bf16Panels::pack: the matrix must be M x K.");
    // Panel by panel, a pair's 16 rows at a time (the loop Bf16Matrix::pack
    // keeps free of divisions, so that it vectorises).
    for (int b = 0; b < panels; ++b)
      for (int p = 0; p < pairs; ++p) {
        std::uint32_t* dst = w_.get() + (static_cast<std::size_t>(b) * pairs + p) * 16;
        for (int r = 0; r < 16 && b * 16 + r < M; ++r)
          dst[r] = static_cast<std::uint32_t>(bf16_round(static_cast<float>(m(b * 16 + r, 2 * p)))) |
                   static_cast<std::uint32_t>(bf16_round(static_cast<float>(m(b * 16 + r, 2 * p + 1)))) << 16;
      }
  }

  /// The stored (rounded) weight W(i, k), as a float.
  float at(int i, int k) const {
    PIG_CHECK(i >= 0 && i < M && k >= 0 && k < K, "Bf16Panels::at: index out of range");
    const std::uint32_t v = w_.get()[index(i, k / 2)];
    return bf16_to_float(static_cast<std::uint16_t>(k % 2 ? v >> 16 : v & 0xffffu));
  }

  /// Y (M x cols, column j at y + j * ldy) = W X, X (K x cols) bf16 with
  /// column j at x + j * ldx (ldx >= K).
  void product(const std::uint16_t* x, int ldx, float* y, int ldy, int cols,
               Bf16DotKernel kernel = detail::bf16_dot_best()) const {
    PIG_CHECK(ldx >= K, "Bf16Panels::product: a column stride is shorter than the column");
    product(Bf16Operand::columns(x, ldx, K), y, ldy, cols, kernel);
  }

  /// The same with X's columns where `x` says (its depth must be K).
  void product(const Bf16Operand& x, float* y, int ldy, int cols,
               Bf16DotKernel kernel = detail::bf16_dot_best()) const {
    PIG_CHECK(detail::bf16_dot_available(kernel), "Bf16Panels::product: this CPU lacks the requested kernel");
    PIG_CHECK(x.pairs() == pairs, "Bf16Panels::product: the operand's depth is not the matrix's");
    PIG_CHECK(ldy >= M, "Bf16Panels::product: a column stride is shorter than the column");
#if PIG_SIMD_X86
    if (kernel == Bf16DotKernel::Avx512Bf16) {
      // Register tiles of at most 16 accumulators: 4 panels by 4 columns
      // where there are few columns (the weights are then read once), else
      // 2 by 6, or 1 by 12 for a single panel.
      int b = 0;
      if constexpr (panels >= 4) {
        if (cols <= 4)
          for (; b + 4 <= panels; b += 4)
            detail::bf16_dot_group<4, 4>(panel(b), x, y + 16 * b, ldy, M - 16 * b, cols);
      }
      if constexpr (panels >= 2)
        for (; b + 2 <= panels; b += 2) detail::bf16_dot_group<2, 6>(panel(b), x, y + 16 * b, ldy, M - 16 * b, cols);
      for (; b < panels; ++b) detail::bf16_dot_group<1, 12>(panel(b), x, y + 16 * b, ldy, M - 16 * b, cols);
      return;
    }
#endif
    detail::bf16_dot_portable(w_.get(), x, y, ldy, M, cols);
  }

 private:
  /// Where the pair (W(i, 2p), W(i, 2p + 1)) is stored (the file comment's layout).
  static std::size_t index(int i, int p) { return (static_cast<std::size_t>(i / 16) * pairs + p) * 16 + i % 16; }
  const std::uint32_t* panel(int b) const { return w_.get() + static_cast<std::size_t>(b) * pairs * 16; }

  std::unique_ptr<std::uint32_t, detail::AlignedDelete<std::uint32_t>> w_;
};

}  // namespace pig::nn
