// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// The dispatch table: for each layer kind and shape, which form of pig's
/// hand-written kernels runs, and why. Every choice among the kernels of this
/// folder is made here and nowhere else; the layers (nn/conv2d.hpp,
/// nn/conv_transpose2d.hpp, nn/image_encoder.hpp, nn/bf16_encoder.hpp,
/// nn/bf16_layers.hpp), gemm() and PackedLhs (kernels/gemm.hpp) and the
/// kernels' own shape constants (K4S2Direct::applies, WinogradK4S2::pays)
/// are defined from it.
///
/// Two parts:
///
///     compile time   the form a shape and batch take: K4S2Choice (im2col,
///                    Winograd F(2x2, 2x2) or the direct first-stage conv, and
///                    whether the direct form hands the norm its statistics),
///                    gemm_form (sgemv, Eigen's lazy product, or the blocked
///                    sgemm / GEBP kernel). constexpr: no cost in the hot path.
///     run time       what the CPU allows: the direct form needs AVX-512F
///                    (else im2col runs, with the same floats), its statistics
///                    also Stats16::exact(); sgemm, sgemv and Bf16Matrix run
///                    simd_best(), the bf16 dot product bf16_dot_best().
///
/// Each choice carries a `why`: the condition that decided it, as a string
/// for `pig status --kernels` (model/kernel_table.hpp lists a preset's rows).
/// No choice changes a float but Winograd against im2col: sgemm's kernels and
/// the direct form give the same bits (kernels/sgemm.hpp, k4s2_direct.hpp),
/// and the bf16 kernels too (kernels/bf16_dot.hpp, bf16_matrix.hpp).

#include <Eigen/Core>
#include <type_traits>

#include "pig/kernels/bf16_dot.hpp"
#include "pig/kernels/channel_stats.hpp"
#include "pig/kernels/sgemm.hpp"
#include "pig/kernels/simd.hpp"

