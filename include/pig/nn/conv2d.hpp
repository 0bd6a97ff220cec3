// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Conv2D<S, H, W, Cin, Cout>: kernel 4, stride 2, SAME padding, no bias, on
/// channels-last images (algo.md §2, the stages of `ImageEncoderResnet`).
///
/// Layout. An image is one column of H*W*Cin scalars in (h, w, c) order,
/// channel fastest; a batch is B such columns. The output has (H/2)*(W/2)*Cout
/// rows in the same order. Read as a matrix, a batch of B output columns is a
/// (Cout x (H/2)(W/2)B) column-major matrix: one column per output pixel.
///
/// Padding. TF/JAX SAME for kernel 4, stride 2 and even sizes: total padding
/// (H/2 - 1)*2 + 4 - H = 2, split 1 before and 1 after, so output pixel (i, j)
/// reads input rows 2i-1 .. 2i+2 and columns 2j-1 .. 2j+2, zero outside:
///
///     y[i,j,o] = sum_{kh,kw,c} w[o, (kh*4 + kw)*Cin + c] * x[2i-1+kh, 2j-1+kw, c]
///
/// Convolution as GEMM (gradients.md §5). im2col gathers, for every output
/// pixel, its 4x4xCin patch into a column of K = 16*Cin scalars; because the
/// image is channels-last, each of the 4 patch rows is one contiguous run of
/// 4*Cin input scalars. Then, for a block of Nb images,
///
///     Y (Cout x P*Nb) = W (Cout x K) * X_col (K x P*Nb)          P = (H/2)(W/2)
///
/// writes the output in its final layout (no transpose). The batch is cut into
/// blocks so that X_col (at most kPatchBytes) stays in cache between im2col and
/// the GEMM. The kernel layout (Cout x K), K = (kh, kw, cin), is JAX's HWIO
/// kernel read in row-major order, so checkpoints map without a transpose.
///
/// Winograd. Where the layer is wide enough (Cin >= 8, output sizes even) and
/// a call covers at least 4 output tiles of 2x2 (over its whole batch),
/// ConvAlgo::Auto computes the same convolution as a Winograd F(2x2, 2x2)
/// product instead (winograd_k4s2.hpp): 9/16 of the GEMM work, the same
/// result up to rounding. The encoder's first stage (3 channels) stays on
/// im2col's sum, which on an AVX-512 CPU runs without the patch matrix
/// (k4s2_direct.hpp: the same floats, faster). The 4-tile last
/// stage at batch 1 pays only with its transformed kernel packed once and
/// kept, as the agents and the controller do. Every one of these choices is
/// the dispatch table's (kernels/dispatch.hpp: Conv2D::Dispatch<B>, with the
/// thresholds and their reasons). ConvAlgo::Im2col and ConvAlgo::Winograd
/// force one form (tests compare the two).
///
/// The forward product's left operand, the kernel (or its 9 Winograd point
/// kernels), is packed for the GEMM kernel by prepare_forward
/// (pig::PackedLhs), once per call instead of once per block, and never
/// again by a caller that keeps its kernel fixed.
///
/// Follows the contract of layer.hpp. Cache<B> is forward's scratch (one batch
/// block: the patch matrix, or the Winograd transforms and the transformed
/// kernel); Workspace<B> is backward's (the patches are recomputed there:
/// cheaper than keeping 4x the input per image for the whole batch). A caller
/// that walks the batch in blocks itself (the image encoder) calls
/// prepare_forward once, then forward_prepared per block, and
/// prepare_backward / backward_prepared / finish_backward likewise, so that
/// the kernel is transformed once per pass and not once per block.

#include <Eigen/Core>
#include <algorithm>
#include <type_traits>

#include "pig/kernels/dispatch.hpp"
#include "pig/kernels/gemm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/layer.hpp"
#include "pig/kernels/k4s2_direct.hpp"
#include "pig/kernels/winograd_k4s2.hpp"

