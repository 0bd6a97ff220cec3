// SPDX-License-Identifier: MIT
#pragma once
// Naive-loop references for the conv tests, written from the definitions (not
// from the GEMM formulation): TF/JAX SAME convolution with the padding derived
// from the general formula, JAX conv_transpose as "dilate, pad, correlate",
// and LayerNorm over channels. Everything in double on std::vector.

#include <algorithm>
#include <cmath>
#include <vector>

#include "pig/core/rng.hpp"

namespace pig::test {

/// SAME convolution, stride s, kernel k, channels-last image x (H, W, Cin).
/// w(o, kh, kw, c) gives the kernel. Padding: total = max((out-1)*s + k - in, 0),
/// half (rounded down) before, the rest after (TF's rule).
template <class WFn>
std::vector<double> ref_conv_same(const double* x, int H, int W, int Cin, int Cout, int k, int s, WFn w) {
  const int Ho = (H + s - 1) / s, Wo = (W + s - 1) / s;
  const int pt = std::max((Ho - 1) * s + k - H, 0) / 2, pl = std::max((Wo - 1) * s + k - W, 0) / 2;
  std::vector<double> y(static_cast<std::size_t>(Ho) * Wo * Cout, 0.0);
  for (int i = 0; i < Ho; ++i)
    for (int j = 0; j < Wo; ++j)
      for (int o = 0; o < Cout; ++o) {
        double acc = 0;
        for (int kh = 0; kh < k; ++kh)
          for (int kw = 0; kw < k; ++kw) {
            const int h = i * s - pt + kh, ww = j * s - pl + kw;
            if (h < 0 || h >= H || ww < 0 || ww >= W) continue;
            for (int c = 0; c < Cin; ++c) acc += w(o, kh, kw, c) * x[(h * W + ww) * Cin + c];
          }
        y[(i * Wo + j) * Cout + o] = acc;
      }
  return y;
}

/// jax.lax.conv_transpose(x, kernel, (s, s), 'SAME') with transpose_kernel=False:
/// dilate x by s, pad each spatial axis by (pad_a, pad_b) from JAX's
/// _conv_transpose_padding, then a stride-1 correlation with kj(kh, kw, c, o).
template <class KFn>
std::vector<double> ref_conv_transpose_jax(const double* x, int H, int W, int Cin, int Cout, int k, int s, KFn kj,
                                           const double* bias) {
  const int pad_len = k + s - 2;
  const int pad_a = s > k - 1 ? k - 1 : (pad_len + 1) / 2;
  const int Hp = (H - 1) * s + 1 + pad_len, Wp = (W - 1) * s + 1 + pad_len;
  const int Ho = Hp - k + 1, Wo = Wp - k + 1;
  auto xp = [&](int t, int u, int c) {
    const int a = t - pad_a, b = u - pad_a;
    if (a < 0 || b < 0 || a % s != 0 || b % s != 0 || a / s >= H || b / s >= W) return 0.0;
    return x[((a / s) * W + b / s) * Cin + c];
  };
  std::vector<double> y(static_cast<std::size_t>(Ho) * Wo * Cout, 0.0);
  for (int i = 0; i < Ho; ++i)
    for (int j = 0; j < Wo; ++j)
      for (int o = 0; o < Cout; ++o) {
        double acc = bias ? bias[o] : 0.0;
        for (int kh = 0; kh < k; ++kh)
          for (int kw = 0; kw < k; ++kw)
            for (int c = 0; c < Cin; ++c) acc += xp(i + kh, j + kw, c) * kj(kh, kw, c, o);
        y[(i * Wo + j) * Cout + o] = acc;
      }
  return y;
}

/// LayerNorm over the C channels of each of the n pixels (eps 1e-3, biased
/// variance), scale/bias per channel, then SiLU if silu. In place.
inline void ref_channel_norm(std::vector<double>& v, int C, const double* scale, const double* bias, bool silu) {
  const std::size_t n = v.size() / C;
  for (std::size_t p = 0; p < n; ++p) {
    double* z = v.data() + p * C;
    double mu = 0, var = 0;
    for (int c = 0; c < C; ++c) mu += z[c];
    mu /= C;
    for (int c = 0; c < C; ++c) var += (z[c] - mu) * (z[c] - mu);
    var /= C;
    for (int c = 0; c < C; ++c) {
      const double u = scale[c] * (z[c] - mu) / std::sqrt(var + 1e-3) + bias[c];
      z[c] = silu ? u / (1 + std::exp(-u)) : u;
    }
  }
}

template <class T>
void fill_uniform(T* p, int n, Rng& rng, double lo = -1, double hi = 1) {
  for (int i = 0; i < n; ++i) p[i] = static_cast<T>(rng.uniform(lo, hi));
}

}  // namespace pig::test
