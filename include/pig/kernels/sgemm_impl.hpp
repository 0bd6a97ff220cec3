// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// The definitions of kernels/sgemm.hpp: the packing, the tiles and the
/// drivers. Header-only builds include this from sgemm.hpp; the compiled mode
/// (kernels/linkage.hpp) compiles it once, in src/pig_compiled.cpp.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <type_traits>

#include "pig/core/config.hpp"
#include "pig/core/error.hpp"
#include "pig/core/thread_pool.hpp"
#include "pig/kernels/sgemm.hpp"

namespace pig {
namespace detail {

PIG_KERNEL_FN void sgemm_pack_a(float* dst, const SgemmOperand& a, std::ptrdiff_t i0, std::ptrdiff_t k0,
                                std::ptrdiff_t rows, std::ptrdiff_t depth) {
  constexpr std::ptrdiff_t mr = kSgemmMr;
  for (std::ptrdiff_t p = 0; p < rows; p += mr) {
    float* panel = dst + (p / mr) * mr * depth;
    const std::ptrdiff_t n = std::min(mr, rows - p);
    if (a.rs == 1) {
      // Column-major A: each depth's rows are contiguous.
      for (std::ptrdiff_t k = 0; k < depth; ++k) {
        const float* src = a.at(i0 + p, k0 + k);
        float* d = panel + k * mr;
        for (std::ptrdiff_t i = 0; i < n; ++i) d[i] = src[i];
        for (std::ptrdiff_t i = n; i < mr; ++i) d[i] = 0.0f;
      }
    } else {
      // Row-major A (a transposed map): read each row's depths contiguously.
      for (std::ptrdiff_t i = 0; i < n; ++i) {
        const float* src = a.at(i0 + p + i, k0);
        for (std::ptrdiff_t k = 0; k < depth; ++k) panel[k * mr + i] = src[k * a.cs];
      }
      for (std::ptrdiff_t k = 0; k < depth; ++k)
        for (std::ptrdiff_t i = n; i < mr; ++i) panel[k * mr + i] = 0.0f;
    }
  }
}

/// One tile: C (rows x cols, rows <= kMr, cols <= kNr, column j at c + j * ldc)
/// = fma(alpha, A_panel * B_tile, C) over `depth` (the sum in the file comment),
/// or fma(alpha, A_panel * B_tile, +0) without reading C when !add_c.
/// B is read in place: B_tile(k, j) = b[k * bk + j * bj].
inline void sgemm_tile_portable(std::ptrdiff_t depth, const float* a, const float* b, std::ptrdiff_t bk,
                                std::ptrdiff_t bj, float* c, std::ptrdiff_t ldc, std::ptrdiff_t rows,
                                std::ptrdiff_t cols, float alpha, bool add_c) {
  for (std::ptrdiff_t j = 0; j < cols; ++j)
    for (std::ptrdiff_t i = 0; i < rows; ++i) {
      float s = 0.0f;
      for (std::ptrdiff_t k = 0; k < depth; ++k) s = std::fma(a[k * kSgemmMr + i], b[k * bk + j * bj], s);
      c[j * ldc + i] = std::fma(alpha, s, add_c ? c[j * ldc + i] : 0.0f);
    }
}

#if PIG_SIMD_X86
/// The tile in AVX-512: V 16-row vectors (1 or 2) by NC columns, all in
/// registers. ColB: B is column-major (bk == 1, bj its column stride), else
/// row-major (bj == 1, bk its row stride); both are read where they lie.
/// V = 4 is two panels at once (the second at a + ps, rows past 32 in it):
/// where a tile has few columns, 8 accumulators leave the FMA chains' latency
/// exposed, and 16 cover it (the encoder's last stage at batch 1 multiplies
/// its 9 Winograd point kernels by 4 columns). !add_c: C is written, not read
/// (sgemm_tile_portable).
template <int V, int NC, bool ColB>
__attribute__((target("avx512f"))) inline void sgemm_tile_avx512(std::ptrdiff_t depth, const float* a,
                                                                 const float* b, std::ptrdiff_t ld, float* c,
                                                                 std::ptrdiff_t ldc, std::ptrdiff_t rows,
                                                                 float alpha, bool add_c, std::ptrdiff_t ps = 0) {
  static_assert(V == 1 || V == 2 || V == 4, "sgemm tile: one panel (1 or 2 vectors) or two panels (4 vectors)");
  __m512 acc[V][NC];
#pragma GCC unroll 4
  for (int v = 0; v < V; ++v)
#pragma GCC unroll 12
    for (int j = 0; j < NC; ++j) acc[v][j] = _mm512_setzero_ps();
  for (std::ptrdiff_t k = 0; k < depth; ++k) {
    __m512 av[V];
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) av[v] = _mm512_load_ps(a + (v / 2) * ps + k * kSgemmMr + 16 * (v % 2));
    const float* bk = ColB ? b + k : b + k * ld;
#pragma GCC unroll 12
    for (int j = 0; j < NC; ++j) {
      const __m512 bj = _mm512_set1_ps(bk[ColB ? j * ld : j]);
#pragma GCC unroll 4
      for (int v = 0; v < V; ++v) acc[v][j] = _mm512_fmadd_ps(av[v], bj, acc[v][j]);
    }
  }
  const __m512 al = _mm512_set1_ps(alpha);
  __mmask16 mask[V];
  for (int v = 0; v < V; ++v) mask[v] = simd_lanes16(rows - 16 * v);
#pragma GCC unroll 12
  for (int j = 0; j < NC; ++j)
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) {
      float* cj = c + j * ldc + 16 * v;
      const __m512 prev = add_c ? _mm512_maskz_loadu_ps(mask[v], cj) : _mm512_setzero_ps();
      _mm512_mask_storeu_ps(cj, mask[v], _mm512_fmadd_ps(al, acc[v][j], prev));
    }
}

