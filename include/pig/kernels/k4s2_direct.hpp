// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// K4S2Direct<H, W, Cin, Cout>: the forward of a kernel-4, stride-2 float
/// convolution with few input channels (the image encoder's first stage: RGB
/// in, 16 or 32 channels out) computed without its im2col matrix, in
/// AVX-512, with the floats of Conv2D's im2col product.
///
/// Why. At Small the first stage's im2col product is W (16 x 48) times a
/// (48 x 1024) patch matrix. With 16 output channels an sgemm tile holds one
/// 16-row vector, so every broadcast of a patch value feeds one FMA and the
/// tile is bound by its loads, well below the rate of the 32-row tiles, and
/// the gather of the 196 KB patch matrix comes on top (docs/perf-log.md,
/// "the first stage without im2col"). Here the roles swap:
/// the vector lanes hold 16 neighbouring output pixels and the broadcasts are
/// kernel entries, so a 32-pixel x 8-channel tile loads two vectors and
/// broadcasts eight values for 16 FMAs.
///
/// How. The input is split once into its 4 Cin stride-2 phase planes
/// (row parity a, column parity b, channel c), each with a border of zeros:
///
///     plane[(a, b, c)][r + 1][s + 1] = x[2r + a, 2s + b, c]
///
/// Output pixel (i, j) reads input row 2i - 1 + kh, which is phase a = 1, 0,
/// 1, 0 at plane row i + d, d = -1, 0, 0, +1 for kh = 0 .. 3 (the same for
/// columns), so the patch entries of 16 consecutive output pixels j, for one
/// tap (kh, kw, c), are 16 consecutive floats of one plane row: one unaligned
/// load, and the patch matrix is never formed.
///
/// The sum. Each output is s = 0; s = fma(w[o, k], x_k, s) for k = (kh*4 +
/// kw)*Cin + c ascending, then y = fma(1, s, 0): exactly what sgemm computes
/// for Conv2D's product W * X_col with alpha = 1 and beta = 0 when K <= 256 is
/// one depth block (kernels/sgemm.hpp), so the two forms give the same floats
/// (tests/conv/test_conv_layers.cpp checks them bit for bit). The kernel is read from
/// Conv2D's packed form (PackedLhs: panels of 32 rows, depth-major).
///
/// The norm's statistics. With 16 output channels one output row's tile
/// holds every channel of its pixels, channel-major, before the transpose:
/// forward<true> also writes each pixel's channel mean and 1/sigma there
/// (Stats16, channel_stats.hpp), vertical adds in the order of Eigen's
/// reductions, for the ChannelNorm that follows (Conv2D::forward_direct_stats).

#include <cstddef>

#include "pig/core/config.hpp"
#include "pig/kernels/dispatch.hpp"
#include "pig/kernels/sgemm.hpp"
#include "pig/kernels/simd.hpp"
#include "pig/kernels/channel_stats.hpp"

namespace pig::nn::detail {

template <int H, int W, int Cin, int Cout>
struct K4S2Direct {
  static constexpr int Ho = H / 2, Wo = W / 2, P = Ho * Wo, K = 16 * Cin;
  using Geometry = pig::dispatch::K4S2DirectGeometry<H, W, Cin>;
  /// A plane row: Wo values and a zero on each side, padded to whole vectors.
  static constexpr int row_stride = Geometry::row_stride;
  static constexpr int plane_size = Geometry::plane_size;
  /// Scratch floats (the phase planes), aligned like Tensor storage.
  static constexpr int scratch_size = Geometry::scratch_size;
  /// The shapes this form covers (pig::dispatch::k4s2_direct_applies: output
  /// rows of whole 16-pixel vectors, channels in groups of 16, one depth block
  /// of the sum, an x86 build).
  static constexpr bool applies = pig::dispatch::k4s2_direct_applies(H, W, Cin, Cout);

