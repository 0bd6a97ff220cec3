// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Bf16ConvEncoder<Enc>: ImageEncoder's forward (nn/image_encoder.hpp) with
/// every convolution product on bf16 (kernels/bf16_dot.hpp), for the acting path
/// that nn::Weights::Bf16Conv selects (agent/policy.hpp, deploy/controller.hpp).
///
///     Data                     the stages' kernels in bf16 and the bf16
///                              scratch of one image; allocated once
///     pack(p, d, ws)           rounds p's kernels into d (a Winograd stage's
///                              9 point kernels after transforming in float)
///     forward(p, d, img, e, ws) e = encoder(img), image by image
///
/// Each stage takes the form the float encoder takes at batch 1
/// (Conv2D::winograd<1>: im2col on the 3-channel first stage, the Winograd
/// F(2x2, 2x2) form on the others). What is rounded to bf16: the kernels (or
/// their Winograd transforms), and the product's image side: the stage input
/// (the pixels shifted by -0.5 on the first stage), or the Winograd-transformed
/// tiles. The transforms, the products' sums, the norms and SiLU stay float,
/// in the float encoder's code, on ws's float buffers.
///
/// The im2col stage makes no patch matrix: its input is rounded into a
/// zero-bordered bf16 image and the product reads each patch's 4 rows there
/// (Bf16Operand::k4s2_patches): a profile found most of this function's
/// time in that copy, done on uint16 a scalar at a time. The patches' values and their order are im2col's, so are the sums.
///
/// Only forward exists: nothing trains through the copies.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstdint>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "pig/kernels/bf16_dot.hpp"
#include "pig/kernels/dispatch.hpp"
#include "pig/nn/conv2d.hpp"
#include "pig/nn/image_encoder.hpp"

namespace pig::nn {

/// Encoders without convolutions (a vector codec's MLP) have no bf16 form.
template <class Enc>
struct Bf16ConvEncoder {
  static constexpr bool applies = false;
  struct Data {};
};

template <int Depth, int Size, int Cin, int MinRes, ConvAlgo Algo>
struct Bf16ConvEncoder<ImageEncoder<float, Depth, Size, Cin, MinRes, Algo>> {
  static constexpr bool applies = true;
  using Enc = ImageEncoder<float, Depth, Size, Cin, MinRes, Algo>;
  static constexpr int num_stages = Enc::num_stages;
  template <int I>
  using Conv = typename Enc::template Stage<I>::Conv;
  /// Stage I's form: the dispatch table's (kernels/dispatch.hpp,
  /// Bf16ConvChoice), the float encoder's at batch 1.
  template <int I>
  using Choice = dispatch::Bf16ConvChoice<Enc::template Stage<I>::size, Enc::template Stage<I>::size,
                                          Conv<I>::in_channels, Conv<I>::out_channels, Algo>;
  template <int I>
  static constexpr bool winograd = Choice<I>::winograd;

  /// Stage I's kernels: the (Cout x 16 Cin) kernel, or its 9 Winograd point kernels (Cout x 4 Cin).
  template <int I>
  using StageKernels =
      std::conditional_t<winograd<I>, std::array<Bf16Panels<Conv<I>::out_channels, Conv<I>::Wino::C4>, 9>,
                         Bf16Panels<Conv<I>::out_channels, Conv<I>::K>>;

 private:
  template <class Seq>
  struct Tuple;
  template <int... I>
  struct Tuple<std::integer_sequence<int, I...>> {
    using type = std::tuple<StageKernels<I>...>;
  };

  /// bf16 scalars of stage I's Winograd tiles (none for an im2col stage,
  /// which reads its zero-bordered input image, input_size(), in place).
  template <int I>
  static constexpr std::size_t side_size() {
    return winograd<I> ? static_cast<std::size_t>(Conv<I>::Wino::v_per_image) : 0;
  }
  template <int I>
  static constexpr int padded = Enc::template Stage<I>::size + 2;
  template <int I>
  static constexpr std::size_t input_size() {
    return winograd<I> ? 0 : static_cast<std::size_t>(padded<I>) * padded<I> * Conv<I>::in_channels;
  }
  template <int... I>
  static constexpr std::size_t max_of(std::integer_sequence<int, I...>, bool side) {
    std::size_t m = 0;
    ((m = std::max(m, side ? side_size<I>() : input_size<I>())), ...);
    return m;
  }
  using Stages = std::make_integer_sequence<int, num_stages>;

 public:
  struct Data {
    typename Tuple<Stages>::type stages;
    std::vector<std::uint16_t> side = std::vector<std::uint16_t>(std::max<std::size_t>(max_of(Stages{}, true), 1));
    std::vector<std::uint16_t> input = std::vector<std::uint16_t>(std::max<std::size_t>(max_of(Stages{}, false), 1));
    template <int I>
    StageKernels<I>& stage() { return std::get<I>(stages); }
    template <int I>
    const StageKernels<I>& stage() const { return std::get<I>(stages); }
  };

