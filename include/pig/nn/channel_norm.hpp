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
/// time, right after the conv GEMM of that block, while it is in cache; where
/// the first stage's conv has computed the statistics already (16 channels,
/// the direct form), forward_cols_given takes them. Every form computes them
/// as channel_stats.hpp defines them, so all give the same floats.

#include <Eigen/Core>
#include <cmath>
#include <type_traits>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/kernels/channel_stats.hpp"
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
    constexpr int full = N / kBlock * kBlock;
    for (int n0 = 0; n0 < full; n0 += kBlock) forward_block<kBlock>(p, z, out(xhat_), out(rstd_), out(y_), n0);
    if constexpr (full < N) forward_block<N - full>(p, z, out(xhat_), out(rstd_), out(y_), full);
  }

  /// forward_cols given the statistics of z: mu and rstd (N entries each)
  /// hold channel_mean and inv_sigma of every column, as forward_cols would
  /// compute them (the direct first-stage conv writes them, Conv2D::
  /// forward_direct_stats). Writes xhat and y as forward_cols does; rstd is
  /// already the cache's. xhat may be the same storage as z.
  template <class Z, class M, class R, class XH, class Y>
  static void forward_cols_given(const Params& p, const Eigen::MatrixBase<Z>& z, const Eigen::MatrixBase<M>& mu,
                                 const Eigen::MatrixBase<R>& rstd, const Eigen::MatrixBase<XH>& xhat_,
                                 const Eigen::MatrixBase<Y>& y_) {
    constexpr int N = Z::ColsAtCompileTime;
    static_assert(Z::RowsAtCompileTime == C && XH::RowsAtCompileTime == C && Y::RowsAtCompileTime == C,
                  "ChannelNorm: column operands must have C rows.");
    static_assert(XH::ColsAtCompileTime == N && Y::ColsAtCompileTime == N && R::SizeAtCompileTime == N &&
                      M::SizeAtCompileTime == N,
                  "ChannelNorm: all column operands must have the same number of columns.");
    XH& xhat = out(xhat_);
    Y& y = out(y_);
    for (int j = 0; j < N; ++j) normalise_col(p, z.col(j), mu(j), rstd(j), xhat.col(j), y.col(j));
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
    using Col = Eigen::Array<S, C, 1>;
    Col dg = Col::Zero(), db = Col::Zero();
    constexpr int full = N / kBlock * kBlock;
    for (int n0 = 0; n0 < full; n0 += kBlock)
      backward_block<Accumulate, want_g, kBlock>(p, xhat, rstd, dy, out(dz_), dg, db, n0);
    if constexpr (full < N) backward_block<Accumulate, want_g, N - full>(p, xhat, rstd, dy, out(dz_), dg, db, full);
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
  /// Columns per block of forward_cols and backward_cols. Each stage runs over
  /// the whole block before the next starts (forward: the channel sums, then
  /// 1/sigma, then the elementwise pass), so one column's chain of horizontal
  /// sums, sqrt and division no longer holds up the next column's work. Same
  /// floats as one column at a time, faster both ways (BM_ChannelNorm;
  /// docs/perf-log.md, "the image norm in blocks of columns").
  static constexpr int kBlock = 16;

  /// forward_cols on columns n0 .. n0 + NB - 1.
  template <int NB, class Z, class XH, class R, class Y>
  static void forward_block(const Params& p, const Eigen::MatrixBase<Z>& z, XH& xhat, R& rstd, Y& y, int n0) {
    using Stat = Eigen::Array<S, NB, 1>;
    // Two passes (mean, then centred second moment): no cancellation.
    Stat mu, var, r;
    for (int j = 0; j < NB; ++j) mu(j) = detail::channel_mean(z.col(n0 + j));
    for (int j = 0; j < NB; ++j) var(j) = detail::channel_var(z.col(n0 + j), mu(j));
    for (int j = 0; j < NB; ++j) r(j) = detail::inv_sigma(var(j), S(eps));
    rstd.template segment<NB>(n0) = r.matrix();
    for (int j = 0; j < NB; ++j) normalise_col(p, z.col(n0 + j), mu(j), r(j), xhat.col(n0 + j), y.col(n0 + j));
  }

  /// xhat = (z - mu) r and y = silu(scale xhat + bias) for one column.
  /// Always inlined into its loops, as it was when it was their body: as a
  /// call (with Eigen's exp called out of line from it) the 16-channel norm
  /// was measurably slower at Small (docs/perf-log.md, "the first stage's norm
  /// statistics from its conv").
  template <class ZC, class XC, class YC>
  EIGEN_ALWAYS_INLINE static void normalise_col(const Params& p, const ZC& z, S mu, S r, XC xhat, YC y) {
    using Col = Eigen::Array<S, C, 1>;
    const Col xh = (z.array() - mu) * r;
    xhat = xh.matrix();
    if constexpr (Silu) {
      const Col u = xh * p.scale.map().array() + p.bias.map().array();
      y = (u / (S(1) + (-u).exp())).matrix();
    } else {
      y = (xh * p.scale.map().array() + p.bias.map().array()).matrix();
    }
  }

  /// dL/du of one column, u = scale * xhat + bias, from dL/dy: through SiLU
  /// (u and sigmoid(u) recomputed), or dy itself without it.
  template <class G, class B, class XH, class DY>
  static Eigen::Array<S, C, 1> grad_u(const G& g, const B& b, const XH& xh, const DY& dy) {
    using Col = Eigen::Array<S, C, 1>;
    Col du = dy;
    if constexpr (Silu) {
      const Col u = xh * g + b;
      const Col s = S(1) / (S(1) + (-u).exp());
      du *= s * (S(1) + u * (S(1) - s));
    }
    return du;
  }

  /// backward_cols on columns n0 .. n0 + NB - 1, in the same stages: the
  /// elementwise pass writes dxhat for the whole block, then its two channel
  /// means, then dz. dg and db add up column by column in order, as before.
  template <bool Accumulate, bool WantG, int NB, class XH, class R, class DY, class DZ>
  static void backward_block(const Params& p, const Eigen::MatrixBase<XH>& xhat, const Eigen::MatrixBase<R>& rstd,
                             const Eigen::MatrixBase<DY>& dy, DZ& dz, Eigen::Array<S, C, 1>& dg,
                             Eigen::Array<S, C, 1>& db, int n0) {
    using Col = Eigen::Array<S, C, 1>;
    using Stat = Eigen::Array<S, NB, 1>;
    const auto g = p.scale.map().array();
    const auto b = p.bias.map().array();
    Eigen::Array<S, C, NB> dxh;  // at most 16 KiB (C = 256 floats)
    for (int j = 0; j < NB; ++j) {
      const auto xh = xhat.col(n0 + j).array();
      const Col du = grad_u(g, b, xh, dy.col(n0 + j).array());
      if constexpr (WantG) {
        dg += du * xh;
        db += du;
      }
      dxh.col(j) = du * g;
    }
    Stat m1, m2;
    for (int j = 0; j < NB; ++j) m1(j) = dxh.col(j).mean();
    for (int j = 0; j < NB; ++j) m2(j) = (dxh.col(j) * xhat.col(n0 + j).array()).mean();
    for (int j = 0; j < NB; ++j) {
      const S r = rstd(n0 + j);
      if constexpr (Accumulate)
        dz.col(n0 + j).array() += r * (dxh.col(j) - m1(j) - xhat.col(n0 + j).array() * m2(j));
      else
        dz.col(n0 + j).array() = r * (dxh.col(j) - m1(j) - xhat.col(n0 + j).array() * m2(j));
    }
  }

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
        const Col du = grad_u(g, b, xh, dy.col(n).array());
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
