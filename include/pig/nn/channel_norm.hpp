// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// ChannelNorm<S, C, P, Silu>: LayerNorm over the C channels at each of the P
/// pixels of a channels-last image, with a learned per-channel scale and bias,
/// optionally followed by SiLU: the `norm: layer, act: silu` that follows every
/// hidden conv of DreamerV3's image encoder and decoder (algo.md §2):
///
///     mu    = mean_c z[c],   var = mean_c (z[c] - mu)^2       (biased, as Haiku)
///     xhat  = (z - mu) / sqrt(var + eps)                      eps = 1e-3
///     u     = scale * xhat + bias
///     y     = u * sigmoid(u)            (or y = u when Silu is false)
///
/// A batch of B images (C*P x B) is read as a (C x P*B) matrix, one column per
/// pixel, so the norm and the activation run in one pass over each column.
/// The cache keeps xhat and 1/sigma; u and sigmoid(u) are recomputed in
/// backward (one FMA and one exp per entry beat storing and re-reading them).
/// Follows the contract of layer.hpp. The image encoder and decoder call the
/// column functions (forward_cols, backward_cols) on one batch block at a
/// time, right after the conv GEMM of that block, while it is in cache.

#include <Eigen/Core>
#include <cmath>
#include <type_traits>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/conv2d.hpp"
#include "pig/nn/layer.hpp"

namespace pig::nn {

template <class S, int C, int P, bool Silu = true>
struct ChannelNorm {
  static_assert(C > 0 && P > 0, "ChannelNorm: channels and pixels must be positive.");
  using Scalar = S;
  static constexpr int channels = C, pixels = P;
  static constexpr int in_size = C * P;
  static constexpr int out_size = C * P;
  static constexpr double eps = 1e-3;

  struct Params {
    using Scalar = S;
    Tensor<S, C> scale;  // (channels), init 1
    Tensor<S, C> bias;   // (channels), init 0
    template <class F>
    void each(F&& f) {
      f("scale", scale);
      f("bias", bias);
    }
  };
  struct Grads : Params {};
  template <int B>
  struct Cache {
    using Scalar = S;
    Tensor<S, C * P, B> xhat;  // (channels * pixels, batch) normalised input
    Tensor<S, P, B> rstd;      // (pixels, batch) 1 / sqrt(var + eps)
    template <class F>
    void each(F&& f) {
      f("xhat", xhat);
      f("rstd", rstd);
    }
  };
  template <int B>
  struct Workspace : EmptySet<S> {};

  static void init(Params& p, Rng&) {
    p.scale.flat().setOnes();
    p.bias.flat().setZero();
  }

  /// Column form: z, xhat, y are (C x N), rstd has N entries. xhat may be the
  /// same storage as z (the conv writes z there; the norm overwrites it).
  template <class Z, class XH, class R, class Y>
  static void forward_cols(const Params& p, const Eigen::MatrixBase<Z>& z, const Eigen::MatrixBase<XH>& xhat_,
                           const Eigen::MatrixBase<R>& rstd_, const Eigen::MatrixBase<Y>& y_) {
    constexpr int N = Z::ColsAtCompileTime;
    static_assert(Z::RowsAtCompileTime == C && XH::RowsAtCompileTime == C && Y::RowsAtCompileTime == C,
                  "ChannelNorm: column operands must have C rows.");
    static_assert(XH::ColsAtCompileTime == N && Y::ColsAtCompileTime == N && R::SizeAtCompileTime == N,
                  "ChannelNorm: all column operands must have the same number of columns.");
    XH& xhat = out(xhat_);
    R& rstd = out(rstd_);
    Y& y = out(y_);
    const auto g = p.scale.map().array();
    const auto b = p.bias.map().array();
    using Col = Eigen::Array<S, C, 1>;
    for (int n = 0; n < N; ++n) {
      // Two passes (mean, then centred second moment): no cancellation.
      const Col zc = z.col(n).array();
      const S mu = zc.mean();
      const Col d = zc - mu;
      const S r = S(1) / std::sqrt(d.square().mean() + S(eps));
      const Col xh = d * r;
      xhat.col(n) = xh.matrix();
      rstd(n) = r;
      if constexpr (Silu) {
        const Col u = xh * g + b;
        y.col(n) = (u / (S(1) + (-u).exp())).matrix();
      } else {
        y.col(n) = (xh * g + b).matrix();
      }
    }
  }