  /// Whether forward() runs on this CPU (AVX-512 only; elsewhere Conv2D keeps im2col).
  static bool available() { return applies && pig::dispatch::direct_runs(); }
  /// Whether forward() can also write the per-pixel statistics of the
  /// output's channels with ChannelNorm's floats (channel_stats.hpp): 16
  /// output channels, where one output row's channel-major tile holds all of
  /// them, and Stats16 exact here.
  static constexpr bool stats_applies = pig::dispatch::k4s2_direct_stats_applies(H, W, Cin, Cout);
  static bool stats_available() { return stats_applies && pig::dispatch::direct_stats_run<Stats16>(); }

#if PIG_SIMD_X86
  /// y (P x Cout channels-last, one image) = conv(x - shift) (x: H x W x Cin,
  /// one image; x - shift is the float subtraction, so shift = 0 is x itself),
  /// the kernel from its PackedLhs form kp; scratch: scratch_size floats,
  /// 64-byte aligned. Call only where available(). With Stats (only where
  /// stats_available()), also mu[p] = channel_mean and rstd[p] =
  /// inv_sigma(channel_var, eps) of output pixel p's channels (P floats each).
  template <bool Stats = false>
  __attribute__((target("avx512f"))) static void forward(const float* x, float shift, const float* kp,
                                                         float* scratch, float* y, float* mu = nullptr,
                                                         float* rstd = nullptr, float eps = 0.0f) {
    static_assert(applies, "K4S2Direct: this shape takes Conv2D's im2col form");
    split_planes(x, shift, scratch);
    // Tap kh (or kw) -> input phase and plane-row (column) offset + 1.
    constexpr int phase[4] = {1, 0, 1, 0}, offset[4] = {0, 1, 1, 2};
    alignas(64) float rows[16][Wo];  // one output row of 16 channels, channel-major
    const __m512 one = _mm512_set1_ps(1.0f), zero = _mm512_setzero_ps();
    constexpr std::ptrdiff_t mr = pig::detail::kSgemmMr;  // rows of a packed kernel panel
    for (int i = 0; i < Ho; ++i) {
      for (int g = 0; g < Cout; g += 16) {
        for (int h = 0; h < 16; h += 8) {
          const int c0 = g + h;
          const float* wpanel = kp + c0 / mr * mr * K + c0 % mr;
          for (int v0 = 0; v0 < Wo; v0 += 32) {
            // Up to two 16-pixel vectors (Wo % 32 == 16 leaves one) by 8 channels.
            const int nv = Wo - v0 >= 32 ? 2 : 1;
            __m512 acc[2][8];
            for (int v = 0; v < 2; ++v)
              for (int j = 0; j < 8; ++j) acc[v][j] = _mm512_setzero_ps();
            for (int kh = 0; kh < 4; ++kh)
              for (int kw = 0; kw < 4; ++kw)
                for (int c = 0; c < Cin; ++c) {
                  const int k = (kh * 4 + kw) * Cin + c;
                  const float* src = scratch + std::ptrdiff_t((phase[kh] * 2 + phase[kw]) * Cin + c) * plane_size +
                                     (i + offset[kh]) * row_stride + offset[kw] + v0;
                  const __m512 a0 = _mm512_loadu_ps(src);
                  const __m512 a1 = nv == 2 ? _mm512_loadu_ps(src + 16) : zero;
                  const float* wk = wpanel + k * mr;
#pragma GCC unroll 8
                  for (int j = 0; j < 8; ++j) {
                    const __m512 b = _mm512_set1_ps(wk[j]);
                    acc[0][j] = _mm512_fmadd_ps(b, a0, acc[0][j]);
                    acc[1][j] = _mm512_fmadd_ps(b, a1, acc[1][j]);
                  }
                }
            for (int v = 0; v < nv; ++v)
              for (int j = 0; j < 8; ++j)
                _mm512_store_ps(&rows[h + j][v0 + 16 * v], _mm512_fmadd_ps(one, acc[v][j], zero));
          }
        }
        if constexpr (Stats) {
          static_assert(stats_applies, "K4S2Direct: the statistics need all channels in one 16-row tile");
          for (int p0 = 0; p0 < Wo; p0 += 16) Stats16::run(&rows[0][p0], Wo, eps, mu + i * Wo + p0, rstd + i * Wo + p0);
        }
        // Channel-major row -> channels-last output, 16 pixels at a time.
        for (int p0 = 0; p0 < Wo; p0 += 16) {
          __m512 r[16];
          for (int c = 0; c < 16; ++c) r[c] = _mm512_load_ps(&rows[c][p0]);
          transpose16(r);
          float* dst = y + (std::ptrdiff_t(i) * Wo + p0) * Cout + g;
          for (int p = 0; p < 16; ++p) _mm512_storeu_ps(dst + std::ptrdiff_t(p) * Cout, r[p]);
        }
      }
    }
  }

