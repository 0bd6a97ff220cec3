// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// ImageEncoder<S, Depth, Size, Cin, MinRes, Algo>: DreamerV3 2023
/// `ImageEncoderResnet` with `cnn_blocks: 0, resize: stride` (algo.md §2):
///
///     x = img - 0.5                                   (Size, Size, Cin), values in [0, 1]
///     stage i = 0 .. n-1,  n = log2(Size / MinRes):
///       x = silu(LN_c(Conv2D(x; Depth * 2^i channels, k4, s2, SAME, no bias)))
///     e = flatten(x)                                  (MinRes, MinRes, Depth * 2^(n-1))
///
/// For 64x64x3, depth 32 (SafeDreamer bsrp_lag): 32²x32 -> 16²x64 -> 8²x128
/// -> 4²x256, e of 4096. e is channels-last (h, w, c), like the conv output.
///
/// Batches are columns: img (Size*Size*Cin x B), e (out_size x B). Each stage
/// runs over the batch in blocks of images (Conv2D::block<B>): im2col and the
/// GEMM (or their Winograd form, conv2d.hpp, with the kernel transformed once
/// per stage; Algo is every stage's ConvAlgo), then LayerNorm + SiLU on the
/// block while it is still in cache, so the only full-batch traffic is the
/// stored xhat / 1/sigma / stage outputs
/// backward needs. Backward walks the stages in reverse, block by block: the
/// norm backward writes dz into a block scratch, then the conv's weight GEMM
/// and input-gradient work consume it. No gradient is produced for
/// the image itself (nothing upstream of the encoder learns from it).
///
/// Workspace<B> holds every intermediate activation of one batch; allocate it
/// once (`pig::Bound<Encoder::Workspace<B>>`, heap) and reuse it: forward and
/// backward allocate nothing.

#include <Eigen/Core>
#include <tuple>
#include <type_traits>
#include <utility>

#include "pig/kernels/gemm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/channel_norm.hpp"
#include "pig/nn/conv2d.hpp"
#include "pig/nn/layer.hpp"

namespace pig::nn {

namespace detail {
constexpr int log2_exact(int n) { return n <= 1 ? 0 : 1 + log2_exact(n / 2); }

/// Parameters (or, with Grad, gradients) of one stage St of an image encoder
/// or decoder: "conv.*", and "norm.scale", "norm.bias" where St::normed (the
/// decoder's output stage has no norm).
template <class St, bool Grad>
struct ConvStageSet {
  using Scalar = typename St::Conv::Scalar;
  std::conditional_t<Grad, typename St::Conv::Grads, typename St::Conv::Params> conv;
  std::conditional_t<Grad, typename St::Norm::Grads, typename St::Norm::Params> norm;
  template <class F>
  void each(F&& f) {
    f("conv", conv);
    if constexpr (St::normed) f("norm", norm);
  }
};

/// Activations and scratch of one stage St of an image encoder or decoder for
/// a batch of B. A normed stage keeps its conv output (normalised in place)
/// and 1/sigma per pixel for the whole batch, and dL/dz for one batch block;
/// every stage but the last keeps its output (the next stage's input) and
/// that output's gradient (filled by the next stage's backward), while the
/// last writes the chain's output instead. Unused members are 1x1.
template <class S, class St, int B>
struct ConvStageWork {
  using Scalar = S;
  using Conv = typename St::Conv;
  static constexpr int Nb = Conv::template block<B>;
  static constexpr int Rn = St::normed ? Conv::out_size : 1, Bn = St::normed ? B : 1;
  static constexpr int Ry = St::last ? 1 : Conv::out_size, By = St::last ? 1 : B;
  Tensor<S, Rn, Bn> xhat;                                   // (pixels*channels, batch)
  Tensor<S, St::normed ? St::Norm::pixels : 1, Bn> rstd;    // (pixels, batch)
  Tensor<S, Ry, By> y;                                      // (pixels*channels, batch) silu output
  Tensor<S, Ry, By> dy;                                     // (pixels*channels, batch) dL/dy
  Tensor<S, Rn, St::normed ? Nb : 1> dz;                    // (pixels*channels, block) dL/dz
  typename Conv::template Workspace<B> conv;                // the conv's scratch of one block
  static constexpr bool fused_stats = St::template fused_stats<B>;
  Tensor<S, fused_stats ? Conv::P : 1, fused_stats ? Nb : 1> mu;  // (pixels, block) channel means
  template <class F>
  void each(F&& f) {
    f("xhat", xhat);
    f("rstd", rstd);
    f("y", y);
    f("dy", dy);
    f("dz", dz);
    f("conv", conv);
    f("mu", mu);
  }
};
}  // namespace detail

template <class S, int Depth, int Size = 64, int Cin = 3, int MinRes = 4, ConvAlgo Algo = ConvAlgo::Auto>
struct ImageEncoder {
  static_assert(Size > MinRes && (Size & (Size - 1)) == 0 && (MinRes & (MinRes - 1)) == 0,
                "ImageEncoder: Size and MinRes must be powers of two with Size > MinRes.");
  using Scalar = S;
  /// Number of stride-2 stages: log2(Size) - log2(MinRes).
  static constexpr int num_stages = detail::log2_exact(Size / MinRes);
  static constexpr int in_size = Size * Size * Cin;
  static constexpr int out_channels = Depth << (num_stages - 1);
  static constexpr int out_size = MinRes * MinRes * out_channels;