namespace pig {

namespace nn {
/// How a kernel-4, stride-2 layer does its arithmetic: Auto picks per layer
/// shape and batch (the table below); the others force one form (tests
/// compare the two).
enum class ConvAlgo { Auto, Im2col, Winograd };
}  // namespace nn

namespace dispatch {

// ---------------------------------------------------------------------------
// GEMM (kernels/gemm.hpp)

/// Below this many multiply-adds a coefficient-based (lazy) product beats
/// packing; Eigen uses a similar cut-off (EIGEN_GEMM_TO_COEFFBASED_THRESHOLD).
inline constexpr long kLazyProductMacs = 20 * 20 * 20;

/// The form gemm() runs for C (M x N) = A (M x K) * B (K x N).
enum class GemmForm {
  Sgemv,    ///< float matrix-vector on sgemv's sum (kernels/sgemm.hpp)
  Lazy,     ///< Eigen's allocation-free matrix-vector or coefficient-based product
  Sgemm,    ///< float, pig's blocked sgemm kernel (kernels/sgemm.hpp)
  EigenGebp ///< double, Eigen's GEBP kernel with pig's blocking (kernels/gemm.hpp)
};

/// Whether gemm's operand types qualify for sgemv: one column, A
/// column-major, and A, B, C with direct access and C and A with unit inner
/// strides known at compile time (maps, columns, blocks). Other
/// matrix-vector products stay on Eigen's.
template <class DC, class DA, class DB>
inline constexpr bool gemv_operands =
    std::is_same_v<typename DC::Scalar, float> && DC::ColsAtCompileTime == 1 && !DA::IsRowMajor &&
    static_cast<int>(Eigen::internal::traits<DA>::Flags & Eigen::DirectAccessBit) != 0 &&
    static_cast<int>(Eigen::internal::traits<DB>::Flags & Eigen::DirectAccessBit) != 0 &&
    static_cast<int>(Eigen::internal::traits<DC>::Flags & Eigen::DirectAccessBit) != 0 &&
    DA::InnerStrideAtCompileTime == 1 && DC::InnerStrideAtCompileTime == 1;

/// Whether an (M x K) * (K x N) product is packed and blocked: everything but
/// matrix-vector products and those of at most kLazyProductMacs. PackedLhs
/// packs its A exactly for these.
constexpr bool gemm_blocked(long m, long n, long k) { return !(n == 1 || m == 1 || m * n * k <= kLazyProductMacs); }

/// gemm()'s form for scalar S and shape (M, N, K); `gemv_ok`: the operands
/// satisfy gemv_operands.
template <class S>
constexpr GemmForm gemm_form(long m, long n, long k, bool gemv_ok) {
  if (std::is_same_v<S, float> && n == 1 && gemv_ok) return GemmForm::Sgemv;
  if (!gemm_blocked(m, n, k)) return GemmForm::Lazy;
  return std::is_same_v<S, float> ? GemmForm::Sgemm : GemmForm::EigenGebp;
}

/// The condition that decided gemm_form.
template <class S>
constexpr const char* gemm_why(long m, long n, long k, bool gemv_ok) {
  switch (gemm_form<S>(m, n, k, gemv_ok)) {
    case GemmForm::Sgemv:
      return "one column, float, A column-major in place: sgemv, sgemm's sum without packing";
    case GemmForm::Lazy:
      if (n == 1 || m == 1) return "matrix-vector with a row-major A (or one row): Eigen's fixed-size product";
      return "M*N*K <= 8000 (kLazyProductMacs): packing costs more than it saves";
    case GemmForm::Sgemm:
      return "M*N*K > 8000, float: blocked sgemm, one sum on every CPU";
    case GemmForm::EigenGebp:
      return "M*N*K > 8000, double: Eigen's GEBP kernel on pig's fixed blocking";
  }
  return "";
}

/// The micro-kernel sgemm, sgemv and Bf16Matrix run on this CPU: the
/// fastest it has (each gives the same bits, kernels/simd.hpp).
inline SimdKernel simd_kernel() { return simd_best(); }

/// The bf16 dot-product kernel of the Bf16Conv encoder on this CPU:
/// VDPBF16PS where AVX512_BF16 is there, else the portable form, with the
/// same bits and much slower (kernels/bf16_dot.hpp).
inline nn::Bf16DotKernel bf16_dot_kernel() { return nn::detail::bf16_dot_best(); }

// ---------------------------------------------------------------------------
// Kernel-4, stride-2 convolutions (nn/conv2d.hpp, nn/conv_transpose2d.hpp)

/// The layer kinds that take a kernel-4, stride-2 form.
enum class ConvKind { Conv2D, ConvTranspose2D };
/// The arithmetic form of one call: im2col + GEMM, Winograd F(2x2, 2x2)
/// (kernels/winograd_k4s2.hpp), or the direct first-stage forward
/// (kernels/k4s2_direct.hpp: im2col's floats without the patch matrix).
enum class ConvForm { Im2col, Winograd, Direct };

inline constexpr const char* form_name(ConvForm f) {
  return f == ConvForm::Winograd ? "winograd" : f == ConvForm::Direct ? "direct" : "im2col";
}
inline constexpr const char* form_name(GemmForm f) {
  return f == GemmForm::Sgemv ? "sgemv" : f == GemmForm::Lazy ? "eigen-lazy" : f == GemmForm::Sgemm ? "sgemm" : "eigen-gebp";
}

/// Target size of one im2col block: about half of a 1 MiB L2, so the patch
/// matrix and the GEMM's packed panels stay in cache together.
inline constexpr int kPatchBytes = 512 * 1024;

/// Images per batch block for a scratch of `per_image` scalars per image.
template <class S>
constexpr int block_images(int per_image, int batch) {
  const int n = kPatchBytes / (per_image * static_cast<int>(sizeof(S)));
  return n < 1 ? 1 : (n > batch ? batch : n);
}

/// Winograd's least image-side channels: with 3 the point GEMMs are 12 deep,
/// and a prototype on 64x64x3 -> 16 gained little (forward, at times it
/// lost; backward too): not worth a second form of the encoder's first and
/// the decoder's last stage (kernels/winograd_k4s2.hpp).
inline constexpr int kWinogradMinChannels = 8;

/// Conv2D's least tile count (over a call's whole batch) for the Winograd
/// form: 4, the encoder's 8x8x64 -> 128 stage at batch 1. The deployed
/// policy's batch-1 callers pack its kernels once per parameter change, not
/// per call (the agents' act() once per update, the trainer's evaluation once
/// per evaluation, deploy::Controller once per load), and there the Winograd
/// form is faster at 16 tiles and at 4 (BM_Conv/enc{2,3}_.../forward1_packed;
/// docs/perf-log.md, "kernels packed once"). A caller that packs on every
/// call (Policy::act, Scaffolder's exploration policy) pays the kernel
/// transform each time, which at 4 tiles makes the form slower than im2col.
inline constexpr int kConv2DWinogradMinTiles = 4;

/// ConvTranspose2D's least tile count for the Winograd form: 64. Below it the
/// transposed kernel, read with a stride, makes the form slower (several
/// times slower than im2col on the decoder's 4x4x128 -> 64 stage at batch 1:
/// docs/perf-log.md, "Winograd convolutions").
inline constexpr int kConvTransposeWinogradMinTiles = 64;

/// Whether Winograd F(2x2, 2x2) covers a kernel-4, stride-2 convolution on an
/// (h, w) image: 2x2 output tiles need even output sizes.
constexpr bool winograd_applicable(int h, int w) { return h % 4 == 0 && w % 4 == 0 && h >= 4 && w >= 4; }

/// Whether Auto takes the Winograd form of that convolution with c image
/// channels over `tiles` output tiles per call: the kernel is transformed
/// (and packed) once per call, so below some tile count the im2col product is
/// faster; where that is depends on the layer (the MinTiles constants above;
/// bench/README.md, BM_Conv).
constexpr bool winograd_pays(int h, int w, int c, int tiles, int min_tiles) {
  return winograd_applicable(h, w) && c >= kWinogradMinChannels && tiles >= min_tiles;
}

/// The phase-plane geometry of the direct form (kernels/k4s2_direct.hpp) on
/// an (H, W, Cin) image: a plane row holds W/2 values and a zero on each
/// side, padded to whole 16-float vectors; 4 Cin planes of H/2 + 2 rows.
template <int H, int W, int Cin>
struct K4S2DirectGeometry {
  static constexpr int row_stride = (W / 2 + 2 + 15) / 16 * 16;
  static constexpr int plane_size = (H / 2 + 2) * row_stride;
  static constexpr int scratch_size = 4 * Cin * plane_size;  ///< floats
};

/// The shapes the direct form's code covers: output rows of whole 16-pixel
/// vectors, channels in groups of 16 (two 8-channel tiles), one depth block
/// of sgemm's sum (16 Cin <= kSgemmKc, so that its floats are im2col's); and
/// an x86 build (its forward is AVX-512 code, compiled only there).
constexpr bool k4s2_direct_applies(int h, int w, int cin, int cout) {
  return PIG_SIMD_X86 != 0 && h % 2 == 0 && w % 2 == 0 && (w / 2) % 16 == 0 && cout % 16 == 0 &&
         16 * cin <= pig::detail::kSgemmKc && cin >= 1;
}
/// And its per-pixel norm statistics: 16 output channels, where one output
/// row's channel-major tile holds all of them (kernels/channel_stats.hpp).
constexpr bool k4s2_direct_stats_applies(int h, int w, int cin, int cout) {
  return k4s2_direct_applies(h, w, cin, cout) && cout == 16;
}

/// Whether the direct form runs on this CPU: AVX-512F (elsewhere the layer
/// keeps im2col, with the same floats).
inline bool direct_runs() { return PIG_SIMD_X86 != 0 && simd_best() == SimdKernel::Avx512; }
/// Whether its statistics run: also Stats16 exact in this translation unit's
/// build (its Eigen's reduction order known and probed, channel_stats.hpp).
/// Stats: the translation unit's Stats16, so that units built with other
/// vector flags keep their own probe.
template <class Stats = nn::detail::Stats16>
bool direct_stats_run() {
  return direct_runs() && Stats::exact();
}

/// The form of one call of a kernel-4, stride-2 layer of kind Kind on scalar
/// S, (H, W, Cin) -> Conv2D (H/2, W/2, Cout) or ConvTranspose2D (2H, 2W,
/// Cout), over a batch of B images, ConvAlgo Algo.
///
/// ConvTranspose2D is the adjoint of Conv2D<S, 2H, 2W, Cout, Cin>, and its
/// Winograd form runs that convolution's transforms backwards, so its
/// Winograd conditions are those of that convolution: the conv_* sizes below.
template <class S, ConvKind Kind, int H, int W, int Cin, int Cout, int B, nn::ConvAlgo Algo = nn::ConvAlgo::Auto>
struct K4S2Choice {
  static constexpr bool transpose = Kind == ConvKind::ConvTranspose2D;
  /// The convolution the Winograd form computes: (conv_h, conv_w, conv_c) -> (conv_h/2, conv_w/2, conv_cf).
  static constexpr int conv_h = transpose ? 2 * H : H, conv_w = transpose ? 2 * W : W;
  static constexpr int conv_c = transpose ? Cout : Cin, conv_cf = transpose ? Cin : Cout;
  /// 2x2 output tiles per image.
  static constexpr int tiles = (conv_h / 2 / 2) * (conv_w / 2 / 2);
  static constexpr int min_tiles = transpose ? kConvTransposeWinogradMinTiles : kConv2DWinogradMinTiles;
  /// One image's patch matrix: K x P (Conv2D's im2col of its input,
  /// ConvTranspose2D's patch-space output before col2im).
  static constexpr int K = 16 * conv_c;
  static constexpr int P = transpose ? H * W : (H / 2) * (W / 2);