/// The tile in AVX2: the 32 rows as up to four 8-row passes, each with NC
/// accumulators (16 registers do not hold a whole tile); the same sums.
template <int NC, bool ColB>
__attribute__((target("avx2,fma"))) inline void sgemm_tile_avx2(std::ptrdiff_t depth, const float* a,
                                                                const float* b, std::ptrdiff_t ld, float* c,
                                                                std::ptrdiff_t ldc, std::ptrdiff_t rows,
                                                                float alpha, bool add_c) {
  const __m256 al = _mm256_set1_ps(alpha);
  for (std::ptrdiff_t r0 = 0; r0 < rows; r0 += 8) {
    __m256 acc[NC];
#pragma GCC unroll 12
    for (int j = 0; j < NC; ++j) acc[j] = _mm256_setzero_ps();
    for (std::ptrdiff_t k = 0; k < depth; ++k) {
      const __m256 av = _mm256_load_ps(a + k * kSgemmMr + r0);
      const float* bk = ColB ? b + k : b + k * ld;
#pragma GCC unroll 12
      for (int j = 0; j < NC; ++j) acc[j] = _mm256_fmadd_ps(av, _mm256_broadcast_ss(bk + (ColB ? j * ld : j)), acc[j]);
    }
    const std::ptrdiff_t n = std::min<std::ptrdiff_t>(8, rows - r0);
    if (n == 8) {
      for (int j = 0; j < NC; ++j) {
        float* cj = c + j * ldc + r0;
        _mm256_storeu_ps(cj, _mm256_fmadd_ps(al, acc[j], add_c ? _mm256_loadu_ps(cj) : _mm256_setzero_ps()));
      }
    } else {
      alignas(32) float lanes[8];
      for (int j = 0; j < NC; ++j) {
        float* cj = c + j * ldc + r0;
        _mm256_store_ps(lanes, acc[j]);
        for (std::ptrdiff_t i = 0; i < n; ++i) cj[i] = std::fma(alpha, lanes[i], add_c ? cj[i] : 0.0f);
      }
    }
  }
}