namespace pig::nn {

// ConvAlgo (Auto, Im2col, Winograd) is declared with the dispatch table
// (kernels/dispatch.hpp), which makes Auto's choice.

namespace detail {

/// The arithmetic form of a kernel-4, stride-2 layer of kind Kind for a call
/// over B images, shared by Conv2D and ConvTranspose2D (which runs its
/// Winograd form as the adjoint of a Conv2D): whether the Winograd form runs
/// and how many images one scratch block holds, both the dispatch table's
/// (dispatch::K4S2Choice), and that block's scratch. Wino is the layer's
/// WinogradK4S2.
template <class S, class Wino, dispatch::ConvKind Kind, int H, int W, int Cin, int Cout, ConvAlgo Algo>
struct ConvForm {
  /// The table's entry for a call over B images.
  template <int B>
  using Choice = dispatch::K4S2Choice<S, Kind, H, W, Cin, Cout, B, Algo>;
  template <int B>
  static constexpr bool winograd = Choice<B>::winograd;
  /// Images per scratch block for a batch of B.
  template <int B>
  static constexpr int block = Choice<B>::block;
  /// One image's patch matrix, K x P (Conv2D's im2col of its input,
  /// ConvTranspose2D's patch-space output before col2im).
  static constexpr int K = Choice<1>::K, P = Choice<1>::P;

  /// The im2col form's scratch: one block's patch matrix.
  template <int B>
  struct Patches {
    using Scalar = S;
    Tensor<S, K, P * block<B>> col;
    template <class F>
    void each(F&& f) {
      f("col", col);
    }
  };

  /// One block's scratch in the form a batch of B runs in.
  template <int B>
  using Scratch = std::conditional_t<winograd<B>, typename Wino::template Scratch<block<B>>, Patches<B>>;
};

/// Calls f(std::integral_constant<int, N>{}, first) for consecutive blocks of
/// Nb columns out of B, the last block holding the remainder B % Nb.
template <int B, int Nb, class F>
void for_each_block(F&& f) {
  static_assert(Nb > 0 && Nb <= B, "for_each_block: the block must hold 1..B columns.");
  constexpr int full = B / Nb, tail = B % Nb;
  for (int k = 0; k < full; ++k) f(std::integral_constant<int, Nb>{}, k * Nb);
  if constexpr (tail > 0) f(std::integral_constant<int, tail>{}, full * Nb);
}

/// Calls f(std::integral_constant<int, I>{}) for I = Begin .. End-1 (or in
/// reverse when Reverse), for walking the differently typed stages of a chain.
template <int Begin, int End, bool Reverse = false, class F>
void static_for(F&& f) {
  if constexpr (Begin < End) {
    if constexpr (Reverse) {
      f(std::integral_constant<int, End - 1>{});
      static_for<Begin, End - 1, true>(f);
    } else {
      f(std::integral_constant<int, Begin>{});
      static_for<Begin + 1, End, false>(f);
    }
  }
}

/// A fixed-size matrix type that is valid for every shape (row vectors must be
/// row-major in Eigen).
template <class S, int R, int C>
using Mat = Eigen::Matrix<S, R, C, (R == 1 && C != 1) ? Eigen::RowMajor : Eigen::ColMajor>;

/// Reads the contiguous storage of a column-major operand as an (R x C) matrix
/// (e.g. a batch of HWC images as a (channels x pixels) matrix).
template <int R, int C, class D>
Eigen::Map<const Mat<typename D::Scalar, R, C>> view_as(const Eigen::MatrixBase<D>& m) {
  static_assert(D::RowsAtCompileTime * D::ColsAtCompileTime == R * C, "view_as: the number of entries must match.");
  static_assert(static_cast<int>(Eigen::internal::traits<D>::Flags & Eigen::DirectAccessBit) != 0,
                "view_as: the operand needs direct storage access (a Map or a block of whole columns).");
  eigen_assert(m.innerStride() == 1 && (m.cols() == 1 || m.outerStride() == m.rows()));
  return Eigen::Map<const Mat<typename D::Scalar, R, C>>(m.derived().data());
}

/// Writable form of view_as.
template <int R, int C, class D>
Eigen::Map<Mat<typename D::Scalar, R, C>> view_as_mut(const Eigen::MatrixBase<D>& m) {
  static_assert(D::RowsAtCompileTime * D::ColsAtCompileTime == R * C, "view_as: the number of entries must match.");
  static_assert(static_cast<int>(Eigen::internal::traits<D>::Flags & Eigen::DirectAccessBit) != 0,
                "view_as: the operand needs direct storage access (a Map or a block of whole columns).");
  eigen_assert(m.innerStride() == 1 && (m.cols() == 1 || m.outerStride() == m.rows()));
  return Eigen::Map<Mat<typename D::Scalar, R, C>>(pig::out(m).data());
}

/// The patch geometry of a kernel-4, stride-2 convolution with one pixel of
/// zero padding on each side, on one (H, W, C) channels-last image. Patch
/// (i, j), i < H/2, j < W/2, is a column of K = 16*C scalars with entry
/// (kh*4 + kw)*C + c equal to x[2i-1+kh, 2j-1+kw, c] (0 outside the image).
/// Conv2D gathers with it; ConvTranspose2D scatters with it on its output.
template <class S, int H, int W, int C>
struct K4S2Patches {
  static_assert(H % 2 == 0 && W % 2 == 0 && H >= 2 && W >= 2, "kernel 4 stride 2 SAME needs even image sizes.");
  static constexpr int Ho = H / 2, Wo = W / 2, P = Ho * Wo, K = 16 * C, image_size = H * W * C;

