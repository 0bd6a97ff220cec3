// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// LayerNorm<S, N>: normalise each column over its N rows, then a learned
/// per-row scale and bias (DreamerV3 2023 `Norm('layer')`, algo.md §1, §11):
///
///     mu_j    = (1/N) sum_i x_ij
///     var_j   = (1/N) sum_i (x_ij - mu_j)^2
///     xhat_ij = (x_ij - mu_j) / sqrt(var_j + eps)          eps = 1e-3
///     y_ij    = scale_i * xhat_ij + bias_i
///
/// Columns are independent, so the same layer is the per-position channel
/// norm of a conv net: a (C x positions) activation with N = C normalises
/// the C channels at every position (the ResNet encoder's LN over channels).
/// Follows layer.hpp; the cache holds mu and 1/sigma per column.

#include <Eigen/Core>
#include <cmath>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/layer.hpp"

namespace pig::nn {

template <class S, int N>
struct LayerNorm {
  static_assert(N > 0, "LayerNorm: the normalised size must be positive.");
  using Scalar = S;
  static constexpr int in_size = N;
  static constexpr int out_size = N;
  /// Inside the square root, as in DreamerV3's jax LayerNorm (algo.md §11).
  static constexpr double eps = 1e-3;

  struct Params {
    using Scalar = S;
    Tensor<S, N> scale;  // (n), init 1
    Tensor<S, N> bias;   // (n), init 0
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
    Tensor<S, 1, B> mean;  // (1, batch) mu_j
    Tensor<S, 1, B> rstd;  // (1, batch) 1 / sqrt(var_j + eps)
    template <class F>
    void each(F&& f) {
      f("mean", mean);
      f("rstd", rstd);
    }
  };
  template <int B>
  struct Workspace : EmptySet<S> {};

  /// scale = 1, bias = 0: the identity on already-normalised columns.
  static void init(Params& p, Rng&) {
    p.scale.flat().setOnes();
    p.bias.flat().setZero();
  }

  /// y = scale * (x - mu) / sqrt(var + eps) + bias, column by column.
  template <class X, class Y, int B>
  static void forward(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y_, Cache<B>& c) {
    check_shapes<X, Y, B>();
    Y& y = out(y_);
    const auto scale = p.scale.map().array();
    const auto bias = p.bias.map().array();
    for (int j = 0; j < B; ++j) {
      // Two passes (mean, then centred second moment): no cancellation.
      const S mu = x.col(j).mean();
      const S var = (x.col(j).array() - mu).square().mean();
      const S r = S(1) / std::sqrt(var + S(eps));
      c.mean(0, j) = mu;
      c.rstd(0, j) = r;
      y.col(j).array() = (x.col(j).array() - mu) * r * scale + bias;
    }
  }

  /// Backward, per column j, with xhat = (x - mu) r and dxhat = dy * scale:
  ///
  ///     dx     += r * ( dxhat - mean(dxhat) - xhat * mean(dxhat * xhat) )
  ///     dscale += sum_j dy * xhat,        dbias += sum_j dy
  ///
  /// (the mean and variance terms of d xhat / dx). Needs x and the cache,
  /// not y. dx and g accumulate; either may be pig::nn::skip.
  template <class X, class DY, class DX, class G, int B>
  static void backward(const Params& p, const Cache<B>& c, const Eigen::MatrixBase<X>& x,
                       const Eigen::MatrixBase<DY>& dy, const DX& dx_, G& g) {
    check_shapes<X, DY, B>();
    const auto scale = p.scale.map().array();
    for (int j = 0; j < B; ++j) {
      const S mu = c.mean(0, j), r = c.rstd(0, j);
      const auto xhat = (x.col(j).array() - mu) * r;
      if constexpr (!is_skip_v<DX>) {
        static_assert(rows_v<DX> == N && cols_v<DX> == B,
                      "LayerNorm::backward: dx must have the shape of x.");
        const auto dxhat = dy.col(j).array() * scale;
        const S mean_dxhat = dxhat.mean();
        const S mean_dxhat_xhat = (dxhat * xhat).mean();
        out(dx_).col(j).array() += r * (dxhat - mean_dxhat - xhat * mean_dxhat_xhat);
      }
      if constexpr (!is_skip_v<G>) {
        static_assert(std::is_base_of_v<Params, G>,
                      "LayerNorm::backward: g must be this layer's Grads (or Params layout) or pig::nn::skip.");
        g.scale.map().array() += dy.col(j).array() * xhat;
        g.bias.map() += dy.col(j);
      }
    }
  }

  /// The uniform-contract form (layer.hpp); y is not needed.
  template <class X, class Y, class DY, class DX, class G, int B>
  static void backward(const Params& p, const Cache<B>& c, Workspace<B>&, const Eigen::MatrixBase<X>& x,
                       const Eigen::MatrixBase<Y>&, const Eigen::MatrixBase<DY>& dy, const DX& dx, G& g) {
    backward(p, c, x, dy, dx, g);
  }

 private:
  template <class X, class Y, int B>
  static constexpr void check_shapes() {
    static_assert(std::is_same_v<typename X::Scalar, S> && std::is_same_v<typename Y::Scalar, S>,
                  "LayerNorm: operands must have the layer's scalar type.");
    static_assert(rows_v<X> == N && rows_v<Y> == N,
                  "LayerNorm: input and output must have N rows.");
    static_assert(cols_v<X> == B && cols_v<Y> == B,
                  "LayerNorm: input, output and cache must have the same batch (column count).");
  }
};

}  // namespace pig::nn