/// Calls f(std::integral_constant<int, NC>) for NC = cols (1 .. kNr).
template <class F>
inline void sgemm_with_cols(std::ptrdiff_t cols, F&& f) {
  switch (cols) {
    case 1: return f(std::integral_constant<int, 1>{});
    case 2: return f(std::integral_constant<int, 2>{});
    case 3: return f(std::integral_constant<int, 3>{});
    case 4: return f(std::integral_constant<int, 4>{});
    case 5: return f(std::integral_constant<int, 5>{});
    case 6: return f(std::integral_constant<int, 6>{});
    case 7: return f(std::integral_constant<int, 7>{});
    case 8: return f(std::integral_constant<int, 8>{});
    case 9: return f(std::integral_constant<int, 9>{});
    case 10: return f(std::integral_constant<int, 10>{});
    case 11: return f(std::integral_constant<int, 11>{});
    default: return f(std::integral_constant<int, 12>{});
  }
}
#endif

/// C (rows x cols at c, ldc) = fma(alpha, A_block * B_block, C) (C read as +0
/// when !add_c): rows <= kMc of A packed in panels of kMr * depth
/// (a_panel_stride floats apart), B (depth x cols) read in place from the
/// strided view b.
inline void sgemm_block(SgemmKernel kernel, std::ptrdiff_t rows, std::ptrdiff_t cols, std::ptrdiff_t depth,
                        const float* a, std::ptrdiff_t a_panel_stride, const SgemmOperand& b, float* c,
                        std::ptrdiff_t ldc, float alpha, bool add_c) {
#if PIG_SIMD_X86
  const bool col_b = b.rs == 1;
  const std::ptrdiff_t ld = col_b ? b.cs : b.rs;
#endif
  for (std::ptrdiff_t q = 0; q < cols; q += kSgemmNr) {
    const std::ptrdiff_t nc = std::min(kSgemmNr, cols - q);
    const float* bq = b.at(0, q);
    for (std::ptrdiff_t p = 0; p < rows; p += kSgemmMr) {
      const std::ptrdiff_t mr = std::min(kSgemmMr, rows - p);
      const float* ap = a + (p / kSgemmMr) * a_panel_stride;
      float* cp = c + q * ldc + p;
#if PIG_SIMD_X86
      if (kernel == SgemmKernel::Avx512) {
        // Narrow tiles take two panels at once (sgemm_tile_avx512's comment).
        const bool pair = nc <= kSgemmNarrow && rows - p > kSgemmMr;
        sgemm_with_cols(nc, [&](auto n) {
          constexpr int NC = decltype(n)::value;
          if constexpr (NC <= kSgemmNarrow) {
            if (pair) {
              if (col_b)
                sgemm_tile_avx512<4, NC, true>(depth, ap, bq, ld, cp, ldc, rows - p, alpha, add_c, a_panel_stride);
              else
                sgemm_tile_avx512<4, NC, false>(depth, ap, bq, ld, cp, ldc, rows - p, alpha, add_c, a_panel_stride);
              return;
            }
          }
          if (col_b) {
            if (mr > 16)
              sgemm_tile_avx512<2, NC, true>(depth, ap, bq, ld, cp, ldc, mr, alpha, add_c);
            else
              sgemm_tile_avx512<1, NC, true>(depth, ap, bq, ld, cp, ldc, mr, alpha, add_c);
          } else {
            if (mr > 16)
              sgemm_tile_avx512<2, NC, false>(depth, ap, bq, ld, cp, ldc, mr, alpha, add_c);
            else
              sgemm_tile_avx512<1, NC, false>(depth, ap, bq, ld, cp, ldc, mr, alpha, add_c);
          }
        });
        if (pair) p += kSgemmMr;
        continue;
      }
      if (kernel == SgemmKernel::Avx2) {
        sgemm_with_cols(nc, [&](auto n) {
          constexpr int NC = decltype(n)::value;
          if (col_b)
            sgemm_tile_avx2<NC, true>(depth, ap, bq, ld, cp, ldc, mr, alpha, add_c);
          else
            sgemm_tile_avx2<NC, false>(depth, ap, bq, ld, cp, ldc, mr, alpha, add_c);
        });
        continue;
      }
#endif
      sgemm_tile_portable(depth, ap, bq, b.rs, b.cs, cp, ldc, mr, nc, alpha, add_c);
    }
  }
}