  /// col (K x P) = patches of x (image_size), every entry written.
  static void im2col(const S* x, S* col) {
    for (int i = 0; i < Ho; ++i)
      for (int j = 0; j < Wo; ++j) {
        S* dst = col + static_cast<std::ptrdiff_t>(i * Wo + j) * K;
        for (int kh = 0; kh < 4; ++kh, dst += 4 * C) {
          const int h = 2 * i - 1 + kh;
          if (h < 0 || h >= H) {
            vec<4 * C>(dst).setZero();
            continue;
          }
          // Image columns 2j-1 .. 2j+2, clipped at the left and right borders.
          const S* row = x + static_cast<std::ptrdiff_t>(h * W) * C;
          if (j > 0 && j < Wo - 1) {
            vec<4 * C>(dst) = cvec<4 * C>(row + (2 * j - 1) * C);
          } else if constexpr (Wo == 1) {
            vec<C>(dst).setZero();
            vec<2 * C>(dst + C) = cvec<2 * C>(row);
            vec<C>(dst + 3 * C).setZero();
          } else if (j == 0) {
            vec<C>(dst).setZero();
            vec<3 * C>(dst + C) = cvec<3 * C>(row);
          } else {
            vec<3 * C>(dst) = cvec<3 * C>(row + (2 * j - 1) * C);
            vec<C>(dst + 3 * C).setZero();
          }
        }
      }
  }

  /// x (image_size) += the adjoint of im2col applied to col (K x P): every
  /// patch entry is added back to the pixel it was read from; padding drops.
  static void col2im_add(const S* col, S* x) {
    for (int i = 0; i < Ho; ++i)
      for (int j = 0; j < Wo; ++j) {
        const S* src = col + static_cast<std::ptrdiff_t>(i * Wo + j) * K;
        for (int kh = 0; kh < 4; ++kh, src += 4 * C) {
          const int h = 2 * i - 1 + kh;
          if (h < 0 || h >= H) continue;
          S* row = x + static_cast<std::ptrdiff_t>(h * W) * C;
          if (j > 0 && j < Wo - 1) {
            vec<4 * C>(row + (2 * j - 1) * C) += cvec<4 * C>(src);
          } else if constexpr (Wo == 1) {
            vec<2 * C>(row) += cvec<2 * C>(src + C);
          } else if (j == 0) {
            vec<3 * C>(row) += cvec<3 * C>(src + C);
          } else {
            vec<3 * C>(row + (2 * j - 1) * C) += cvec<3 * C>(src);
          }
        }
      }
  }