  static constexpr bool winograd_applicable = dispatch::winograd_applicable(conv_h, conv_w);
  static constexpr bool winograd_pays =
      dispatch::winograd_pays(conv_h, conv_w, conv_c, tiles * B, min_tiles);
  /// Whether the call runs in the Winograd form.
  static constexpr bool winograd =
      Algo == nn::ConvAlgo::Winograd || (Algo == nn::ConvAlgo::Auto && winograd_pays);
  /// Images per scratch block: the Winograd transforms V and M (9 (4C + Cf)
  /// scalars per tile), or the patch matrix.
  static constexpr int block = block_images<S>(winograd ? 9 * (4 * conv_c + conv_cf) * tiles : K * P, B);

  using DirectGeometry = K4S2DirectGeometry<H, W, Cin>;
  static constexpr bool direct_applies = !transpose && k4s2_direct_applies(H, W, Cin, Cout);
  /// The direct form reads the kernel in sgemm's packed panels (PackedLhs).
  static constexpr bool direct_packed = gemm_blocked(Cout, static_cast<long>(P) * block, K);
  /// It works in the patch scratch, which must hold its phase planes.
  static constexpr bool direct_fits = DirectGeometry::scratch_size <= K * P * block;
  /// Whether the im2col form runs as the direct form (on an AVX-512 CPU).
  static constexpr bool direct =
      std::is_same_v<S, float> && !winograd && direct_applies && direct_packed && direct_fits;
  /// Whether the direct form also writes the following norm's statistics.
  static constexpr bool direct_stats = direct && k4s2_direct_stats_applies(H, W, Cin, Cout);