/// The packing buffer of sgemm(): one allocation per thread for the life of the thread.
class SgemmScratch {
 public:
  static constexpr std::ptrdiff_t a_size = kSgemmMc * kSgemmKc;
  static SgemmScratch& get() {
    thread_local SgemmScratch s;
    return s;
  }
  float* a() { return a_; }
  ~SgemmScratch() { std::free(a_); }
  SgemmScratch(const SgemmScratch&) = delete;
  SgemmScratch& operator=(const SgemmScratch&) = delete;

 private:
  SgemmScratch() : a_(static_cast<float*>(std::aligned_alloc(kTensorAlignBytes, a_size * sizeof(float)))) {
    if (a_ == nullptr) throw std::bad_alloc();
  }
  float* a_;
};

/// sgemm() on the calling thread alone.
inline void sgemm_serial(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const SgemmOperand& a,
                         const SgemmOperand& b, float* c, std::ptrdiff_t ldc, float alpha, const float* packed_a,
                         SgemmKernel kernel, bool overwrite) {
  SgemmScratch& s = SgemmScratch::get();
  for (std::ptrdiff_t pc = 0; pc < k; pc += kSgemmKc) {
    const std::ptrdiff_t kc = std::min(kSgemmKc, k - pc);
    const bool add_c = !(overwrite && pc == 0);
    const SgemmOperand bp{b.at(pc, 0), b.rs, b.cs};
    for (std::ptrdiff_t ic = 0; ic < m; ic += kSgemmMc) {
      const std::ptrdiff_t mc = std::min(kSgemmMc, m - ic);
      if (packed_a != nullptr) {
        // Panel ic / kMr of the whole-depth packing, depth offset pc.
        sgemm_block(kernel, mc, n, kc, packed_a + ic * k + pc * kSgemmMr, kSgemmMr * k, bp, c + ic, ldc, alpha,
                    add_c);
      } else {
        sgemm_pack_a(s.a(), a, ic, pc, mc, kc);
        sgemm_block(kernel, mc, n, kc, s.a(), kSgemmMr * kc, bp, c + ic, ldc, alpha, add_c);
      }
    }
  }
}

/// One column slice of a product that sgemm() splits over a ThreadPool.
struct SgemmSplit {
  std::ptrdiff_t m, n, k;
  SgemmOperand a, b;
  float* c;
  std::ptrdiff_t ldc;
  float alpha;
  const float* packed_a;
  SgemmKernel kernel;
  bool overwrite;
  bool by_rows;          ///< slices of rows (a multiple of kSgemmMr each), else of columns
  std::ptrdiff_t chunk;  ///< rows or columns per slice, a multiple of kSgemmMr or kSgemmNr

  static void run(void* ctx, int t) {
    const SgemmSplit& p = *static_cast<const SgemmSplit*>(ctx);
    const std::ptrdiff_t s0 = t * p.chunk;
    if (p.by_rows) {
      // Rows [s0, s0 + rows): whole panels, so a packed A's panels start at s0 * k.
      const std::ptrdiff_t rows = std::min(p.chunk, p.m - s0);
      sgemm_serial(rows, p.n, p.k, SgemmOperand{p.a.at(s0, 0), p.a.rs, p.a.cs}, p.b, p.c + s0, p.ldc, p.alpha,
                   p.packed_a != nullptr ? p.packed_a + s0 * p.k : nullptr, p.kernel, p.overwrite);
    } else {
      const std::ptrdiff_t cols = std::min(p.chunk, p.n - s0);
      sgemm_serial(p.m, cols, p.k, p.a, SgemmOperand{p.b.at(0, s0), p.b.rs, p.b.cs}, p.c + s0 * p.ldc, p.ldc,
                   p.alpha, p.packed_a, p.kernel, p.overwrite);
    }
  }
};