  /// Rounds every stage's kernel of p into d; ws's float Winograd scratch
  /// holds each transformed kernel on the way.
  template <int B>
  static void pack(const typename Enc::Params& p, Data& d, typename Enc::template Workspace<B>& ws) {
    detail::static_for<0, num_stages>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      using C = Conv<I>;
      const auto& w = p.template stage<I>().conv.w;
      if constexpr (winograd<I>) {
        static_assert(C::template winograd<B>, "Bf16ConvEncoder: a Winograd stage at batch 1 is one at batch B.");
        using Wn = typename C::Wino;
        float* u = ws.template stage<I>().conv.u.data;
        Wn::transform_kernel(w.map(), u);
        for (int xi = 0; xi < 9; ++xi)
          d.template stage<I>()[xi].pack(typename Wn::CUBlock(u + xi * std::ptrdiff_t(C::out_channels) * Wn::C4));
      } else {
        d.template stage<I>().pack(w.map());
      }
    });
  }

  /// e = encoder(img) with the kernels of the last pack; p supplies the
  /// norms only. img: (in_size x B) in [0, 1]; e: (out_size x B), overwritten.
  template <class X, class E, int B>
  static void forward(const typename Enc::Params& p, Data& d, const Eigen::MatrixBase<X>& img,
                      const Eigen::MatrixBase<E>& e_, typename Enc::template Workspace<B>& ws,
                      Bf16DotKernel kernel = dispatch::bf16_dot_kernel()) {
    static_assert(X::RowsAtCompileTime == Enc::in_size && E::RowsAtCompileTime == Enc::out_size,
                  "Bf16ConvEncoder::forward: img must have in_size rows and e out_size rows.");
    static_assert(X::ColsAtCompileTime == B && E::ColsAtCompileTime == B,
                  "Bf16ConvEncoder::forward: img, e and the workspace must have the same batch.");
    E& e = out(e_);
    for (int n = 0; n < B; ++n) {
      detail::static_for<0, num_stages>([&](auto i_) {
        constexpr int I = decltype(i_)::value;
        using St = typename Enc::template Stage<I>;
        using C = Conv<I>;
        constexpr int Co = C::out_channels, P = C::P;
        auto& w = ws.template stage<I>();
        float* z = w.xhat.map().col(n).data();
        const float* x = nullptr;  // the stage's float input (stages after the first)
        if constexpr (I > 0) x = ws.template stage<I - 1>().y.map().col(n).data();
        if constexpr (winograd<I>) {
          using Wn = typename C::Wino;
          constexpr int C4 = Wn::C4, T = Wn::T;
          Wn::template transform_input<1>(x, 0, w.conv.v.data);
          bf16_round_into(w.conv.v.data, d.side.data(), Wn::v_per_image);
          for (int xi = 0; xi < 9; ++xi)
            d.template stage<I>()[xi].product(d.side.data() + xi * std::ptrdiff_t(C4) * T, C4,
                                              w.conv.m.data + xi * std::ptrdiff_t(Co) * T, Co, T, kernel);
          Wn::template transform_output<1, false>(w.conv.m.data, z, 0);
        } else {
          // The border is written every time: stages share the buffer, and
          // one stage's border can be another's interior.
          constexpr int Sz = St::size, Ci = C::in_channels, Row = padded<I> * Ci;
          std::uint16_t* in = d.input.data();
          std::fill(in, in + Row, std::uint16_t{0});
          std::fill(in + (Sz + 1) * Row, in + (Sz + 2) * Row, std::uint16_t{0});
          for (int h = 0; h < Sz; ++h) {
            std::uint16_t* row = in + (h + 1) * Row;
            std::fill(row, row + Ci, std::uint16_t{0});
            std::fill(row + (Sz + 1) * Ci, row + Row, std::uint16_t{0});
            if constexpr (I == 0) {
              for (int i = 0; i < Sz * Ci; ++i)
                row[Ci + i] = bf16_round(static_cast<float>(img(h * Sz * Ci + i, n)) - 0.5f);
            } else {
              bf16_round_into(x + h * Sz * Ci, row + Ci, Sz * Ci);
            }
          }
          d.template stage<I>().product(Bf16Operand::k4s2_patches<Sz, Sz, Ci>(in), z, Co, P, kernel);
        }
        const auto zc = detail::view_as_mut<Co, P>(w.xhat.map().template middleCols<1>(n));
        const auto r = detail::view_as_mut<P, 1>(w.rstd.map().template middleCols<1>(n));
        if constexpr (I + 1 == num_stages)
          St::Norm::forward_cols(p.template stage<I>().norm, zc, zc, r,
                                 detail::view_as_mut<Co, P>(e.template middleCols<1>(n)));
        else
          St::Norm::forward_cols(p.template stage<I>().norm, zc, zc, r,
                                 detail::view_as_mut<Co, P>(w.y.map().template middleCols<1>(n)));
      });
    }
  }
};

}  // namespace pig::nn
