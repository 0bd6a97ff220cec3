// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// ImageDecoder<S, Depth, Feat, Size, Cout, MinRes, Algo>: DreamerV3 2023
/// `ImageDecoderResnet` with `cnn_blocks: 0` (algo.md §2):
///
///     x = Linear(f) + b  -> (MinRes, MinRes, Depth * 2^(n-1))    no norm, no act
///     stage i = 0 .. n-2: x = silu(LN_c(ConvT(x; Depth * 2^(n-2-i) channels, k4, s2, SAME, no bias)))
///     stage n-1:          x = ConvT(x; Cout channels, k4, s2, SAME, bias)
///     img = x + 0.5                                              (Size, Size, Cout)
///
/// with n = log2(Size / MinRes). For depth 32: 4²x256 -> 8²x128 -> 16²x64 ->
/// 32²x32 -> 64²x3. The loss is MSEDist(img, 3 dims, 'sum'):
/// -log p = sum over (h, w, c) of (img - target)^2 (sum_squares_loss).
/// ConvT padding and kernel orientation: conv_transpose2d.hpp.
///
/// Batches are columns: f (Feat x B), img (Size*Size*Cout x B). As in the
/// encoder, each stage runs in batch blocks (conv GEMM or its Winograd form,
/// Algo as in the encoder, then LN + SiLU while the block is in cache),
/// backward walks the stages in reverse per block,
/// and Workspace<B> (heap, allocated once) holds every intermediate, so
/// forward and backward allocate nothing. Backward returns dL/df (+=), which
/// flows into the RSSM features.

#include <Eigen/Core>
#include <tuple>
#include <type_traits>
#include <utility>

#include "pig/kernels/gemm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/channel_norm.hpp"
#include "pig/nn/conv_transpose2d.hpp"
#include "pig/nn/dense.hpp"
#include "pig/nn/image_encoder.hpp"
#include "pig/nn/layer.hpp"

namespace pig::nn {

template <class S, int Depth, int Feat, int Size = 64, int Cout = 3, int MinRes = 4, ConvAlgo Algo = ConvAlgo::Auto>
struct ImageDecoder {
  static_assert(Size > MinRes && (Size & (Size - 1)) == 0 && (MinRes & (MinRes - 1)) == 0,
                "ImageDecoder: Size and MinRes must be powers of two with Size > MinRes.");
  using Scalar = S;
  static constexpr int num_stages = detail::log2_exact(Size / MinRes);
  static constexpr int in_size = Feat;
  static constexpr int out_size = Size * Size * Cout;
  static constexpr int top_channels = Depth << (num_stages - 1);
  using Linear = Dense<S, Feat, MinRes * MinRes * top_channels, true>;

  /// The layers of stage I (the norm is unused by the last stage).
  template <int I>
  struct Stage {
    static constexpr bool last = I + 1 == num_stages;
    static constexpr int size = MinRes << I;  ///< input height and width
    static constexpr int cin = Depth << (num_stages - 1 - I);
    static constexpr int cout = last ? Cout : (Depth << (last ? 0 : num_stages - 2 - I));
    using Conv = ConvTranspose2D<S, size, size, cin, cout, last, Algo>;
    using Norm = ChannelNorm<S, cout, 4 * size * size, true>;
    static constexpr bool normed = !last;
    template <int>
    static constexpr bool fused_stats = false;  // the statistics come from the norm (image_encoder.hpp)
  };

  /// Parameters (or, with Grad, gradients) of stage I: conv.w (conv.b on the
  /// last stage), norm.scale and norm.bias on the others.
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
  /// Tensors "linear.w", "linear.b", "stages.<i>.conv.w", "stages.<i>.norm.*", "stages.<n-1>.conv.b".
  struct Params {
    using Scalar = S;
    typename Linear::Params linear;
    detail::IndexedTupleSet<S, num_stages, ParamsAt> stages;
    template <class F>
    void each(F&& f) {
      f("linear", linear);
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
    typename Linear::Grads linear;
    detail::IndexedTupleSet<S, num_stages, GradsAt> stages;
    template <class F>
    void each(F&& f) {
      f("linear", linear);
      f("stages", stages);
    }
    template <int I>
    StageSet<I, true>& stage() { return std::get<I>(stages.items); }
  };