PIG_KERNEL_FN void sgemm(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const SgemmOperand& a,
                         const SgemmOperand& b, float* c, std::ptrdiff_t ldc, float alpha, const float* packed_a,
                         SgemmKernel kernel, bool overwrite) {
  PIG_CHECK(kernel == simd_best() || simd_available(kernel), "sgemm: this CPU lacks the requested kernel");
  if (overwrite && k == 0) {
    for (std::ptrdiff_t j = 0; j < n; ++j)
      for (std::ptrdiff_t i = 0; i < m; ++i) c[j * ldc + i] = 0.0f;
    return;
  }
  // Split C over the pool a ParallelScope lent this thread: every entry keeps
  // its sum (the file comment; neither packing nor row blocking changes it),
  // so the floats do not depend on the thread count. By rows where A has whole
  // panels for every thread (each packs only its own rows); else by columns,
  // each slice packing the A blocks it needs into its own thread's scratch.
  ThreadPool* pool = current_pool();
  if (pool != nullptr && pool->size() > 1 && m * n * k >= pool->min_split_macs()) {
    const std::ptrdiff_t threads = pool->size();
    const std::ptrdiff_t panels = (m + kSgemmMr - 1) / kSgemmMr, tiles = (n + kSgemmNr - 1) / kSgemmNr;
    const bool by_rows = panels >= 2 * threads || (panels >= 2 && tiles < 2 * threads);
    const std::ptrdiff_t units = by_rows ? panels : tiles, slices = std::min(threads, units);
    if (slices >= 2) {
      const std::ptrdiff_t chunk = (units + slices - 1) / slices * (by_rows ? kSgemmMr : kSgemmNr);
      SgemmSplit split{m, n, k, a, b, c, ldc, alpha, packed_a, kernel, overwrite, by_rows, chunk};
      pool->run(static_cast<int>(((by_rows ? m : n) + chunk - 1) / chunk), &SgemmSplit::run, &split);
      return;
    }
  }
  sgemm_serial(m, n, k, a, b, c, ldc, alpha, packed_a, kernel, overwrite);
}

PIG_KERNEL_FN void sgemm_warm_up() {
  // Every thread of a lent pool packs into its own scratch: allocate them all now.
  if (ThreadPool* pool = current_pool(); pool != nullptr && pool->size() > 1)
    pool->run(pool->size(), [](void*, int) { (void)SgemmScratch::get(); }, nullptr);
  else
    (void)SgemmScratch::get();
}

/// Rows of y one AVX-512 matrix-vector pass sums: sixteen 16-float vectors,
/// so that a 256-row weight matrix streams from memory column after
/// column. Passes of 64 rows (four vectors, each column read in four
/// strided sweeps) made the Small controller step slower, not faster, in
/// place, though not in a loop over the same layers alone (bench/README.md).
inline constexpr std::ptrdiff_t kSgemvRows = 256;

namespace sgemv_kernels {

inline void portable(std::ptrdiff_t m, std::ptrdiff_t k, const float* a, std::ptrdiff_t lda, const float* x,
                     std::ptrdiff_t xs, float* y, float alpha) {
  for (std::ptrdiff_t i = 0; i < m; ++i)
    for (std::ptrdiff_t k0 = 0; k0 < k; k0 += kSgemmKc) {
      const std::ptrdiff_t kc = std::min(kSgemmKc, k - k0);
      float s = 0.0f;
      for (std::ptrdiff_t d = k0; d < k0 + kc; ++d) s = std::fma(a[d * lda + i], x[d * xs], s);
      y[i] = std::fma(alpha, s, y[i]);
    }
}

#if PIG_SIMD_X86
__attribute__((target("avx512f"))) inline void avx512(std::ptrdiff_t m, std::ptrdiff_t k, const float* a,
                                                      std::ptrdiff_t lda, const float* x, std::ptrdiff_t xs,
                                                      float* y, float alpha) {
  constexpr int V = static_cast<int>(kSgemvRows / 16);
  const __m512 al = _mm512_set1_ps(alpha);
  for (std::ptrdiff_t r0 = 0; r0 < m; r0 += kSgemvRows) {
    __mmask16 mask[V];
    for (int v = 0; v < V; ++v) mask[v] = simd_lanes16(m - r0 - 16 * v);
    for (std::ptrdiff_t k0 = 0; k0 < k; k0 += kSgemmKc) {
      const std::ptrdiff_t kc = std::min(kSgemmKc, k - k0);
      __m512 acc[V];
#pragma GCC unroll 16
      for (int v = 0; v < V; ++v) acc[v] = _mm512_setzero_ps();
      const float* col = a + k0 * lda + r0;
      for (std::ptrdiff_t d = 0; d < kc; ++d, col += lda) {
        const __m512 xd = _mm512_set1_ps(x[(k0 + d) * xs]);
#pragma GCC unroll 16
        for (int v = 0; v < V; ++v) acc[v] = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(mask[v], col + 16 * v), xd, acc[v]);
      }
#pragma GCC unroll 16
      for (int v = 0; v < V; ++v) {
        float* yv = y + r0 + 16 * v;
        _mm512_mask_storeu_ps(yv, mask[v], _mm512_fmadd_ps(al, acc[v], _mm512_maskz_loadu_ps(mask[v], yv)));
      }
    }
  }
}