  /// The layers of stage I.
  template <int I>
  struct Stage {
    static constexpr int size = Size >> I;
    using Conv = Conv2D<S, size, size, (I == 0 ? Cin : (Depth << (I == 0 ? 0 : I - 1))), (Depth << I), Algo>;
    using Norm = ChannelNorm<S, (Depth << I), Conv::P, true>;
    static constexpr bool normed = true;
    static constexpr bool last = I + 1 == num_stages;
    /// Whether the conv hands the norm its statistics at batch B (Conv2D::
    /// forward_direct_stats): the first stage, where the dispatch table puts
    /// the direct form with its statistics (16 channels; kernels/dispatch.hpp).
    template <int B>
    static constexpr bool fused_stats = I == 0 && Conv::template Dispatch<B>::direct_stats;
  };

  /// Parameters (or, with Grad, gradients) of stage I: conv.w, norm.scale, norm.bias.
  template <int I, bool Grad>
  using StageSet = detail::ConvStageSet<Stage<I>, Grad>;

 private:
  template <int I>
  using ParamsAt = StageSet<I, false>;
  template <int I>
  using GradsAt = StageSet<I, true>;
  template <int B, int I>
  static constexpr int blk = Stage<I>::Conv::template block<B>;

 public:
  /// Tensors "stages.<i>.conv.w", "stages.<i>.norm.scale", "stages.<i>.norm.bias".
  struct Params {
    using Scalar = S;
    detail::IndexedTupleSet<S, num_stages, ParamsAt> stages;
    template <class F>
    void each(F&& f) {
      f("stages", stages);
    }
    template <int I>
    StageSet<I, false>& stage() { return std::get<I>(stages.items); }
    template <int I>
    const StageSet<I, false>& stage() const { return std::get<I>(stages.items); }
  };
  /// Same layout as Params.
  struct Grads {
    using Scalar = S;
    detail::IndexedTupleSet<S, num_stages, GradsAt> stages;
    template <class F>
    void each(F&& f) {
      f("stages", stages);
    }
    template <int I>
    StageSet<I, true>& stage() { return std::get<I>(stages.items); }
  };

  /// Activations and scratch of stage I for a batch of B (its output is e on the last stage).
  template <int B, int I>
  using StageWork = detail::ConvStageWork<S, Stage<I>, B>;

 private:
  template <int B>
  struct WorkAt {
    template <int I>
    using type = StageWork<B, I>;
  };