 private:
  /// The phase planes of x - shift, borders zeroed (the scratch is shared
  /// with the im2col form, which may have written them).
  __attribute__((target("avx512f"))) static void split_planes(const float* x, float shift, float* planes) {
    for (int q = 0; q < 4 * Cin; ++q) {
      float* p = planes + std::ptrdiff_t(q) * plane_size;
      for (int s = 0; s < row_stride; ++s) p[s] = p[(Ho + 1) * row_stride + s] = 0.0f;
      for (int r = 1; r <= Ho; ++r) p[r * row_stride] = p[r * row_stride + Wo + 1] = 0.0f;
    }
    // Input row r is phase a = r % 2 at plane row r / 2 + 1. Its pixels are
    // W*Cin floats; plane (b, c) takes every (2 Cin)-th from offset b*Cin + c.
    // A 16-value slice of one plane row spans 32 Cin input floats (2 Cin
    // vectors), gathered with in-register permutes.
    // span = 2 Cin is both the input vectors per 16 outputs and the number
    // of (b, c) planes each input row feeds.
    constexpr int span = 2 * Cin;
    __m512i idx[span];
    __mmask16 part[span][span / 2];
    for (int o = 0; o < span; ++o) {
      alignas(64) int id[16];
      unsigned m[span / 2] = {};
      for (int t = 0; t < 16; ++t) {
        const int e = o + span * t;
        id[t] = e & 31;
        m[e / 32] |= 1u << t;
      }
      idx[o] = _mm512_load_si512(id);
      for (int q = 0; q < span / 2; ++q) part[o][q] = static_cast<__mmask16>(m[q]);
    }
    const __m512 sh = _mm512_set1_ps(shift);
    for (int r = 0; r < H; ++r) {
      const float* row = x + std::ptrdiff_t(r) * W * Cin;
      float* prow = planes + std::ptrdiff_t((r % 2) * 2 * Cin) * plane_size + (r / 2 + 1) * row_stride + 1;
      for (int s0 = 0; s0 < Wo; s0 += 16) {
        __m512 v[span];
        for (int m = 0; m < span; ++m) v[m] = _mm512_loadu_ps(row + std::ptrdiff_t(s0) * span + 16 * m);
        for (int o = 0; o < span; ++o) {
          __m512 out = _mm512_setzero_ps();
          for (int q = 0; q < span / 2; ++q)
            out = _mm512_mask_mov_ps(out, part[o][q], _mm512_permutex2var_ps(v[2 * q], idx[o], v[2 * q + 1]));
          // o = b*Cin + c is plane ((r%2)*2 + b)*Cin + c, i.e. o planes past prow's.
          _mm512_storeu_ps(prow + std::ptrdiff_t(o) * plane_size + s0, _mm512_sub_ps(out, sh));
        }
      }
    }
  }

  /// r[c] (16 lanes) -> r[p] holding lane p of every r[c]: a 16 x 16 transpose.
  /// The masked forms with a full mask are the plain instructions; GCC's
  /// unmasked intrinsics pass an undefined source that -Wuninitialized
  /// reports where the tests build without optimisation of it. Always
  /// inlined: called from both forms of forward(), GCC would otherwise make
  /// it a call that copies r through memory, a visible share of the conv's
  /// time at Small (docs/perf-log.md, "the first stage's norm statistics
  /// from its conv").
  __attribute__((target("avx512f"), always_inline)) static inline void transpose16(__m512 r[16]) {
    constexpr __mmask16 all = 0xFFFF;
    constexpr __mmask8 all8 = 0xFF;
    __m512 t[16];
    for (int i = 0; i < 16; i += 2) {
      t[i] = _mm512_mask_unpacklo_ps(r[i], all, r[i], r[i + 1]);
      t[i + 1] = _mm512_mask_unpackhi_ps(r[i], all, r[i], r[i + 1]);
    }
    for (int i = 0; i < 16; i += 4) {
      const __m512d a = _mm512_castps_pd(t[i]), b = _mm512_castps_pd(t[i + 1]);
      const __m512d c = _mm512_castps_pd(t[i + 2]), d = _mm512_castps_pd(t[i + 3]);
      r[i] = _mm512_castpd_ps(_mm512_mask_unpacklo_pd(a, all8, a, c));
      r[i + 1] = _mm512_castpd_ps(_mm512_mask_unpackhi_pd(a, all8, a, c));
      r[i + 2] = _mm512_castpd_ps(_mm512_mask_unpacklo_pd(b, all8, b, d));
      r[i + 3] = _mm512_castpd_ps(_mm512_mask_unpackhi_pd(b, all8, b, d));
    }
    // Now r[4q + m] holds, in 128-bit lane L, row 4q.. 4q+3's entries of column 4L + m.
    for (int i = 0; i < 4; ++i) {
      const __m512 a = r[i], b = r[4 + i], c = r[8 + i], d = r[12 + i];
      const __m512 ab0 = _mm512_mask_shuffle_f32x4(a, all, a, b, 0x88);
      const __m512 ab1 = _mm512_mask_shuffle_f32x4(a, all, a, b, 0xdd);
      const __m512 cd0 = _mm512_mask_shuffle_f32x4(c, all, c, d, 0x88);
      const __m512 cd1 = _mm512_mask_shuffle_f32x4(c, all, c, d, 0xdd);
      t[i] = _mm512_mask_shuffle_f32x4(ab0, all, ab0, cd0, 0x88);
      t[8 + i] = _mm512_mask_shuffle_f32x4(ab0, all, ab0, cd0, 0xdd);
      t[4 + i] = _mm512_mask_shuffle_f32x4(ab1, all, ab1, cd1, 0x88);
      t[12 + i] = _mm512_mask_shuffle_f32x4(ab1, all, ab1, cd1, 0xdd);
    }
    for (int i = 0; i < 16; ++i) r[i] = t[i];
  }
#endif
};

}  // namespace pig::nn::detail