/// The AVX2 pass: 32 rows as four 8-float vectors; the rows past the last
/// whole vector by std::fma, in the same order.
__attribute__((target("avx2,fma"))) inline void avx2(std::ptrdiff_t m, std::ptrdiff_t k, const float* a,
                                                     std::ptrdiff_t lda, const float* x, std::ptrdiff_t xs,
                                                     float* y, float alpha) {
  constexpr int V = 4;
  const __m256 al = _mm256_set1_ps(alpha);
  const std::ptrdiff_t whole = m / 8 * 8;
  for (std::ptrdiff_t r0 = 0; r0 < whole; r0 += 8 * V) {
    const int nv = static_cast<int>(std::min<std::ptrdiff_t>(V, (whole - r0) / 8));
    for (std::ptrdiff_t k0 = 0; k0 < k; k0 += kSgemmKc) {
      const std::ptrdiff_t kc = std::min(kSgemmKc, k - k0);
      __m256 acc[V] = {_mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps()};
      const float* col = a + k0 * lda + r0;
      if (nv == V) {
        for (std::ptrdiff_t d = 0; d < kc; ++d, col += lda) {
          const __m256 xd = _mm256_set1_ps(x[(k0 + d) * xs]);
#pragma GCC unroll 4
          for (int v = 0; v < V; ++v) acc[v] = _mm256_fmadd_ps(_mm256_loadu_ps(col + 8 * v), xd, acc[v]);
        }
      } else {
        for (std::ptrdiff_t d = 0; d < kc; ++d, col += lda) {
          const __m256 xd = _mm256_set1_ps(x[(k0 + d) * xs]);
          for (int v = 0; v < nv; ++v) acc[v] = _mm256_fmadd_ps(_mm256_loadu_ps(col + 8 * v), xd, acc[v]);
        }
      }
      for (int v = 0; v < nv; ++v) {
        float* yv = y + r0 + 8 * v;
        _mm256_storeu_ps(yv, _mm256_fmadd_ps(al, acc[v], _mm256_loadu_ps(yv)));
      }
    }
  }
  if (whole < m) portable(m - whole, k, a + whole, lda, x, xs, y + whole, alpha);
}
#endif

}  // namespace sgemv_kernels

PIG_KERNEL_FN void sgemv(std::ptrdiff_t m, std::ptrdiff_t k, const float* a, std::ptrdiff_t lda, const float* x,
                         std::ptrdiff_t xs, float* y, float alpha, SgemmKernel kernel) {
  PIG_CHECK(kernel == simd_best() || simd_available(kernel), "sgemv: this CPU lacks the requested kernel");
#if PIG_SIMD_X86
  if (kernel == SgemmKernel::Avx512) return sgemv_kernels::avx512(m, k, a, lda, x, xs, y, alpha);
  if (kernel == SgemmKernel::Avx2) return sgemv_kernels::avx2(m, k, a, lda, x, xs, y, alpha);
#endif
  sgemv_kernels::portable(m, k, a, lda, x, xs, y, alpha);
}

}  // namespace detail
}  // namespace pig
