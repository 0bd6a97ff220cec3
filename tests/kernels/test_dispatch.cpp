// SPDX-License-Identifier: MIT
// The dispatch table (kernels/dispatch.hpp) against what the layers do: for
// every conv stage of the Tiny and Small models, the table's form is the
// layer's (Conv2D::winograd / direct, the encoder's fused statistics, the
// Bf16Conv encoder's stage forms), and the layer's output is that form's
// output bit for bit (Winograd and im2col round differently, so the floats
// tell which ran); the forms the models run are pinned by hand, and a shape
// just below each threshold takes the other form.

#include <doctest/doctest.h>

#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <utility>

#include "conv_reference.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/kernels/dispatch.hpp"
#include "pig/model/config.hpp"
#include "pig/model/kernel_table.hpp"
#include "pig/nn/bf16_encoder.hpp"
#include "pig/nn/conv2d.hpp"
#include "pig/nn/conv_transpose2d.hpp"
#include "pig/nn/image_decoder.hpp"
#include "pig/nn/image_encoder.hpp"

namespace test_dispatch {

namespace {

using pig::Bound;
using pig::Tensor;
using pig::dispatch::ConvForm;
using pig::dispatch::GemmForm;
using pig::nn::ConvAlgo;

template <class Cfg>
using Codec = pig::model::ImageCodec<Cfg, pig::model::Dims<Cfg>::feat>;
template <class Cfg>
constexpr int kBT = pig::model::Dims<Cfg>::steps;

/// The layer's own members agree with its table entry at batch B.
template <class Conv, int B>
constexpr bool conv2d_agrees() {
  using D = typename Conv::template Dispatch<B>;
  return Conv::template winograd<B> == (D::form == ConvForm::Winograd) &&
         Conv::template direct<B> == (D::form == ConvForm::Direct) &&
         Conv::template direct_stats<B> == D::direct_stats && Conv::template block<B> == D::block &&
         (!D::direct_stats || Conv::Direct::stats_applies) && (!D::direct || Conv::Direct::applies) &&
         (!D::direct || Conv::template KernelPack<B>::blocked);
}
template <class Conv, int B>
constexpr bool convt_agrees() {
  using D = typename Conv::template Dispatch<B>;
  return Conv::template winograd<B> == (D::form == ConvForm::Winograd) && D::form != ConvForm::Direct &&
         Conv::template block<B> == D::block;
}

/// Encoder stage I of preset Cfg (its conv, its fused statistics and its
/// Bf16Conv form) agrees with the table at the training batch and at batch 1.
template <class Cfg, int I>
constexpr bool encoder_stage_agrees() {
  using Enc = typename Codec<Cfg>::Enc;
  using St = typename Enc::template Stage<I>;
  using C = typename St::Conv;
  constexpr int BT = kBT<Cfg>;
  return conv2d_agrees<C, BT>() && conv2d_agrees<C, 1>() &&
         St::template fused_stats<BT> == (I == 0 && C::template Dispatch<BT>::direct_stats) &&
         St::template fused_stats<1> == (I == 0 && C::template Dispatch<1>::direct_stats) &&
         pig::nn::Bf16ConvEncoder<Enc>::template winograd<I> == C::template winograd<1>;
}
template <class Cfg, int I>
constexpr bool decoder_stage_agrees() {
  using C = typename Codec<Cfg>::Dec::template Stage<I>::Conv;
  return convt_agrees<C, kBT<Cfg>>() && convt_agrees<C, 1>();
}
template <class Cfg, int... I, int... J>
constexpr bool stages_agree(std::integer_sequence<int, I...>, std::integer_sequence<int, J...>) {
  return (encoder_stage_agrees<Cfg, I>() && ...) && (decoder_stage_agrees<Cfg, J>() && ...);
}
/// Every encoder and decoder stage of preset Cfg.
template <class Cfg>
constexpr bool model_agrees() {
  return stages_agree<Cfg>(std::make_integer_sequence<int, Codec<Cfg>::Enc::num_stages>{},
                           std::make_integer_sequence<int, Codec<Cfg>::Dec::num_stages>{});
}
static_assert(model_agrees<pig::model::Tiny>(), "Tiny's layers follow the dispatch table");
static_assert(model_agrees<pig::model::Small>(), "Small's layers follow the dispatch table");

template <class Cfg, int I, int B>
constexpr ConvForm enc_form = Codec<Cfg>::Enc::template Stage<I>::Conv::template Dispatch<B>::form;
template <class Cfg, int I, int B>
constexpr ConvForm dec_form = Codec<Cfg>::Dec::template Stage<I>::Conv::template Dispatch<B>::form;

/// Bit-for-bit equality of two equal-size float or double buffers.
template <class S>
bool same_bits(const S* a, const S* b, int n) {
  return std::memcmp(a, b, sizeof(S) * static_cast<std::size_t>(n)) == 0;
}

template <class S, int In, int Out, int B>
struct IO {
  using Scalar = S;
  Tensor<S, In, B> x;
  Tensor<S, Out, B> y, y_im2col, y_winograd;
  template <class F>
  void each(F&& f) {
    f("x", x);
    f("y", y);
    f("y_im2col", y_im2col);
    f("y_winograd", y_winograd);
  }
};

/// A layer L in its Auto form beside its Im2col (LI) and Winograd (LW) forms,
/// all on the same weights and the same input at batch B, each run forward
/// once: io.y (Auto), io.y_im2col and io.y_winograd; c is the Auto layer's cache.
template <class S, class L, class LI, class LW, int B>
struct ThreeForms {
  static constexpr int n = L::out_size * B;  ///< floats of one output
  std::unique_ptr<Bound<typename L::Params>> p = std::make_unique<Bound<typename L::Params>>();
  std::unique_ptr<Bound<typename LI::Params>> pi = std::make_unique<Bound<typename LI::Params>>();
  std::unique_ptr<Bound<typename LW::Params>> pw = std::make_unique<Bound<typename LW::Params>>();
  std::unique_ptr<Bound<IO<S, L::in_size, L::out_size, B>>> io =
      std::make_unique<Bound<IO<S, L::in_size, L::out_size, B>>>();
  std::unique_ptr<Bound<typename L::template Cache<B>>> c = std::make_unique<Bound<typename L::template Cache<B>>>();
  std::unique_ptr<Bound<typename LI::template Cache<B>>> ci =
      std::make_unique<Bound<typename LI::template Cache<B>>>();
  std::unique_ptr<Bound<typename LW::template Cache<B>>> cw =
      std::make_unique<Bound<typename LW::template Cache<B>>>();

