// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// The per-pixel statistics of ChannelNorm, in one definition, and a form of
/// them for 16 channels that works on 16 pixels at once with the same floats.
///
/// The definition, for the C channels z of one pixel (one column of the
/// channels-last image seen as a C x P matrix):
///
///     mu = z.mean(),   var = (z - mu).square().mean(),   r = 1 / sqrt(var + eps)
///
/// with Eigen's sums and IEEE square root and division. ChannelNorm computes
/// exactly these (channel_mean, channel_var, inv_sigma below).
///
/// Why a second form. With 16 channels a column is one AVX-512 vector, so its
/// two sums are horizontal reductions, a chain of shuffles and adds per pixel.
/// Where the 16 channels of 16 pixels are at hand as 16 channel-major vectors
/// (the direct first-stage conv holds them so before it transposes them to
/// channels-last, k4s2_direct.hpp), the same sums are vertical adds, one per
/// pair of vectors, for 16 pixels at a time. At Small and batch 1 that takes
/// a large part of the first stage's norm off (BM_Conv/enc0_64x64x3-16/norm
/// against .../norm_unfused; docs/perf-log.md, "the first stage's norm
/// statistics from its conv").
///
/// The order. A vertical form gives the definition's floats only if it adds in
/// the order Eigen does, and Eigen sums a fixed 16-float column in an order set
/// by the packet size of the translation unit:
///
///     8- or 16-float packets (AVX, AVX-512 with DQ):
///         a_i = x_i + x_{i+8},  b_i = a_i + a_{i+4},  s = (b_0 + b_2) + (b_1 + b_3)
///     4-float packets (SSE):
///         q_i = (x_i + x_{i+4}) + (x_{i+8} + x_{i+12}),  s = (q_0 + q_2) + (q_1 + q_3)
///
/// Stats16 adds in the order of this translation unit's Eigen. That order,
/// and whether the compiler fuses a square into the first add of the second
/// sum, belong to Eigen and the compiler, so Stats16::exact() checks once, at
/// first use, that the two forms agree on a probe of 64 pixels of varied
/// magnitudes (sums in different orders differ in some last bits there);
/// callers take the vertical form only then. Stats16::run keeps every square
/// apart from the adds (no FMA), as Eigen's reduction computes them.

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "pig/kernels/simd.hpp"

namespace pig::nn::detail {

/// mu of one column of channels.
template <class Col>
inline typename Col::Scalar channel_mean(const Eigen::MatrixBase<Col>& z) {
  return z.mean();
}
/// The biased variance of one column of channels about its mean mu.
template <class Col>
inline typename Col::Scalar channel_var(const Eigen::MatrixBase<Col>& z, typename Col::Scalar mu) {
  return (z.array() - mu).square().mean();
}
/// 1 / sqrt(var + eps), IEEE: scalar on purpose, since Eigen's packet sqrt is
/// an approximation under its default EIGEN_FAST_MATH.
template <class S>
inline S inv_sigma(S var, S eps) {
  return S(1) / std::sqrt(var + eps);
}

/// The order Eigen sums a fixed 16-float column in (see the file comment).
/// kEigenSumTree16 and kEigenFma describe this translation unit's Eigen;
/// they are constexpr with internal linkage, as they may differ between units.
enum class SumTree16 { Halves, Quarters, Unknown };
#if defined(EIGEN_VECTORIZE_AVX512) && !defined(EIGEN_VECTORIZE_AVX512DQ)
constexpr SumTree16 kEigenSumTree16 = SumTree16::Unknown;  // four 4-float lanes, then horizontal adds
#elif defined(EIGEN_VECTORIZE_AVX)
constexpr SumTree16 kEigenSumTree16 = SumTree16::Halves;
#elif defined(EIGEN_VECTORIZE_SSE)
constexpr SumTree16 kEigenSumTree16 = SumTree16::Quarters;
#else
constexpr SumTree16 kEigenSumTree16 = SumTree16::Unknown;  // scalar sums, left to right
#endif
#ifdef EIGEN_VECTORIZE_FMA
constexpr bool kEigenFma = true;
#else
constexpr bool kEigenFma = false;
#endif

/// The statistics of 16 channels for 16 pixels from channel-major rows, for
/// translation units whose Eigen sums in order T (and has FMA or not): the
/// parameters keep units built with other vector flags on their own
/// instantiation, and their own probe.
template <SumTree16 T, bool Fma>
struct Stats16T {
  using Tree = SumTree16;
  static constexpr Tree tree = T;