 private:
  // Fixed-length runs: Eigen unrolls and vectorises them (no memcpy calls).
  template <int N>
  static Eigen::Map<Eigen::Matrix<S, N, 1>> vec(S* p) {
    return Eigen::Map<Eigen::Matrix<S, N, 1>>(p);
  }
  template <int N>
  static Eigen::Map<const Eigen::Matrix<S, N, 1>> cvec(const S* p) {
    return Eigen::Map<const Eigen::Matrix<S, N, 1>>(p);
  }
};

}  // namespace detail

template <class S, int H, int W, int Cin, int Cout, ConvAlgo Algo = ConvAlgo::Auto>
struct Conv2D {
  static_assert(Cin > 0 && Cout > 0, "Conv2D: channel counts must be positive.");
  using Scalar = S;
  using Geometry = detail::K4S2Patches<S, H, W, Cin>;
  using Wino = detail::WinogradK4S2<S, H, W, Cin, Cout>;
  static_assert(Algo != ConvAlgo::Winograd || Wino::applicable,
                "Conv2D: the Winograd form needs image sizes that are multiples of 4.");
  static constexpr int Ho = H / 2, Wo = W / 2;
  static constexpr int P = Geometry::P;  ///< output pixels per image
  static constexpr int K = Geometry::K;  ///< patch length 16 * Cin
  static constexpr int in_size = H * W * Cin;
  static constexpr int out_size = P * Cout;
  static constexpr int in_channels = Cin, out_channels = Cout;

 private:
  using Form = detail::ConvForm<S, Wino, dispatch::ConvKind::Conv2D, H, W, Cin, Cout, Algo>;

 public:
  /// The dispatch table's entry for a call over B images (kernels/dispatch.hpp):
  /// the form, the reason, and what runs on this CPU. The members below are its.
  template <int B>
  using Dispatch = typename Form::template Choice<B>;
  /// Whether a batch of B runs in the Winograd form (for Auto: 4x4 stride 2,
  /// H and W multiples of 4, Cin >= 8 and at least 4 output tiles per call).
  template <int B>
  static constexpr bool winograd = Form::template winograd<B>;
  /// Images per scratch block for a batch of B.
  template <int B>
  static constexpr int block = Form::template block<B>;

  struct Params {
    using Scalar = S;
    Tensor<S, Cout, K> w;  // (cout, 16 cin), column (kh*4 + kw)*cin + c
    template <class F>
    void each(F&& f) {
      f("w", w);
    }
  };
  struct Grads : Params {};

  /// The im2col form's kernel W (Cout x K) packed for the block product over
  /// P Nb patch columns (pig::PackedLhs).
  template <int B>
  using KernelPack = PackedLhs<S, Cout, K, P * block<B>>;
  /// The im2col form's forward without the patch matrix, in AVX-512, with the
  /// same floats (k4s2_direct.hpp): float layers of few input channels (the
  /// encoder's first stage) whose kernel is packed in sgemm's panels. It works
  /// in the patch scratch, which it fits.
  using Direct = detail::K4S2Direct<H, W, Cin, Cout>;
  /// Whether a batch of B runs the direct form where the CPU has AVX-512F.
  template <int B>
  static constexpr bool direct = Dispatch<B>::direct;
  /// Whether the direct form can also hand a following ChannelNorm its
  /// statistics (forward_direct_stats): 16 output channels.
  template <int B>
  static constexpr bool direct_stats = Dispatch<B>::direct_stats;
  /// The forward's packed kernel: KernelPack, or the 9 Winograd point kernels.
  template <int B>
  static constexpr int packed_kernel_size() {
    if constexpr (winograd<B>)
      return Wino::template packed_kernel_size<block<B>>;
    else
      return KernelPack<B>::size;
  }