  explicit ThreeForms(std::uint64_t seed) {
    pig::Rng rng(seed);
    pig::test::fill_uniform(p->set.w.data, p->set.w.size, rng);
    pig::test::fill_uniform(io->set.x.data, io->set.x.size, rng);
    pi->set.w.flat() = p->set.w.flat();
    pw->set.w.flat() = p->set.w.flat();
    auto& s = io->set;
    L::forward(p->set, s.x.map(), s.y.map(), c->set);
    LI::forward(pi->set, s.x.map(), s.y_im2col.map(), ci->set);
    LW::forward(pw->set, s.x.map(), s.y_winograd.map(), cw->set);
  }
  /// The Auto output is, bit for bit, that of form `winograd` (else im2col)
  /// and differs from the other's; the two forms differ, else the floats
  /// could not tell which ran.
  void check_auto_is(bool winograd) const {
    const auto& s = io->set;
    CHECK_FALSE(same_bits(s.y_im2col.data, s.y_winograd.data, n));
    CHECK(same_bits(s.y.data, winograd ? s.y_winograd.data : s.y_im2col.data, n));
    CHECK_FALSE(same_bits(s.y.data, winograd ? s.y_im2col.data : s.y_winograd.data, n));
  }
};

/// Conv2D<S, H, H, Cin, Cout> (Auto) at batch B runs its table form: its
/// output is, bit for bit, that of the form the table names, and differs
/// from the other's; forward_direct runs exactly where the table says the
/// direct form runs on this CPU (it gives im2col's floats, so only its answer
/// tells it ran).
template <class S, int H, int Cin, int Cout, int B>
void check_conv2d_runs_its_form() {
  using L = pig::nn::Conv2D<S, H, H, Cin, Cout>;
  using LI = pig::nn::Conv2D<S, H, H, Cin, Cout, ConvAlgo::Im2col>;
  using LW = pig::nn::Conv2D<S, H, H, Cin, Cout, ConvAlgo::Winograd>;
  using D = typename L::template Dispatch<B>;
  ThreeForms<S, L, LI, LW, B> f(H * 131 + Cin * 17 + Cout * 7 + B);
  CAPTURE(D::why());
  f.check_auto_is(D::form == ConvForm::Winograd);
  auto& s = f.io->set;
  constexpr int Nb = L::template block<B>;
  const bool ran =
      L::forward_direct(s.x.map().template leftCols<Nb>(), S(0), s.y.map().template leftCols<Nb>(), f.c->set);
  CHECK(ran == (D::runs() == ConvForm::Direct));
  if (ran) CHECK(same_bits(s.y.data, s.y_im2col.data, f.n));
}

/// ConvTranspose2D<S, H, H, Cin, Cout> (Auto) at batch B runs its table form.
template <class S, int H, int Cin, int Cout, int B>
void check_convt_runs_its_form() {
  using L = pig::nn::ConvTranspose2D<S, H, H, Cin, Cout>;
  using LI = pig::nn::ConvTranspose2D<S, H, H, Cin, Cout, false, ConvAlgo::Im2col>;
  using LW = pig::nn::ConvTranspose2D<S, H, H, Cin, Cout, false, ConvAlgo::Winograd>;
  using D = typename L::template Dispatch<B>;
  ThreeForms<S, L, LI, LW, B> f(H * 131 + Cin * 17 + Cout * 7 + B + 1);
  CAPTURE(D::why());
  f.check_auto_is(D::form == ConvForm::Winograd);
}

bool has_row(const pig::model::KernelTable& t, const std::string& layer, int batch, const std::string& form) {
  for (const auto& r : t.rows)
    if (r.layer == layer && r.batch == batch) return r.form == form && !r.why.empty() && !r.runs.empty();
  return false;
}

}  // namespace

TEST_CASE("dispatch: the forms the Tiny and Small models run") {
  using pig::model::Small;
  using pig::model::Tiny;
  // Small encoder: 64x64x3 -> 16 (direct, its norm's statistics fused), then
  // Winograd on 32x32x16 -> 32, 16x16x32 -> 64 and 8x8x64 -> 128 (4 tiles at batch 1).
  constexpr int BT = kBT<Small>;
  constexpr bool x86 = PIG_SIMD_X86 != 0;  // the direct form is compiled on x86 only
  static_assert(!x86 || (enc_form<Small, 0, BT> == ConvForm::Direct && enc_form<Small, 0, 1> == ConvForm::Direct));
  static_assert(!x86 || (Codec<Small>::Enc::Stage<0>::fused_stats<BT> && Codec<Small>::Enc::Stage<0>::fused_stats<1>));
  static_assert(enc_form<Small, 1, BT> == ConvForm::Winograd && enc_form<Small, 1, 1> == ConvForm::Winograd);
  static_assert(enc_form<Small, 2, BT> == ConvForm::Winograd && enc_form<Small, 2, 1> == ConvForm::Winograd);
  static_assert(enc_form<Small, 3, BT> == ConvForm::Winograd && enc_form<Small, 3, 1> == ConvForm::Winograd);
  // Small decoder at B*T: Winograd but for the 3-channel output stage.
  static_assert(dec_form<Small, 0, BT> == ConvForm::Winograd && dec_form<Small, 1, BT> == ConvForm::Winograd);
  static_assert(dec_form<Small, 2, BT> == ConvForm::Winograd && dec_form<Small, 3, BT> == ConvForm::Im2col);
  // Tiny: too narrow for Winograd (3 and 4 channels) and for the direct form (4 output channels).
  constexpr int TB = kBT<Tiny>;
  static_assert(enc_form<Tiny, 0, TB> == ConvForm::Im2col && enc_form<Tiny, 1, TB> == ConvForm::Im2col);
  static_assert(enc_form<Tiny, 0, 1> == ConvForm::Im2col && enc_form<Tiny, 1, 1> == ConvForm::Im2col);
  static_assert(dec_form<Tiny, 0, TB> == ConvForm::Im2col && dec_form<Tiny, 1, TB> == ConvForm::Im2col);
  static_assert(!Codec<Tiny>::Enc::Stage<0>::fused_stats<TB>);
}

TEST_CASE("dispatch: a shape just below a threshold takes the other form") {
  using pig::dispatch::ConvKind;
  using pig::dispatch::K4S2Choice;
  // Conv2D Winograd: Cin >= 8.
  static_assert(K4S2Choice<float, ConvKind::Conv2D, 16, 16, 8, 16, 1>::form == ConvForm::Winograd);
  static_assert(K4S2Choice<float, ConvKind::Conv2D, 16, 16, 7, 16, 1>::form == ConvForm::Im2col);
  // ... at least 4 tiles per call: a 4x4 image is one tile.
  static_assert(K4S2Choice<float, ConvKind::Conv2D, 4, 4, 64, 128, 4>::form == ConvForm::Winograd);
  static_assert(K4S2Choice<float, ConvKind::Conv2D, 4, 4, 64, 128, 3>::form == ConvForm::Im2col);
  // ... H and W multiples of 4.
  static_assert(K4S2Choice<float, ConvKind::Conv2D, 12, 12, 16, 16, 4>::form == ConvForm::Winograd);
  static_assert(K4S2Choice<float, ConvKind::Conv2D, 10, 10, 16, 16, 4>::form == ConvForm::Im2col);
  // ConvTranspose2D Winograd: Cout >= 8 and at least 64 tiles (4 per 4x4 input).
  static_assert(K4S2Choice<float, ConvKind::ConvTranspose2D, 4, 4, 128, 64, 16>::form == ConvForm::Winograd);
  static_assert(K4S2Choice<float, ConvKind::ConvTranspose2D, 4, 4, 128, 64, 15>::form == ConvForm::Im2col);
  static_assert(K4S2Choice<float, ConvKind::ConvTranspose2D, 8, 8, 16, 8, 4>::form == ConvForm::Winograd);
  static_assert(K4S2Choice<float, ConvKind::ConvTranspose2D, 8, 8, 16, 7, 4>::form == ConvForm::Im2col);
  // Direct (x86 builds): 16 Cin <= 256, Cout % 16 == 0, W/2 % 16 == 0, float.
  constexpr bool x86 = PIG_SIMD_X86 != 0;
  static_assert(!x86 || K4S2Choice<float, ConvKind::Conv2D, 64, 64, 3, 16, 1>::form == ConvForm::Direct);
  static_assert(K4S2Choice<double, ConvKind::Conv2D, 64, 64, 3, 16, 1>::form == ConvForm::Im2col);
  static_assert(!x86 ||
                K4S2Choice<float, ConvKind::Conv2D, 64, 64, 3, 16, 1, ConvAlgo::Im2col>::form == ConvForm::Direct);
  static_assert(!x86 || K4S2Choice<float, ConvKind::Conv2D, 32, 32, 3, 16, 1>::form == ConvForm::Direct);
  static_assert(K4S2Choice<float, ConvKind::Conv2D, 30, 30, 3, 16, 1>::form == ConvForm::Im2col);
  static_assert(!x86 || K4S2Choice<float, ConvKind::Conv2D, 64, 64, 3, 32, 1>::form == ConvForm::Direct);
  static_assert(K4S2Choice<float, ConvKind::Conv2D, 64, 64, 3, 24, 1>::form == ConvForm::Im2col);
  static_assert(!x86 ||
                K4S2Choice<float, ConvKind::Conv2D, 32, 32, 16, 32, 1, ConvAlgo::Im2col>::form == ConvForm::Direct);
  static_assert(K4S2Choice<float, ConvKind::Conv2D, 32, 32, 17, 32, 1, ConvAlgo::Im2col>::form == ConvForm::Im2col);
  // The statistics: 16 output channels only.
  static_assert(!x86 || K4S2Choice<float, ConvKind::Conv2D, 64, 64, 3, 16, 1>::direct_stats);
  static_assert(!K4S2Choice<float, ConvKind::Conv2D, 64, 64, 3, 32, 1>::direct_stats);
  // gemm: sgemv for one float column with A column-major; lazy at M*N*K <= 8000.
  static_assert(pig::dispatch::gemm_form<float>(256, 1, 258, true) == GemmForm::Sgemv);
  static_assert(pig::dispatch::gemm_form<float>(256, 1, 258, false) == GemmForm::Lazy);
  static_assert(pig::dispatch::gemm_form<double>(256, 1, 258, true) == GemmForm::Lazy);
  static_assert(pig::dispatch::gemm_form<float>(20, 20, 20, false) == GemmForm::Lazy);
  static_assert(pig::dispatch::gemm_form<float>(20, 20, 21, false) == GemmForm::Sgemm);
  static_assert(pig::dispatch::gemm_form<double>(20, 20, 21, false) == GemmForm::EigenGebp);
  static_assert(pig::PackedLhs<float, 20, 20, 20>::blocked == false && pig::PackedLhs<float, 20, 21, 20>::blocked);
  // gemm_form's operand test on the types a Dense forward passes at one column.
  using W = Eigen::Map<Eigen::Matrix<float, 256, 258>, Eigen::AlignedMax>;
  using X = Eigen::Map<Eigen::Matrix<float, 258, 1>, Eigen::AlignedMax>;
  using Y = Eigen::Map<Eigen::Matrix<float, 256, 1>, Eigen::AlignedMax>;
  static_assert(pig::dispatch::gemv_operands<Y, W, X>);
  static_assert(!pig::dispatch::gemv_operands<Y, Eigen::Transpose<const Eigen::Map<Eigen::Matrix<float, 258, 256>>>, X>);
}

TEST_CASE("dispatch: the Tiny and Small stages run the table's form") {
  // Small's encoder stages at batch 1, and 32x32x16 -> 32 at 4 images.
  check_conv2d_runs_its_form<float, 64, 3, 16, 1>();
  check_conv2d_runs_its_form<float, 32, 16, 32, 1>();
  check_conv2d_runs_its_form<float, 32, 16, 32, 4>();
  check_conv2d_runs_its_form<float, 16, 32, 64, 1>();
  check_conv2d_runs_its_form<float, 8, 64, 128, 1>();
  // Tiny's encoder stages at batch 1 and at B*T.
  check_conv2d_runs_its_form<float, 16, 3, 4, 1>();
  check_conv2d_runs_its_form<float, 16, 3, 4, kBT<pig::model::Tiny>>();
  check_conv2d_runs_its_form<float, 8, 4, 8, 1>();
  check_conv2d_runs_its_form<float, 8, 4, 8, kBT<pig::model::Tiny>>();
  // Either side of Conv2D's 4-tile threshold, and of the 8-channel one.
  check_conv2d_runs_its_form<float, 4, 64, 32, 3>();
  check_conv2d_runs_its_form<float, 4, 64, 32, 4>();
  check_conv2d_runs_its_form<float, 16, 7, 16, 1>();
  check_conv2d_runs_its_form<float, 16, 8, 16, 1>();
  // Small's decoder stages at 16 images (ConvTranspose2D's 64-tile threshold
  // is 16 images of 4x4), and one below it; Tiny's decoder stages.
  check_convt_runs_its_form<float, 4, 128, 64, 16>();
  check_convt_runs_its_form<float, 4, 128, 64, 15>();
  check_convt_runs_its_form<float, 8, 64, 32, 1>();
  check_convt_runs_its_form<float, 8, 64, 32, 2>();
  check_convt_runs_its_form<float, 32, 16, 3, 1>();
  check_convt_runs_its_form<float, 4, 8, 4, kBT<pig::model::Tiny>>();
  check_convt_runs_its_form<float, 8, 4, 3, kBT<pig::model::Tiny>>();
}

TEST_CASE("dispatch: kernel_table lists the Small model's forms") {
  const pig::model::KernelTable t = pig::model::kernel_table<pig::model::Small>("small");
  constexpr int BT = kBT<pig::model::Small>;
  CHECK(t.cpu.find("simd_best") != std::string::npos);
  const std::string direct = pig::dispatch::form_name(ConvForm::Direct);
  if (PIG_SIMD_X86 != 0) {
    CHECK(has_row(t, "encoder.0 conv", BT, direct));
    CHECK(has_row(t, "encoder.0 conv", 1, direct));
  }
  CHECK(has_row(t, "encoder.3 conv", 1, "winograd"));
  CHECK(has_row(t, "encoder.0 conv (Bf16Conv)", 1, "bf16 im2col"));
  CHECK(has_row(t, "encoder.1 conv (Bf16Conv)", 1, "bf16 winograd"));
  CHECK(has_row(t, "decoder.0 convT", BT, "winograd"));
  CHECK(has_row(t, "decoder.3 convT", BT, "im2col"));
  CHECK(has_row(t, "rssm.gru (h) fwd", 1, "sgemv"));
  CHECK(has_row(t, "rssm.gru (h) fwd", pig::model::Small::batch, "sgemm"));
  CHECK(has_row(t, "rssm.img_in dx", pig::model::Small::batch, "sgemm"));
  CHECK(has_row(t, "actor.out fwd", 1, "sgemv"));
  // What runs here: the direct form exactly where the CPU has AVX-512F.
  for (const auto& r : t.rows)
    if (r.layer == "encoder.0 conv" && r.form == direct) {
      CAPTURE(r.runs);
      CHECK((r.runs.rfind("yes", 0) == 0) == pig::dispatch::direct_runs());
    }
  // Tiny's table builds too, with no direct form anywhere.
  const pig::model::KernelTable tiny = pig::model::kernel_table<pig::model::Tiny>("tiny");
  for (const auto& r : tiny.rows) CHECK(r.form != direct);
}

}  // namespace test_dispatch