  /// Whether run() gives channel_mean / channel_var / inv_sigma's floats in
  /// this build on this CPU: an AVX-512 CPU, a known order, and the probe
  /// agrees. Computed once (thread-safe static), allocation-free.
  static bool exact() {
    static const bool ok = probe();
    return ok;
  }

#if PIG_SIMD_X86
  /// mu[p] and r[p] = 1 / sqrt(var + eps) for pixels p = 0 .. 15, where
  /// rows[c * ld + p] is channel c of pixel p. Call only where exact().
  __attribute__((target("avx512f"))) static void run(const float* rows, std::ptrdiff_t ld, float eps, float* mu,
                                                     float* r) {
    __m512 v[16], sq[16];
    for (int c = 0; c < 16; ++c) v[c] = _mm512_loadu_ps(rows + c * ld);
    const __m512 n = _mm512_set1_ps(16.0f);
    const __m512 m = _mm512_div_ps(sum(v), n);
    for (int c = 0; c < 16; ++c) {
      const __m512 d = _mm512_sub_ps(v[c], m);
      sq[c] = _mm512_mul_ps(d, d);
      // An empty asm the square passes through: the compiler cannot see the
      // product behind it, so it cannot fuse it into the adds of sum().
      __asm__("" : "+v"(sq[c]));
    }
    const __m512 var = _mm512_div_ps(sum(sq), n);
    _mm512_storeu_ps(mu, m);
    // The masked square root with a full mask is the plain instruction; GCC's
    // unmasked intrinsic passes an undefined source that -Wuninitialized
    // reports in the tests' builds.
    const __m512 ve = _mm512_add_ps(var, _mm512_set1_ps(eps));
    _mm512_storeu_ps(r, _mm512_div_ps(_mm512_set1_ps(1.0f), _mm512_mask_sqrt_ps(ve, __mmask16(0xFFFF), ve)));
  }
#endif

 private:
#if PIG_SIMD_X86
  /// The 16 vectors summed lane by lane in this translation unit's order.
  __attribute__((target("avx512f"))) static __m512 sum(const __m512* x) {
    if constexpr (tree == Tree::Quarters) {
      __m512 q[4];
      for (int i = 0; i < 4; ++i) q[i] = _mm512_add_ps(_mm512_add_ps(x[i], x[i + 4]), _mm512_add_ps(x[i + 8], x[i + 12]));
      return _mm512_add_ps(_mm512_add_ps(q[0], q[2]), _mm512_add_ps(q[1], q[3]));
    } else {
      __m512 a[8], b[4];
      for (int i = 0; i < 8; ++i) a[i] = _mm512_add_ps(x[i], x[i + 8]);
      for (int i = 0; i < 4; ++i) b[i] = _mm512_add_ps(a[i], a[i + 4]);
      return _mm512_add_ps(_mm512_add_ps(b[0], b[2]), _mm512_add_ps(b[1], b[3]));
    }
  }
#endif

  static bool probe() {
#if PIG_SIMD_X86
    if (tree == Tree::Unknown || simd_best() != SimdKernel::Avx512) return false;
    constexpr int P = 64;
    constexpr float eps = 1e-3f;
    // Channel c of pixel p at hwc[p * 16 + c] (a column per pixel) and at
    // chw[c * P + p]; magnitudes from 1e-3 to 1e3 and offsets, so that sums
    // in another order round differently somewhere.
    alignas(64) float hwc[16 * P], chw[16 * P], mu[P], r[P];
    std::uint32_t s = 0x9e3779b9u;
    const float scale[5] = {1.0f, 3.7f, 1e-3f, 1e3f, 0.29f};
    for (int p = 0; p < P; ++p)
      for (int c = 0; c < 16; ++c) {
        s = s * 1664525u + 1013904223u;
        const float u = float(s >> 8) * (1.0f / 16777216.0f) - 0.5f;
        hwc[p * 16 + c] = chw[c * P + p] = u * scale[(p + c) % 5] + 0.1f * float(p % 7);
      }
    for (int p0 = 0; p0 < P; p0 += 16) run(chw + p0, P, eps, mu + p0, r + p0);
    const Eigen::Map<const Eigen::Matrix<float, 16, P>> z(hwc);
    for (int p = 0; p < P; ++p) {
      const float m = channel_mean(z.col(p));
      const float ri = inv_sigma(channel_var(z.col(p), m), eps);
      if (std::memcmp(&m, &mu[p], sizeof m) != 0 || std::memcmp(&ri, &r[p], sizeof ri) != 0) return false;
    }
    return true;
#else
    return false;
#endif
  }
};

/// Stats16 for this translation unit's Eigen.
using Stats16 = Stats16T<kEigenSumTree16, kEigenFma>;

}  // namespace pig::nn::detail