  /// Forward's scratch for one batch block, and the kernel packed by
  /// prepare_forward; its batch B fixes the form.
  template <int B>
  struct Cache : Form::template Scratch<B> {
    using Scalar = S;
    Tensor<S, packed_kernel_size<B>()> kp;
    template <class F>
    void each(F&& f) {
      Form::template Scratch<B>::each(f);
      f("kp", kp);
    }
  };
  /// Backward's scratch (the same).
  template <int B>
  struct Workspace : Cache<B> {};

  /// Truncated-normal fan-avg kernel (DreamerV3 2023 `winit: normal`), fans
  /// of the 4x4 kernel: fan_in = 16 Cin, fan_out = 16 Cout (algo.md §1).
  static void init(Params& p, Rng& rng, double scale = 1) { init_normal_fan_avg(p.w, K, 16 * Cout, scale, rng); }

  /// y = conv(x), x: (in_size x B), y: (out_size x B), overwritten.
  template <class X, class Y, int CB>
  static void forward(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y, Cache<CB>& c) {
    prepare_forward(p, c);
    forward_prepared(p, x, y, c);
  }

  /// Packs the kernel into c for the block products (Winograd form: after
  /// transforming it). forward_prepared reads only the packed copy, so a
  /// caller whose kernel does not change (a deployed controller) prepares
  /// once and skips the per-call packing, which at batch 1 costs about as
  /// much as the product.
  template <int CB>
  static void prepare_forward(const Params& p, Cache<CB>& c) {
    if constexpr (winograd<CB>) {
      Wino::transform_kernel(p.w.map(), c.u.data);
      Wino::template pack_kernel<block<CB>>(c.u.data, c.kp.data);
    } else {
      KernelPack<CB>::pack(p.w.map(), c.kp.data);
    }
  }

  /// forward after prepare_forward with the same kernel and c (p's kernel is
  /// not read again).
  template <class X, class Y, int CB>
  static void forward_prepared(const Params&, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y,
                               Cache<CB>& c) {
    constexpr int B = check_shapes<X, Y>();
    constexpr int Nb = B < block<CB> ? B : block<CB>;
    detail::for_each_block<B, Nb>([&](auto n_, int b0) {
      constexpr int N = decltype(n_)::value;
      if constexpr (winograd<CB>) {
        Wino::template transform_input<N>(x.derived().data() + std::ptrdiff_t(b0) * x.outerStride(), x.outerStride(),
                                          c.v.data);
        Wino::template multiply_packed<block<CB>, N>(c.kp.data, c.v.data, c.m.data);
        Wino::template transform_output<N, false>(c.m.data, out(y).data() + std::ptrdiff_t(b0) * y.outerStride(),
                                                  y.outerStride());
      } else {
        if (forward_direct(x.template middleCols<N>(b0), S(0), out(y).template middleCols<N>(b0), c)) return;
        Eigen::Map<detail::Mat<S, K, P * N>, Eigen::AlignedMax> col(c.col.data);
        gather<N>(x.template middleCols<N>(b0), col);
        //   Y_blk (cout x P N) = W (cout x K) * col (K x P N)
        KernelPack<CB>::product(detail::view_as_mut<Cout, P * N>(out(y).template middleCols<N>(b0)), c.kp.data, col);
      }
    });
  }

  /// y = conv(x - shift) in the direct form (k4s2_direct.hpp), after
  /// prepare_forward with c, where that form runs (direct<CB> and an AVX-512
  /// CPU); elsewhere it returns false and writes nothing. forward_prepared
  /// takes it with shift = 0; the image encoder's first stage passes its
  /// centring (0.5) here instead of writing img - 0.5 out first. x and y are
  /// one block of at most block<CB> images.
  template <class X, class Y, int CB>
  static bool forward_direct(const Eigen::MatrixBase<X>& x, S shift, const Eigen::MatrixBase<Y>& y, Cache<CB>& c) {
    check_shapes<X, Y>();
    if constexpr (direct<CB>) {
      if (Dispatch<CB>::runs() == dispatch::ConvForm::Direct) {
        run_direct<false>(x, shift, y, c, nullptr, nullptr, S(0));
        return true;
      }
    }
    return false;
  }