  /// Activations and scratch of stage I for a batch of B (the last stage,
  /// without norm, writes img and keeps nothing of its own but the conv's scratch).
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
    Tensor<S, Linear::out_size, B> a0;   // (MinRes²·top, batch) Linear output = stage 0 input
    Tensor<S, Linear::out_size, B> da0;  // (MinRes²·top, batch) dL/da0
    detail::IndexedTupleSet<S, num_stages, WorkAt<B>::template type> stages;
    Workspace() { warm_up_gemm<S>(); }
    template <class F>
    void each(F&& f) {
      f("a0", a0);
      f("da0", da0);
      f("stages", stages);
    }
    template <int I>
    StageWork<B, I>& stage() { return std::get<I>(stages.items); }
  };

  /// Linear and the last ConvT: uniform fan-avg (outscale 1), biases 0; hidden
  /// ConvTs truncated-normal fan-avg; LN scale 1 / bias 0 (algo.md §1, §2).
  static void init(Params& p, Rng& rng) {
    Linear::init_output(p.linear, rng, 1);
    detail::static_for<0, num_stages>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      if constexpr (Stage<I>::last) {
        Stage<I>::Conv::init_output(p.template stage<I>().conv, rng, 1);
      } else {
        Stage<I>::Conv::init(p.template stage<I>().conv, rng);
        Stage<I>::Norm::init(p.template stage<I>().norm, rng);
      }
    });
  }

  /// img = decoder(f). f: (Feat x B); img: (Size*Size*Cout x B), overwritten.
  template <class F, class Y, int B>
  static void forward(const Params& p, const Eigen::MatrixBase<F>& f, const Eigen::MatrixBase<Y>& img_,
                      Workspace<B>& ws) {
    static_assert(F::RowsAtCompileTime == Feat && Y::RowsAtCompileTime == out_size,
                  "ImageDecoder::forward: f must have Feat rows and img Size*Size*Cout rows.");
    static_assert(F::ColsAtCompileTime == B && Y::ColsAtCompileTime == B,
                  "ImageDecoder::forward: f, img and the workspace must have the same batch.");
    Y& img = out(img_);
    //   a0 = W f + b     (one GEMM over the batch), read as (MinRes, MinRes, top) images
    Linear::forward(p.linear, f, ws.a0.map());
    detail::static_for<0, num_stages>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      using St = Stage<I>;
      using Conv = typename St::Conv;
      auto& w = ws.template stage<I>();
      const auto& sp = p.template stage<I>();
      Conv::prepare_forward(sp.conv, w.conv);
      detail::for_each_block<B, blk<B, I>>([&](auto n_, int b0) {
        constexpr int N = decltype(n_)::value;
        const auto x = input_block<I, N>(ws, b0);
        if constexpr (St::last) {
          auto yb = img.template middleCols<N>(b0);
          Conv::forward_prepared(sp.conv, x, yb, w.conv);
          yb.array() += S(0.5);
        } else {
          constexpr int C = St::cout, P = 4 * St::size * St::size;
          auto z = w.xhat.map().template middleCols<N>(b0);
          Conv::forward_prepared(sp.conv, x, z, w.conv);
          const auto zc = detail::view_as_mut<C, P * N>(z);
          St::Norm::forward_cols(sp.norm, zc, zc, detail::view_as_mut<P * N, 1>(w.rstd.map().template middleCols<N>(b0)),
                                 detail::view_as_mut<C, P * N>(w.y.map().template middleCols<N>(b0)));
        }
      });
    });
  }

  /// Backward given dimg = dL/dimg (Size*Size*Cout x B) and the f of the
  /// matching forward: df += dL/df, g += dL/dparams (both ACCUMULATE; df may
  /// be pig::nn::skip). ws must hold that forward's state.
  template <class F, class DY, class DF, int B>
  static void backward(const Params& p, const Eigen::MatrixBase<F>& f, Workspace<B>& ws,
                       const Eigen::MatrixBase<DY>& dimg, const DF& df, Grads& g) {
    static_assert(F::RowsAtCompileTime == Feat && DY::RowsAtCompileTime == out_size,
                  "ImageDecoder::backward: f must have Feat rows and dimg Size*Size*Cout rows.");
    static_assert(F::ColsAtCompileTime == B && DY::ColsAtCompileTime == B,
                  "ImageDecoder::backward: f, dimg and the workspace must have the same batch.");
    detail::static_for<0, num_stages, true>([&](auto i_) {
      constexpr int I = decltype(i_)::value;
      using St = Stage<I>;
      using Conv = typename St::Conv;
      auto& w = ws.template stage<I>();
      const auto& sp = p.template stage<I>();
      auto& sg = g.template stage<I>();
      Conv::prepare_backward(sp.conv, w.conv);
      detail::for_each_block<B, blk<B, I>>([&](auto n_, int b0) {
        constexpr int N = decltype(n_)::value;
        const auto x = input_block<I, N>(ws, b0);
        auto dx = input_grad_block<I, N>(ws, b0);
        dx.setZero();
        if constexpr (St::last) {
          Conv::backward_prepared(sp.conv, x, dimg.template middleCols<N>(b0), dx, sg.conv, w.conv);
        } else {
          constexpr int C = St::cout, P = 4 * St::size * St::size;
          auto dz = w.dz.map().template leftCols<N>();
          St::Norm::template backward_cols<false>(
              sp.norm, detail::view_as<C, P * N>(w.xhat.map().template middleCols<N>(b0)),
              detail::view_as<P * N, 1>(w.rstd.map().template middleCols<N>(b0)),
              detail::view_as<C, P * N>(w.dy.map().template middleCols<N>(b0)), detail::view_as_mut<C, P * N>(dz),
              sg.norm);
          Conv::backward_prepared(sp.conv, x, dz, dx, sg.conv, w.conv);
        }
      });
      Conv::finish_backward(w.conv, sg.conv);
    });
    //   df += W^T da0,  dW += da0 f^T,  db += sum_j da0
    Linear::backward(p.linear, f, ws.da0.map(), df, g.linear);
  }

  /// Sum-of-squares reconstruction loss (MSEDist 'sum', algo.md §2) over the
  /// whole batch: returns sum (pred - target)^2 and writes dpred = scale * 2 (pred - target),
  /// the gradient of scale * loss (scale = 1 / (B T) for a batch mean).
  template <class Y, class T, class D>
  static S sum_squares_loss(const Eigen::MatrixBase<Y>& pred, const Eigen::MatrixBase<T>& target,
                            const Eigen::MatrixBase<D>& dpred, S scale = 1) {
    static_assert(Y::RowsAtCompileTime == out_size && T::RowsAtCompileTime == out_size &&
                      D::RowsAtCompileTime == out_size,
                  "ImageDecoder::sum_squares_loss: operands must have Size*Size*Cout rows.");
    out(dpred) = (S(2) * scale) * (pred - target);
    return (pred - target).squaredNorm();
  }

 private:
  /// Input of stage I for the N images from b0: the Linear output or the previous stage's output.
  template <int I, int N, int B>
  static auto input_block(Workspace<B>& ws, int b0) {
    if constexpr (I == 0)
      return ws.a0.map().template middleCols<N>(b0);
    else
      return ws.template stage<I - 1>().y.map().template middleCols<N>(b0);
  }
  template <int I, int N, int B>
  static auto input_grad_block(Workspace<B>& ws, int b0) {
    if constexpr (I == 0)
      return ws.da0.map().template middleCols<N>(b0);
    else
      return ws.template stage<I - 1>().dy.map().template middleCols<N>(b0);
  }
};

}  // namespace pig::nn
