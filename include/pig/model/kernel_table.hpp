// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// kernel_table<Cfg>(): the dispatch table (kernels/dispatch.hpp) read out
/// for one preset on the machine at hand, the rows `pig status --kernels`
/// prints. For the image encoder's and decoder's stages at the training
/// batch (B*T images) and the encoder's at batch 1 (acting, also its Bf16Conv
/// form), and for the GEMMs of the dense layers (the RSSM's at the training
/// step's B columns and at 1, the decoder's linear at B*T, the actor's at the
/// imagination starts and at 1): the form chosen at compile time, the
/// condition that chose it, and what runs on this CPU.
///
/// The conv rows ask each stage's own layer type for its entry
/// (Conv2D::Dispatch<B>, ConvTranspose2D::Dispatch<B>), so they are what the
/// layers do; tests/kernels/test_dispatch.cpp checks the entries against the
/// layers' behaviour.

#include <cstdio>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "pig/kernels/dispatch.hpp"
#include "pig/model/config.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/nn/bf16_encoder.hpp"

namespace pig::model {

/// One row of the table: a layer's call at one batch.
struct KernelRow {
  std::string layer;  ///< e.g. "encoder.0 conv", "rssm.gru fwd (h)"
  std::string shape;  ///< "64x64x3 -> 32x32x16", or a GEMM's "M=768 N=16 K=256"
  int batch = 0;      ///< images (convs) or columns (GEMMs) per call
  std::string form;   ///< dispatch::form_name of the compile-time choice
  std::string why;    ///< the condition that decided it
  std::string runs;   ///< on this CPU: "yes", or "falls back to X: reason"
};

/// The table for one preset: the CPU line and the rows.
struct KernelTable {
  std::string preset;
  std::string cpu;
  std::vector<KernelRow> rows;
};

namespace detail {

inline const char* simd_name(SimdKernel k) {
  return k == SimdKernel::Avx512 ? "avx512" : k == SimdKernel::Avx2 ? "avx2" : "portable";
}

/// "HxWxC".
inline std::string hwc(int h, int w, int c) {
  return std::to_string(h) + "x" + std::to_string(w) + "x" + std::to_string(c);
}

/// The row of a kernel-4, stride-2 layer L at batch B, from its table entry.
template <class L, int B, bool Transpose>
KernelRow conv_row(std::string layer, int h, int w) {
  using D = typename L::template Dispatch<B>;
  KernelRow r;
  r.layer = std::move(layer);
  r.shape = Transpose ? hwc(h, w, L::in_channels) + " -> " + hwc(2 * h, 2 * w, L::out_channels)
                      : hwc(h, w, L::in_channels) + " -> " + hwc(h / 2, w / 2, L::out_channels);
  r.batch = B;
  r.form = dispatch::form_name(D::form);
  r.why = D::why();
  if (*D::why_direct() != '\0') r.why += std::string("; ") + D::why_direct();
  const dispatch::ConvForm runs = D::runs();
  if (runs != D::form) {
    r.runs = std::string("falls back to ") + dispatch::form_name(runs) + ": " + D::fallback_why();
  } else if (D::direct_stats && !D::template stats_run<nn::detail::Stats16>()) {
    r.runs = "yes, but the norm computes its statistics: Stats16 not exact in this build";
  } else {
    r.runs = D::direct_stats ? "yes, with the norm's statistics" : "yes";
  }
  return r;
}

/// The rows of the GEMMs of a Dense(In -> Out) layer called on N columns:
/// forward y = W x, and with `backward` dx = W^T dy and dW = dy x^T
/// (nn/dense.hpp; the GRU's two products read W's column blocks the same way).
template <class S>
void dense_rows(std::vector<KernelRow>& rows, const std::string& layer, int in, int out, int n, bool backward) {
  const auto add = [&](const std::string& what, int m, int cols, int k, bool gemv_ok) {
    KernelRow r;
    r.layer = layer + " " + what;
    r.shape = "M=" + std::to_string(m) + " N=" + std::to_string(cols) + " K=" + std::to_string(k);
    r.batch = n;
    const dispatch::GemmForm f = dispatch::gemm_form<S>(m, cols, k, gemv_ok);
    r.form = dispatch::form_name(f);
    r.why = dispatch::gemm_why<S>(m, cols, k, gemv_ok);
    r.runs = f == dispatch::GemmForm::Sgemv || f == dispatch::GemmForm::Sgemm
                 ? std::string("yes, ") + simd_name(dispatch::simd_kernel()) + " kernel"
                 : std::string("yes (Eigen)");
    rows.push_back(std::move(r));
  };
  // W is a column-major map, x a map: the forward is sgemv at one column.
  add("fwd", out, n, in, true);
  if (backward) {
    // W^T is row-major: Eigen's matrix-vector product at one column.
    add("dx", in, n, out, false);
    add("dW", out, in, n, false);
  }
}

}  // namespace detail

/// The CPU line: which SimdKernel simd_best() picks, whether AVX512_BF16 is
/// there, and whether the direct conv and its fused statistics run.
inline std::string kernel_cpu_line() {
  const bool bf16 = dispatch::bf16_dot_kernel() == nn::Bf16DotKernel::Avx512Bf16;
  std::string s = std::string("simd_best ") + detail::simd_name(dispatch::simd_kernel()) +
                  " (sgemm, sgemv, Bf16Matrix); AVX512_BF16 " + (bf16 ? "yes" : "no") + " (bf16 dot " +
                  (bf16 ? "avx512bf16" : "portable: the same bits, much slower") + "); direct conv " +
                  (dispatch::direct_runs() ? "yes" : "no (needs AVX-512F)") + "; fused norm statistics " +
                  (dispatch::direct_stats_run<nn::detail::Stats16>() ? "yes" : "no");
  return s;
}

/// The table of preset Cfg with pixel observations on this machine.
template <class Cfg>
KernelTable kernel_table(const char* preset_name) {
  using S = typename Cfg::Scalar;
  using Codec = ImageCodec<Cfg, Dims<Cfg>::feat>;
  using Enc = typename Codec::Enc;
  using Dec = typename Codec::Dec;
  constexpr int BT = Dims<Cfg>::steps;
  KernelTable t;
  t.preset = preset_name;
  t.cpu = kernel_cpu_line();
  auto& rows = t.rows;

  nn::detail::static_for<0, Enc::num_stages>([&](auto i_) {
    constexpr int I = decltype(i_)::value;
    using St = typename Enc::template Stage<I>;
    const std::string name = "encoder." + std::to_string(I) + " conv";
    rows.push_back(detail::conv_row<typename St::Conv, BT, false>(name, St::size, St::size));
    rows.push_back(detail::conv_row<typename St::Conv, 1, false>(name, St::size, St::size));
  });
  if constexpr (std::is_same_v<S, float>) {
    using Bf = nn::Bf16ConvEncoder<Enc>;
    const bool fast = dispatch::bf16_dot_kernel() == nn::Bf16DotKernel::Avx512Bf16;
    nn::detail::static_for<0, Enc::num_stages>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      using St = typename Enc::template Stage<I>;
      using C = typename Bf::template Choice<I>;
      KernelRow r;
      r.layer = "encoder." + std::to_string(I) + " conv (Bf16Conv)";
      r.shape = detail::hwc(St::size, St::size, St::Conv::in_channels) + " -> " +
                detail::hwc(St::size / 2, St::size / 2, St::Conv::out_channels);
      r.batch = 1;
      r.form = std::string("bf16 ") + (C::winograd ? "winograd" : "im2col");
      r.why = std::string("the float encoder's form at batch 1: ") + C::why();
      r.runs = fast ? "yes, avx512bf16" : "portable bf16 dot: no AVX512_BF16 (the same bits, much slower)";
      rows.push_back(std::move(r));
    });
  }
  nn::detail::static_for<0, Dec::num_stages>([&](auto i_) {
    constexpr int I = decltype(i_)::value;
    using St = typename Dec::template Stage<I>;
    rows.push_back(detail::conv_row<typename St::Conv, BT, true>("decoder." + std::to_string(I) + " convT",
                                                                  St::size, St::size));
  });

  constexpr int D = Cfg::deter, Hd = Cfg::hidden, SK = Dims<Cfg>::stoch_size, A = Cfg::action;
  constexpr int E = Enc::out_size, F = Dims<Cfg>::feat;
  // The training step's columns (forward and backward), then acting's one (forward).
  const int step_cols[2] = {Cfg::batch, 1};
  for (int j = 0; j < 2; ++j) {
    const int n = step_cols[j];
    const bool train = j == 0;
    detail::dense_rows<S>(rows, "rssm.img_in", SK + A, Hd, n, train);
    detail::dense_rows<S>(rows, "rssm.gru (h)", D, 3 * D, n, train);
    detail::dense_rows<S>(rows, "rssm.gru (x)", Hd, 3 * D, n, train);
    if (train) {
      detail::dense_rows<S>(rows, "rssm.img_out", D, Hd, n, true);
      detail::dense_rows<S>(rows, "rssm.img_stats", Hd, SK, n, true);
    }
    detail::dense_rows<S>(rows, "rssm.obs_out", D + E, Hd, n, train);
    detail::dense_rows<S>(rows, "rssm.obs_stats", Hd, SK, n, train);
  }
  detail::dense_rows<S>(rows, "decoder.linear", F, Dec::Linear::out_size, BT, true);
  // The actor: imagination's starts (forward and backward), then acting's one column.
  const int actor_cols[2] = {Cfg::imag_starts, 1};
  for (int j = 0; j < 2; ++j) {
    const int n = actor_cols[j];
    const bool train = j == 0;
    for (int l = 0; l < Cfg::head_layers; ++l)
      detail::dense_rows<S>(rows, "actor." + std::to_string(l), l == 0 ? F : Cfg::units, Cfg::units, n, train);
    detail::dense_rows<S>(rows, "actor.out", Cfg::units, 2 * A, n, train);
  }
  return t;
}

}  // namespace pig::model