 public:
  /// Everything one forward + backward over a batch of B needs. Constructing
  /// it also allocates this thread's GEMM scratch (pig::warm_up_gemm).
  template <int B>
  struct Workspace {
    using Scalar = S;
    detail::IndexedTupleSet<S, num_stages, WorkAt<B>::template type> stages;
    Tensor<S, in_size, blk<B, 0>> x0;  // (Size*Size*Cin, block) img - 0.5 of one block
    Workspace() { warm_up_gemm<S>(); }
    template <class F>
    void each(F&& f) {
      f("stages", stages);
      f("x0", x0);
    }
    template <int I>
    StageWork<B, I>& stage() { return std::get<I>(stages.items); }
  };

  /// Conv kernels truncated-normal fan-avg, LN scale 1 / bias 0 (algo.md §1).
  static void init(Params& p, Rng& rng) {
    detail::static_for<0, num_stages>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      Stage<I>::Conv::init(p.template stage<I>().conv, rng);
      Stage<I>::Norm::init(p.template stage<I>().norm, rng);
    });
  }

  /// e = encoder(img). img: (Size*Size*Cin x B) in [0, 1]; e: (out_size x B), overwritten.
  template <class X, class E, int B>
  static void forward(const Params& p, const Eigen::MatrixBase<X>& img, const Eigen::MatrixBase<E>& e,
                      Workspace<B>& ws) {
    prepare(p, ws);
    forward_prepared(p, img, e, ws);
  }

  /// Packs every stage's kernel into ws (Conv2D::prepare_forward), the part of
  /// forward that depends on the parameters alone.
  template <int B>
  static void prepare(const Params& p, Workspace<B>& ws) {
    detail::static_for<0, num_stages>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      Stage<I>::Conv::prepare_forward(p.template stage<I>().conv, ws.template stage<I>().conv);
    });
  }

  /// forward after prepare with the same parameters and ws: a caller whose
  /// parameters stay fixed over many calls (the deployed controller) prepares
  /// once. Reads only the norms of p; the kernels come from ws.
  template <class X, class E, int B>
  static void forward_prepared(const Params& p, const Eigen::MatrixBase<X>& img, const Eigen::MatrixBase<E>& e_,
                               Workspace<B>& ws) {
    static_assert(X::RowsAtCompileTime == in_size && E::RowsAtCompileTime == out_size,
                  "ImageEncoder::forward: img must have Size*Size*Cin rows and e out_size rows.");
    static_assert(X::ColsAtCompileTime == B && E::ColsAtCompileTime == B,
                  "ImageEncoder::forward: img, e and the workspace must have the same batch.");
    E& e = out(e_);
    detail::static_for<0, num_stages>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      using St = Stage<I>;
      using Conv = typename St::Conv;
      constexpr int C = Conv::out_channels, P = Conv::P;
      auto& w = ws.template stage<I>();
      const auto& sp = p.template stage<I>();
      detail::for_each_block<B, blk<B, I>>([&](auto n_, int b0) {
        constexpr int N = decltype(n_)::value;
        auto z = w.xhat.map().template middleCols<N>(b0);
        const auto zc = detail::view_as_mut<C, P * N>(z);
        const auto r = detail::view_as_mut<P * N, 1>(w.rstd.map().template middleCols<N>(b0));
        const auto y = [&] {
          if constexpr (I + 1 == num_stages)
            return detail::view_as_mut<C, P * N>(e.template middleCols<N>(b0));
          else
            return detail::view_as_mut<C, P * N>(w.y.map().template middleCols<N>(b0));
        }();
        if constexpr (I == 0) {
          // The direct form centres the image as it splits it (Conv2D::forward_direct),
          // and at 16 channels hands the norm its statistics.
          if constexpr (std::decay_t<decltype(w)>::fused_stats) {
            const auto mu = detail::view_as_mut<P * N, 1>(w.mu.map().template leftCols<N>());
            if (Conv::forward_direct_stats(img.template middleCols<N>(b0), S(0.5), z, w.conv, S(St::Norm::eps),
                                           w.mu.data, w.rstd.data + std::ptrdiff_t(b0) * P)) {
              St::Norm::forward_cols_given(sp.norm, zc, mu, r, zc, y);
              return;
            }
          }
          if (!Conv::forward_direct(img.template middleCols<N>(b0), S(0.5), z, w.conv)) {
            auto x0 = shifted_input<N>(img, ws, b0);
            Conv::forward_prepared(sp.conv, x0, z, w.conv);
          }
        } else {
          Conv::forward_prepared(sp.conv, ws.template stage<I - 1>().y.map().template middleCols<N>(b0), z, w.conv);
        }
        St::Norm::forward_cols(sp.norm, zc, zc, r, y);
      });
    });
  }

  /// Backward given de = dL/de (out_size x B) and the img of the matching
  /// forward: g += dL/dparams (ACCUMULATES). ws must hold that forward's state.
  template <class X, class DE, int B>
  static void backward(const Params& p, const Eigen::MatrixBase<X>& img, Workspace<B>& ws,
                       const Eigen::MatrixBase<DE>& de, Grads& g) {
    static_assert(X::RowsAtCompileTime == in_size && DE::RowsAtCompileTime == out_size,
                  "ImageEncoder::backward: img must have Size*Size*Cin rows and de out_size rows.");
    static_assert(X::ColsAtCompileTime == B && DE::ColsAtCompileTime == B,
                  "ImageEncoder::backward: img, de and the workspace must have the same batch.");
    detail::static_for<0, num_stages, true>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      using St = Stage<I>;
      using Conv = typename St::Conv;
      constexpr int C = Conv::out_channels, P = Conv::P;
      auto& w = ws.template stage<I>();
      const auto& sp = p.template stage<I>();
      auto& sg = g.template stage<I>();
      Conv::prepare_backward(sp.conv, w.conv);
      detail::for_each_block<B, blk<B, I>>([&](auto n_, int b0) {
        constexpr int N = decltype(n_)::value;
        auto dz = w.dz.map().template leftCols<N>();
        const auto xh = detail::view_as<C, P * N>(w.xhat.map().template middleCols<N>(b0));
        const auto r = detail::view_as<P * N, 1>(w.rstd.map().template middleCols<N>(b0));
        const auto dzc = detail::view_as_mut<C, P * N>(dz);
        if constexpr (I + 1 == num_stages)
          St::Norm::template backward_cols<false>(sp.norm, xh, r, detail::view_as<C, P * N>(de.template middleCols<N>(b0)),
                                                  dzc, sg.norm);
        else
          St::Norm::template backward_cols<false>(
              sp.norm, xh, r, detail::view_as<C, P * N>(w.dy.map().template middleCols<N>(b0)), dzc, sg.norm);
        if constexpr (I == 0) {
          auto x0 = shifted_input<N>(img, ws, b0);
          Conv::backward_prepared(sp.conv, x0, dz, skip, sg.conv, w.conv);
        } else {
          auto& prev = ws.template stage<I - 1>();
          auto dprev = prev.dy.map().template middleCols<N>(b0);
          dprev.setZero();
          Conv::backward_prepared(sp.conv, prev.y.map().template middleCols<N>(b0), dz, dprev, sg.conv, w.conv);
        }
      });
      Conv::finish_backward(w.conv, sg.conv);
    });
  }

 private:
  /// x0 = img - 0.5 for the N images from b0, in the workspace's block scratch.
  template <int N, class X, int B>
  static auto shifted_input(const Eigen::MatrixBase<X>& img, Workspace<B>& ws, int b0) {
    auto x0 = ws.x0.map().template leftCols<N>();
    x0 = img.template middleCols<N>(b0).array() - S(0.5);
    return x0;
  }
};

}  // namespace pig::nn
