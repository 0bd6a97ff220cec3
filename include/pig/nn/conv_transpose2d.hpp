// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// ConvTranspose2D<S, H, W, Cin, Cout, Bias>: kernel 4, stride 2, SAME, on
/// channels-last images; (H, W, Cin) -> (2H, 2W, Cout) (algo.md §2, the
/// stages of `ImageDecoderResnet`).
///
/// Padding. JAX `lax.conv_transpose(x, k, (2, 2), 'SAME')` (Haiku
/// Conv2DTranspose, transpose_kernel=False) dilates x by 2 and pads it by
/// (2, 2) per axis (pad_len = k + s - 2 = 4, split ceil/floor), then runs a
/// stride-1 correlation with the 4x4 kernel, so out = 2 * in. Written as a
/// scatter, input pixel i adds into output pixels o = 2i + 2 - k, k = 0..3.
/// We index our kernel taps by t = 3 - k, i.e.
///
///     y[2i-1+th, 2j-1+tw, o] += sum_c w[(th*4 + tw)*Cout + o, c] * x[i, j, c]   (+ b[o])
///
/// dropping outputs outside [0, 2H) x [0, 2W). Our tap (th, tw) is JAX's
/// kernel entry (3-th, 3-tw) (flipped on both spatial axes); the scatter is
/// exactly the adjoint of Conv2D's SAME gather on the (2H, 2W) output grid,
/// which is how TF's conv2d_transpose defines it (no flip there).
///
/// As GEMM (gradients.md §5), for a block of Nb images with P = H*W input pixels:
///
///     Q (16 Cout x P Nb) = Wt (16 Cout x Cin) * X (Cin x P Nb)
///     Y = col2im(Q)                     (the Conv2D patch geometry on the output)
///
/// and backward is the mirror image: Q = im2col(dY), dWt += Q X^T, dX += Wt^T Q.
/// Winograd. The layer is the adjoint of Conv2D<S, 2H, 2W, Cout, Cin> with
/// kernel Wt^T, so its Winograd form (ConvAlgo::Auto where Cout >= 8, H and W
/// are even and a call covers at least 64 tiles) runs that convolution's
/// transforms backwards: forward is Conv2D's input gradient, the input
/// gradient is Conv2D's forward, and the kernel gradients coincide
/// (winograd_k4s2.hpp). The decoder's last stage (3 channels) stays on im2col.
/// The choice and its thresholds are the dispatch table's
/// (kernels/dispatch.hpp: ConvTranspose2D::Dispatch<B>).
///
/// Follows the contract of layer.hpp; Cache<B> and Workspace<B> are the Q
/// scratch of one batch block, or the Winograd transforms (forward,
/// backward). prepare_forward / forward_prepared and prepare_backward /
/// backward_prepared / finish_backward split a pass for callers that walk the
/// batch in blocks (the image decoder), as in Conv2D.

#include <Eigen/Core>
#include <type_traits>

#include "pig/kernels/gemm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/conv2d.hpp"
#include "pig/nn/layer.hpp"

namespace pig::nn {

template <class S, int H, int W, int Cin, int Cout, bool Bias = false, ConvAlgo Algo = ConvAlgo::Auto>
struct ConvTranspose2D {
  static_assert(H > 0 && W > 0 && Cin > 0 && Cout > 0, "ConvTranspose2D: sizes must be positive.");
  using Scalar = S;
  /// Patch geometry on the (2H, 2W, Cout) output: patch (i, j) <-> input pixel (i, j).
  using Geometry = detail::K4S2Patches<S, 2 * H, 2 * W, Cout>;
  /// The Winograd form of the convolution this layer is the adjoint of.
  using Wino = detail::WinogradK4S2<S, 2 * H, 2 * W, Cout, Cin>;
  static_assert(Algo != ConvAlgo::Winograd || Wino::applicable,
                "ConvTranspose2D: the Winograd form needs even input sizes.");
  static constexpr int P = H * W;        ///< input pixels per image
  static constexpr int K = Geometry::K;  ///< 16 * Cout
  static constexpr int in_size = H * W * Cin;
  static constexpr int out_size = 4 * H * W * Cout;
  static constexpr int in_channels = Cin, out_channels = Cout;
  static constexpr bool has_bias = Bias;