  /// forward_direct that also writes, for every output pixel of each image,
  /// the mean and 1/sqrt(var + eps) of its Cout channels: the statistics
  /// ChannelNorm<S, Cout, P> computes from y (channel_stats.hpp), with its
  /// floats. mu and rstd hold P floats per image, image b from b * P on.
  /// Where the direct form or its statistics do not run (Cout other than 16,
  /// no AVX-512, Stats16 not exact) it returns false and writes nothing.
  template <class X, class Y, int CB>
  static bool forward_direct_stats(const Eigen::MatrixBase<X>& x, S shift, const Eigen::MatrixBase<Y>& y,
                                   Cache<CB>& c, S eps, S* mu, S* rstd) {
    check_shapes<X, Y>();
    if constexpr (direct_stats<CB>) {
      if (Dispatch<CB>::template stats_run<detail::Stats16>()) {
        run_direct<true>(x, shift, y, c, mu, rstd, eps);
        return true;
      }
    }
    return false;
  }

  /// Backward of y = conv(x) given dy:
  ///
  ///     dW += dY * col^T             (cout x K) = (cout x P B) (P B x K)
  ///     dx += col2im(W^T * dY)       (K x P B) scattered back onto the pixels
  ///
  /// (or their Winograd forms). dx and g accumulate; either may be
  /// pig::nn::skip (the encoder's first stage skips dx: no gradient flows
  /// into the image).
  template <class X, class DY, class DX, class G, int CB>
  static void backward(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<DY>& dy,
                       const DX& dx, G& g, Workspace<CB>& ws) {
    prepare_backward(p, ws);
    backward_prepared(p, x, dy, dx, g, ws);
    finish_backward(ws, g);
  }

  /// Transforms the kernel and zeroes its transformed gradient (Winograd form).
  template <int CB>
  static void prepare_backward(const Params& p, Workspace<CB>& ws) {
    if constexpr (winograd<CB>) {
      Wino::transform_kernel(p.w.map(), ws.u.data);
      ws.du.flat().setZero();
    }
  }

  /// backward's per-block work, after prepare_backward; the kernel gradient
  /// reaches g at finish_backward (Winograd form) or here (im2col).
  template <class X, class DY, class DX, class G, int CB>
  static void backward_prepared(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<DY>& dy,
                                const DX& dx, G& g, Workspace<CB>& ws) {
    constexpr int B = check_shapes<X, DY>();
    constexpr int Nb = B < block<CB> ? B : block<CB>;
    if constexpr (!is_skip_v<DX>)
      static_assert(DX::RowsAtCompileTime == in_size && DX::ColsAtCompileTime == B,
                    "Conv2D::backward: dx must have the shape of x (in_size x batch).");
    if constexpr (!is_skip_v<G>)
      static_assert(std::is_same_v<G, Grads>, "Conv2D::backward: g must be this layer's Grads or pig::nn::skip.");
    detail::for_each_block<B, Nb>([&](auto n_, int b0) {
      constexpr int N = decltype(n_)::value;
      if constexpr (winograd<CB>) {
        Wino::template output_adjoint<N>(dy.derived().data() + std::ptrdiff_t(b0) * dy.outerStride(),
                                         dy.outerStride(), ws.m.data);
        if constexpr (!is_skip_v<G>) {
          Wino::template transform_input<N>(x.derived().data() + std::ptrdiff_t(b0) * x.outerStride(),
                                            x.outerStride(), ws.v.data);
          Wino::template multiply_kernel_grad<N>(ws.m.data, ws.v.data, ws.du.data);
        }
        if constexpr (!is_skip_v<DX>) {
          Wino::template multiply_adjoint<N>(ws.u.data, ws.m.data, ws.v.data);
          Wino::template input_adjoint_add<N>(ws.v.data, out(dx).data() + std::ptrdiff_t(b0) * dx.outerStride(),
                                              dx.outerStride());
        }
      } else {
        Eigen::Map<detail::Mat<S, K, P * N>, Eigen::AlignedMax> col(ws.col.data);
        const auto dY = detail::view_as<Cout, P * N>(dy.template middleCols<N>(b0));
        if constexpr (!is_skip_v<G>) {
          gather<N>(x.template middleCols<N>(b0), col);
          gemm(g.w.map(), dY, col.transpose(), S(1), S(1));
        }
        if constexpr (!is_skip_v<DX>) {
          gemm(col, p.w.map().transpose(), dY);
          scatter_add<N>(col, out(dx).template middleCols<N>(b0));
        }
      }
    });
  }