  /// Column form of backward. With u = scale*xhat + bias, s = sigmoid(u):
  ///
  ///     du     = dy * s * (1 + u (1 - s))          (dy when Silu is false)
  ///     dscale += sum du * xhat,   dbias += sum du
  ///     dxhat  = du * scale
  ///     dz     = r * (dxhat - mean_c(dxhat) - xhat * mean_c(dxhat * xhat))
  ///
  /// dz accumulates when Accumulate, else it is overwritten (the chains write
  /// a block scratch). g accumulates and may be pig::nn::skip.
  template <bool Accumulate, class XH, class R, class DY, class DZ, class G>
  static void backward_cols(const Params& p, const Eigen::MatrixBase<XH>& xhat, const Eigen::MatrixBase<R>& rstd,
                            const Eigen::MatrixBase<DY>& dy, const Eigen::MatrixBase<DZ>& dz_, G& grads) {
    constexpr int N = XH::ColsAtCompileTime;
    static_assert(XH::RowsAtCompileTime == C && DY::RowsAtCompileTime == C && DZ::RowsAtCompileTime == C,
                  "ChannelNorm: column operands must have C rows.");
    static_assert(DY::ColsAtCompileTime == N && DZ::ColsAtCompileTime == N && R::SizeAtCompileTime == N,
                  "ChannelNorm: all column operands must have the same number of columns.");
    constexpr bool want_g = !is_skip_v<G>;
    if constexpr (want_g)
      static_assert(std::is_same_v<G, Grads>, "ChannelNorm::backward: g must be this layer's Grads or pig::nn::skip.");
    DZ& dz = out(dz_);
    const auto g = p.scale.map().array();
    const auto b = p.bias.map().array();
    using Col = Eigen::Array<S, C, 1>;
    Col dg = Col::Zero(), db = Col::Zero();
    for (int n = 0; n < N; ++n) {
      const Col xh = xhat.col(n).array();
      Col du = dy.col(n).array();
      if constexpr (Silu) {
        const Col u = xh * g + b;
        const Col s = S(1) / (S(1) + (-u).exp());
        du *= s * (S(1) + u * (S(1) - s));
      }
      if constexpr (want_g) {
        dg += du * xh;
        db += du;
      }
      const Col dxh = du * g;
      const S m1 = dxh.mean();
      const S m2 = (dxh * xh).mean();
      const S r = rstd(n);
      if constexpr (Accumulate)
        dz.col(n).array() += r * (dxh - m1 - xh * m2);
      else
        dz.col(n).array() = r * (dxh - m1 - xh * m2);
    }
    if constexpr (want_g) {
      grads.scale.map().array() += dg;
      grads.bias.map().array() += db;
    }
  }

  /// y = silu(LN_c(x)) for a batch x: (C*P x B); y overwritten, cache written.
  template <class X, class Y, int B>
  static void forward(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y, Cache<B>& c) {
    check_shapes<X, Y, B>();
    forward_cols(p, detail::view_as<C, P * B>(x), detail::view_as_mut<C, P * B>(c.xhat.map()),
                 detail::view_as_mut<P * B, 1>(c.rstd.map()), detail::view_as_mut<C, P * B>(y));
  }

  /// dx += dL/dx, g += dL/dparams (either may be pig::nn::skip). Reads the cache only.
  template <class DY, class DX, class G, int B>
  static void backward(const Params& p, const Cache<B>& c, const Eigen::MatrixBase<DY>& dy, const DX& dx, G& g) {
    static_assert(DY::RowsAtCompileTime == C * P && DY::ColsAtCompileTime == B,
                  "ChannelNorm::backward: dy must have the shape of the output (C*P x batch).");
    const auto xh = detail::view_as<C, P * B>(c.xhat.map());
    const auto r = detail::view_as<P * B, 1>(c.rstd.map());
    if constexpr (is_skip_v<DX>) {
      // Only parameter gradients: the norm's Jacobian is not needed.
      accumulate_param_grads(p, xh, dy, g);
    } else {
      static_assert(DX::RowsAtCompileTime == C * P && DX::ColsAtCompileTime == B,
                    "ChannelNorm::backward: dx must have the shape of x (C*P x batch).");
      backward_cols<true>(p, xh, r, detail::view_as<C, P * B>(dy), detail::view_as_mut<C, P * B>(out(dx)), g);
    }
  }
  /// The uniform-contract form (layer.hpp): x and y are not needed.
  template <class X, class Y, class DY, class DX, class G, int B>
  static void backward(const Params& p, const Cache<B>& c, Workspace<B>&, const Eigen::MatrixBase<X>&,
                       const Eigen::MatrixBase<Y>&, const Eigen::MatrixBase<DY>& dy, const DX& dx, G& g) {
    backward(p, c, dy, dx, g);
  }

 private:
  template <class XH, class DY, class G>
  static void accumulate_param_grads(const Params& p, const Eigen::MatrixBase<XH>& xhat,
                                     const Eigen::MatrixBase<DY>& dy_, G& grads) {
    if constexpr (!is_skip_v<G>) {
      constexpr int N = XH::ColsAtCompileTime;
      const auto dy = detail::view_as<C, N>(dy_);
      const auto g = p.scale.map().array();
      const auto b = p.bias.map().array();
      using Col = Eigen::Array<S, C, 1>;
      for (int n = 0; n < N; ++n) {
        const Col xh = xhat.col(n).array();
        Col du = dy.col(n).array();
        if constexpr (Silu) {
          const Col u = xh * g + b;
          const Col s = S(1) / (S(1) + (-u).exp());
          du *= s * (S(1) + u * (S(1) - s));
        }
        grads.scale.map().array() += du * xh;
        grads.bias.map().array() += du;
      }
    }
  }
  template <class X, class Y, int B>
  static constexpr void check_shapes() {
    static_assert(std::is_same_v<typename X::Scalar, S> && std::is_same_v<typename Y::Scalar, S>,
                  "ChannelNorm: operands must have the layer's scalar type.");
    static_assert(X::RowsAtCompileTime == C * P && Y::RowsAtCompileTime == C * P,
                  "ChannelNorm: input and output must have C*P rows.");
    static_assert(X::ColsAtCompileTime == B && Y::ColsAtCompileTime == B,
                  "ChannelNorm: input, output and cache must have the same batch (column count).");
  }
};

}  // namespace pig::nn