 private:
  using Form = detail::ConvForm<S, Wino, dispatch::ConvKind::ConvTranspose2D, H, W, Cin, Cout, Algo>;

 public:
  /// The dispatch table's entry for a call over B images (kernels/dispatch.hpp).
  template <int B>
  using Dispatch = typename Form::template Choice<B>;
  /// Whether a batch of B runs in the Winograd form.
  template <int B>
  static constexpr bool winograd = Form::template winograd<B>;
  /// Images per scratch block for a batch of B.
  template <int B>
  static constexpr int block = Form::template block<B>;

  struct Params {
    using Scalar = S;
    Tensor<S, K, Cin> w;  // (16 cout, cin), row (th*4 + tw)*cout + o
    Tensor<S, Cout> b;    // (cout); unbound and unused when !Bias
    template <class F>
    void each(F&& f) {
      f("w", w);
      if constexpr (Bias) f("b", b);
    }
  };
  struct Grads : Params {};

  /// Forward's scratch for one batch block (im2col form: the patch-space
  /// output Q in `col`); its batch B fixes the form.
  template <int B>
  struct Cache : Form::template Scratch<B> {};
  template <int B>
  struct Workspace : Cache<B> {};

  /// Hidden stages: truncated-normal fan-avg (fan_in 16 Cin, fan_out 16 Cout), b = 0.
  static void init(Params& p, Rng& rng, double scale = 1) {
    init_normal_fan_avg(p.w, 16 * Cin, K, scale, rng);
    if constexpr (Bias) p.b.flat().setZero();
  }
  /// The decoder's output stage: uniform fan-avg times outscale (algo.md §2), b = 0.
  static void init_output(Params& p, Rng& rng, double outscale = 1) {
    init_uniform_fan_avg(p.w, 16 * Cin, K, outscale, rng);
    if constexpr (Bias) p.b.flat().setZero();
  }

  /// y = conv_transpose(x) (+ b), x: (in_size x B), y: (out_size x B), overwritten.
  template <class X, class Y, int CB>
  static void forward(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y, Cache<CB>& c) {
    prepare_forward(p, c);
    forward_prepared(p, x, y, c);
  }

  /// Transforms the kernel into c (Winograd form; nothing for im2col).
  template <int CB>
  static void prepare_forward(const Params& p, Cache<CB>& c) {
    if constexpr (winograd<CB>) Wino::transform_kernel(p.w.map().transpose(), c.u.data);
  }

  /// forward after prepare_forward with the same p and c.
  template <class X, class Y, int CB>
  static void forward_prepared(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y_,
                               Cache<CB>& c) {
    constexpr int B = check_shapes<X, Y>();
    constexpr int Nb = B < block<CB> ? B : block<CB>;
    Y& y = out(y_);
    detail::for_each_block<B, Nb>([&](auto n_, int b0) {
      constexpr int N = decltype(n_)::value;
      auto yb = detail::view_as_mut<Cout, 4 * P * N>(y.template middleCols<N>(b0));
      if constexpr (Bias)
        yb.colwise() = p.b.map();
      else
        yb.setZero();
      if constexpr (winograd<CB>) {
        Wino::template output_adjoint<N>(x.derived().data() + std::ptrdiff_t(b0) * x.outerStride(), x.outerStride(),
                                         c.m.data);
        Wino::template multiply_adjoint<N>(c.u.data, c.m.data, c.v.data);
        Wino::template input_adjoint_add<N>(c.v.data, y.data() + std::ptrdiff_t(b0) * y.outerStride(),
                                            y.outerStride());
      } else {
        Eigen::Map<detail::Mat<S, K, P * N>, Eigen::AlignedMax> q(c.col.data);
        //   Q (16 cout x P N) = Wt (16 cout x cin) * X (cin x P N)
        gemm(q, p.w.map(), detail::view_as<Cin, P * N>(x.template middleCols<N>(b0)));
        for (int b = 0; b < N; ++b)
          Geometry::col2im_add(q.data() + static_cast<std::ptrdiff_t>(b) * K * P,
                               y.data() + static_cast<std::ptrdiff_t>(b0 + b) * y.outerStride());
      }
    });
  }