  /// g.w += the kernel gradient gathered since prepare_backward (Winograd form).
  template <class G, int CB>
  static void finish_backward(Workspace<CB>& ws, G& g) {
    if constexpr (winograd<CB> && !is_skip_v<G>) Wino::kernel_adjoint_add(ws.du.data, g.w.map());
  }

  /// The uniform-contract form (layer.hpp): y is not needed.
  template <class X, class Y, class DY, class DX, class G, int CB>
  static void backward(const Params& p, const Cache<CB>&, Workspace<CB>& ws, const Eigen::MatrixBase<X>& x,
                       const Eigen::MatrixBase<Y>&, const Eigen::MatrixBase<DY>& dy, const DX& dx, G& g) {
    backward(p, x, dy, dx, g, ws);
  }

  /// col (K x P N) = im2col of N images.
  template <int N, class X, class Col>
  static void gather(const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Col>& col) {
    for (int b = 0; b < N; ++b)
      Geometry::im2col(x.derived().data() + static_cast<std::ptrdiff_t>(b) * x.outerStride(),
                       out(col).data() + static_cast<std::ptrdiff_t>(b) * K * P);
  }
  /// dx (in_size x N) += col2im(col).
  template <int N, class Col, class DX>
  static void scatter_add(const Eigen::MatrixBase<Col>& col, const Eigen::MatrixBase<DX>& dx) {
    for (int b = 0; b < N; ++b)
      Geometry::col2im_add(col.derived().data() + static_cast<std::ptrdiff_t>(b) * K * P,
                           out(dx).data() + static_cast<std::ptrdiff_t>(b) * dx.outerStride());
  }

 private:
  /// The direct form over one block of images (forward_direct, and with
  /// Stats forward_direct_stats): image b of x, y, mu and rstd in turn.
  template <bool Stats, class X, class Y, int CB>
  static void run_direct(const Eigen::MatrixBase<X>& x, S shift, const Eigen::MatrixBase<Y>& y, Cache<CB>& c,
                         S* mu, S* rstd, S eps) {
    constexpr int N = X::ColsAtCompileTime;
    static_assert(N <= block<CB>, "Conv2D::forward_direct: one block of images at most");
    for (int b = 0; b < N; ++b)
      Direct::template forward<Stats>(x.derived().data() + std::ptrdiff_t(b) * x.outerStride(), shift, c.kp.data,
                                      c.col.data, out(y).data() + std::ptrdiff_t(b) * y.outerStride(),
                                      Stats ? mu + std::ptrdiff_t(b) * P : nullptr,
                                      Stats ? rstd + std::ptrdiff_t(b) * P : nullptr, eps);
  }

  template <class X, class Y>
  static constexpr int check_shapes() {
    static_assert(std::is_same_v<typename X::Scalar, S> && std::is_same_v<typename Y::Scalar, S>,
                  "Conv2D: operands must have the layer's scalar type.");
    static_assert(X::RowsAtCompileTime == in_size, "Conv2D: the input must have H*W*Cin rows.");
    static_assert(Y::RowsAtCompileTime == out_size, "Conv2D: the output must have (H/2)*(W/2)*Cout rows.");
    static_assert(int(X::ColsAtCompileTime) == int(Y::ColsAtCompileTime) && X::ColsAtCompileTime != Eigen::Dynamic,
                  "Conv2D: input and output must have the same compile-time batch (column count).");
    return X::ColsAtCompileTime;
  }
};

}  // namespace pig::nn