  /// The form chosen at compile time.
  static constexpr ConvForm form = winograd ? ConvForm::Winograd : direct ? ConvForm::Direct : ConvForm::Im2col;

  /// The condition that decided Winograd against im2col.
  static constexpr const char* why() {
    if (Algo == nn::ConvAlgo::Winograd) return "ConvAlgo::Winograd forces Winograd";
    if (Algo == nn::ConvAlgo::Im2col) return "ConvAlgo::Im2col forces im2col";
    if (!winograd_applicable)
      return transpose ? "im2col: H or W odd (Winograd's 2x2 tiles need even input sizes)"
                       : "im2col: H or W not a multiple of 4 (Winograd's 2x2 output tiles)";
    if (conv_c < kWinogradMinChannels)
      return transpose ? "im2col: Cout < 8, Winograd's point GEMMs too shallow"
                       : "im2col: Cin < 8, Winograd's point GEMMs too shallow";
    if (!winograd_pays)
      return transpose ? "im2col: tiles*batch < 64, the strided transposed kernel makes Winograd slower"
                       : "im2col: tiles*batch < 4, the kernel transform does not pay";
    return transpose ? "Winograd: 4x4 stride-2 transposed, H,W even, Cout >= 8 and tiles*batch >= 64"
                     : "Winograd: 4x4 stride-2, H,W multiples of 4, Cin >= 8 and tiles*batch >= 4";
  }
  /// The condition that decided the direct form, for a Conv2D call not in
  /// the Winograd form ("" otherwise).
  static constexpr const char* why_direct() {
    if (transpose || winograd) return "";
    if (!std::is_same_v<S, float>) return "not direct: double (the direct form is float AVX-512)";
    if (PIG_SIMD_X86 == 0) return "not direct: not an x86 build (the direct form is AVX-512 code)";
    if ((W / 2) % 16 != 0) return "not direct: W/2 not a multiple of 16 (whole 16-pixel output rows)";
    if (Cout % 16 != 0) return "not direct: Cout not a multiple of 16 (8-channel tiles in pairs)";
    if (!direct_applies) return "not direct: 16 Cin > 256, more than one depth block of sgemm's sum";
    if (!direct_packed) return "not direct: the kernel product is lazy, not packed";
    if (!direct_fits) return "not direct: its phase planes exceed the patch scratch";
    return direct_stats ? "direct: 16 Cin <= 256, Cout == 16, W/2 % 16 == 0; also the norm's statistics"
                        : "direct: 16 Cin <= 256, Cout % 16 == 0, W/2 % 16 == 0; statistics need Cout == 16";
  }