  /// Backward given dy, per block with Q = im2col(dY):
  ///
  ///     dWt += Q X^T      (16 cout x cin) = (16 cout x P B) (P B x cin)
  ///     dX  += Wt^T Q     (cin x P B)
  ///     db  += sum of dY over pixels and batch
  ///
  /// (or their Winograd forms). dx and g accumulate; either may be pig::nn::skip.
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
      Wino::transform_kernel(p.w.map().transpose(), ws.u.data);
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
                    "ConvTranspose2D::backward: dx must have the shape of x (in_size x batch).");
    if constexpr (!is_skip_v<G>)
      static_assert(std::is_same_v<G, Grads>,
                    "ConvTranspose2D::backward: g must be this layer's Grads or pig::nn::skip.");
    if constexpr (is_skip_v<DX> && is_skip_v<G>) return;
    detail::for_each_block<B, Nb>([&](auto n_, int b0) {
      constexpr int N = decltype(n_)::value;
      if constexpr (!is_skip_v<G> && Bias)
        g.b.map() += detail::view_as<Cout, 4 * P * N>(dy.template middleCols<N>(b0)).rowwise().sum();
      if constexpr (winograd<CB>) {
        Wino::template transform_input<N>(dy.derived().data() + std::ptrdiff_t(b0) * dy.outerStride(),
                                          dy.outerStride(), ws.v.data);
        if constexpr (!is_skip_v<G>) {
          Wino::template output_adjoint<N>(x.derived().data() + std::ptrdiff_t(b0) * x.outerStride(),
                                           x.outerStride(), ws.m.data);
          Wino::template multiply_kernel_grad<N>(ws.m.data, ws.v.data, ws.du.data);
        }
        if constexpr (!is_skip_v<DX>) {
          Wino::template multiply<N>(ws.u.data, ws.v.data, ws.m.data);
          Wino::template transform_output<N, true>(ws.m.data, out(dx).data() + std::ptrdiff_t(b0) * dx.outerStride(),
                                                   dx.outerStride());
        }
      } else {
        Eigen::Map<detail::Mat<S, K, P * N>, Eigen::AlignedMax> q(ws.col.data);
        for (int b = 0; b < N; ++b)
          Geometry::im2col(dy.derived().data() + static_cast<std::ptrdiff_t>(b0 + b) * dy.outerStride(),
                           q.data() + static_cast<std::ptrdiff_t>(b) * K * P);
        if constexpr (!is_skip_v<G>) {
          const auto xm = detail::view_as<Cin, P * N>(x.template middleCols<N>(b0));
          gemm(g.w.map(), q, xm.transpose(), S(1), S(1));
        }
        if constexpr (!is_skip_v<DX>)
          gemm(detail::view_as_mut<Cin, P * N>(out(dx).template middleCols<N>(b0)), p.w.map().transpose(), q, S(1),
               S(1));
      }
    });
  }

  /// g.w += the kernel gradient gathered since prepare_backward (Winograd form).
  template <class G, int CB>
  static void finish_backward(Workspace<CB>& ws, G& g) {
    if constexpr (winograd<CB> && !is_skip_v<G>) Wino::kernel_adjoint_add(ws.du.data, g.w.map().transpose());
  }

  /// The uniform-contract form (layer.hpp): y is not needed.
  template <class X, class Y, class DY, class DX, class G, int CB>
  static void backward(const Params& p, const Cache<CB>&, Workspace<CB>& ws, const Eigen::MatrixBase<X>& x,
                       const Eigen::MatrixBase<Y>&, const Eigen::MatrixBase<DY>& dy, const DX& dx, G& g) {
    backward(p, x, dy, dx, g, ws);
  }

 private:
  template <class X, class Y>
  static constexpr int check_shapes() {
    static_assert(std::is_same_v<typename X::Scalar, S> && std::is_same_v<typename Y::Scalar, S>,
                  "ConvTranspose2D: operands must have the layer's scalar type.");
    static_assert(X::RowsAtCompileTime == in_size, "ConvTranspose2D: the input must have H*W*Cin rows.");
    static_assert(Y::RowsAtCompileTime == out_size, "ConvTranspose2D: the output must have 2H*2W*Cout rows.");
    static_assert(int(X::ColsAtCompileTime) == int(Y::ColsAtCompileTime) && X::ColsAtCompileTime != Eigen::Dynamic,
                  "ConvTranspose2D: input and output must have the same compile-time batch (column count).");
    return X::ColsAtCompileTime;
  }
};

}  // namespace pig::nn
