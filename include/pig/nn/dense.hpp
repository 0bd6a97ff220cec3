// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Dense<S, In, Out, Bias>: the affine map y = W x + b over a batch of columns.
///
/// DreamerV3's `Linear` (algo.md §1, §2): hidden Linear_LN_SiLU blocks use it
/// without bias (the LayerNorm bias takes that role), output layers of heads
/// and decoders with bias. Follows the contract of layer.hpp; Cache and
/// Workspace are empty because backward needs only x.

#include <Eigen/Core>

#include "pig/kernels/gemm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/layer.hpp"

namespace pig::nn {

template <class S, int In, int Out, bool Bias = true>
struct Dense {
  static_assert(In > 0 && Out > 0, "Dense: input and output sizes must be positive.");
  using Scalar = S;
  static constexpr int in_size = In;
  static constexpr int out_size = Out;
  static constexpr bool has_bias = Bias;

  /// W (Out x In) and, when Bias, b (Out). Without bias the set holds w only.
  struct Params {
    using Scalar = S;
    Tensor<S, Out, In> w;  // (out, in)
    Tensor<S, Out> b;      // (out); unbound and unused when !Bias
    template <class F>
    void each(F&& f) {
      f("w", w);
      if constexpr (Bias) f("b", b);
    }
  };
  struct Grads : Params {};
  template <int B>
  struct Cache : EmptySet<S> {};
  template <int B>
  struct Workspace : EmptySet<S> {};

  /// Hidden-layer init: W truncated-normal fan-avg with variance
  /// scale / fan_avg (layer.hpp init_normal_fan_avg), b = 0.
  static void init(Params& p, Rng& rng, double scale = 1) {
    init_normal_fan_avg(p.w, In, Out, scale, rng);
    if constexpr (Bias) p.b.flat().setZero();
  }
  /// Output-layer init (heads, decoder outputs): W uniform fan-avg with
  /// variance outscale / fan_avg (layer.hpp init_uniform_fan_avg), b = 0.
  /// outscale 0 makes the layer output exactly 0 (reward head, critics).
  static void init_output(Params& p, Rng& rng, double outscale = 1) {
    init_uniform_fan_avg(p.w, In, Out, outscale, rng);
    if constexpr (Bias) p.b.flat().setZero();
  }

  /// y = W x + b   (x: In x B, y: Out x B; y is overwritten)
  template <class X, class Y>
  static void forward(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y) {
    check_shapes<X, Y>();
    //   y = | W | * x        (one GEMM over the batch)
    gemm(y, p.w.map(), x);
    //   y(:, j) += b         for every column j
    if constexpr (Bias) out(y).colwise() += p.b.map();
  }

  /// Backward of y = W x + b, given dy = dL/dy:
  ///
  ///     dx += W^T dy,   dW += dy x^T,   db += sum_j dy(:, j)
  ///
  /// dx and g accumulate; either may be pig::nn::skip.
  template <class X, class DY, class DX, class G>
  static void backward(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<DY>& dy, const DX& dx,
                       G& g) {
    check_shapes<X, DY>();
    if constexpr (!is_skip_v<DX>) {
      static_assert(rows_v<DX> == In && cols_v<DX> == cols_v<X>,
                    "Dense::backward: dx must have the shape of x (in_size x batch).");
      gemm(dx, p.w.map().transpose(), dy, S(1), S(1));
    }
    if constexpr (!is_skip_v<G>) {
      static_assert(std::is_base_of_v<Params, G>,
                    "Dense::backward: g must be this layer's Grads (or Params layout) or pig::nn::skip.");
      gemm(g.w.map(), dy, x.transpose(), S(1), S(1));
      if constexpr (Bias) g.b.map() += dy.rowwise().sum();
    }
  }

  /// The uniform-contract forms (layer.hpp); the cache is empty.
  template <class X, class Y, int B>
  static void forward(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y, Cache<B>&) {
    forward(p, x, y);
  }
  template <class X, class Y, class DY, class DX, class G, int B>
  static void backward(const Params& p, const Cache<B>&, Workspace<B>&, const Eigen::MatrixBase<X>& x,
                       const Eigen::MatrixBase<Y>&, const Eigen::MatrixBase<DY>& dy, const DX& dx, G& g) {
    backward(p, x, dy, dx, g);
  }

 private:
  template <class X, class Y>
  static constexpr void check_shapes() {
    static_assert(std::is_same_v<typename X::Scalar, S> && std::is_same_v<typename Y::Scalar, S>,
                  "Dense: operands must have the layer's scalar type.");
    static_assert(rows_v<X> == In, "Dense: the input must have in_size rows.");
    static_assert(rows_v<Y> == Out, "Dense: the output (and its gradient) must have out_size rows.");
    static_assert(cols_v<X> == cols_v<Y> && cols_v<X> != Eigen::Dynamic,
                  "Dense: input and output must have the same compile-time batch (column count).");
  }
};

}  // namespace pig::nn