  /// The form that runs on this CPU: the direct form falls back to im2col
  /// (the same floats) without AVX-512F.
  static ConvForm runs() { return form == ConvForm::Direct && !direct_runs() ? ConvForm::Im2col : form; }
  /// Why the form that runs differs from `form` ("" when it does not).
  static const char* fallback_why() {
    return runs() != form ? "no AVX-512F on this CPU: im2col, the same floats" : "";
  }
  /// Whether the statistics run on this CPU and build.
  template <class Stats = nn::detail::Stats16>
  static bool stats_run() {
    return direct_stats && direct_stats_run<Stats>();
  }
};

/// The form of the Bf16Conv encoder's stage (nn/bf16_encoder.hpp) on (H, W,
/// Cin) -> Cout: the float encoder's at batch 1, whose Winograd transforms it
/// rounds to bf16; a stage in im2col (or direct) form is a bf16 product over
/// the patches read in place (Bf16Operand::k4s2_patches).
template <int H, int W, int Cin, int Cout, nn::ConvAlgo Algo = nn::ConvAlgo::Auto>
struct Bf16ConvChoice {
  using Float = K4S2Choice<float, ConvKind::Conv2D, H, W, Cin, Cout, 1, Algo>;
  static constexpr bool winograd = Float::winograd;
  static constexpr ConvForm form = winograd ? ConvForm::Winograd : ConvForm::Im2col;
  static constexpr const char* why() { return Float::why(); }
};

}  // namespace dispatch
}  // namespace pig
