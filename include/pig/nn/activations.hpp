// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Elementwise activations as layers: Silu, Tanh, Sigmoid (layer.hpp
/// contract, no parameters, empty cache and workspace).
///
/// DreamerV3 uses SiLU after every hidden LayerNorm (algo.md §1), tanh and
/// sigmoid inside the GRU and the actor's mean/std heads (algo.md §3).
/// Backward uses whichever of x and y makes the derivative cheapest: tanh and
/// sigmoid read y, SiLU recomputes sigma(x).

#include <Eigen/Core>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/layer.hpp"

namespace pig::nn {

namespace detail {

/// Base of the activation layers: sizes, empty sets, the uniform-contract
/// forms forwarding to Derived's short forms.
template <class Derived, class S, int N>
struct Elementwise {
  static_assert(N > 0, "An activation layer needs a positive size.");
  using Scalar = S;
  static constexpr int in_size = N;
  static constexpr int out_size = N;
  struct Params : EmptySet<S> {};
  struct Grads : Params {};
  template <int B>
  struct Cache : EmptySet<S> {};
  template <int B>
  struct Workspace : EmptySet<S> {};
  static void init(Params&, Rng&) {}

  template <class X, class Y, int B>
  static void forward(const Params&, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y, Cache<B>&) {
    Derived::forward(x, y);
  }
  template <class X, class Y, class DY, class DX, class G, int B>
  static void backward(const Params&, const Cache<B>&, Workspace<B>&, const Eigen::MatrixBase<X>& x,
                       const Eigen::MatrixBase<Y>& y, const Eigen::MatrixBase<DY>& dy, const DX& dx, G&) {
    if constexpr (!is_skip_v<DX>) Derived::backward(x, y, dy, dx);
  }

 protected:
  template <class X, class Y>
  static constexpr void check_shapes() {
    static_assert(std::is_same_v<typename X::Scalar, S> && std::is_same_v<typename Y::Scalar, S>,
                  "Activation: operands must have the layer's scalar type.");
    static_assert(rows_v<X> == N && rows_v<Y> == N,
                  "Activation: input and output must have the layer's size as rows.");
    static_assert(cols_v<X> == cols_v<Y> && cols_v<X> != Eigen::Dynamic,
                  "Activation: input and output must have the same compile-time batch.");
  }
};

}  // namespace detail

/// SiLU (swish): y = x * sigmoid(x).
template <class S, int N>
struct Silu : detail::Elementwise<Silu<S, N>, S, N> {
  using Base = detail::Elementwise<Silu<S, N>, S, N>;
  using Base::backward;
  using Base::forward;

  template <class X, class Y>
  static void forward(const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y) {
    Base::template check_shapes<X, Y>();
    //   y = x * sigma(x)
    out(y).array() = x.array() * x.array().logistic();
  }
  /// d/dx [x sigma(x)] = sigma(x) (1 + x (1 - sigma(x)));  dx += dy * that.
  template <class X, class Y, class DY, class DX>
  static void backward(const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>&, const Eigen::MatrixBase<DY>& dy,
                       const Eigen::MatrixBase<DX>& dx) {
    Base::template check_shapes<X, DY>();
    Base::template check_shapes<X, DX>();
    const auto s = x.array().logistic();
    out(dx).array() += dy.array() * s * (S(1) + x.array() * (S(1) - s));
  }
};

/// y = tanh(x).
template <class S, int N>
struct Tanh : detail::Elementwise<Tanh<S, N>, S, N> {
  using Base = detail::Elementwise<Tanh<S, N>, S, N>;
  using Base::backward;
  using Base::forward;

  template <class X, class Y>
  static void forward(const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y) {
    Base::template check_shapes<X, Y>();
    out(y).array() = x.array().tanh();
  }
  /// tanh' = 1 - y^2;  dx += dy * (1 - y^2).
  template <class X, class Y, class DY, class DX>
  static void backward(const Eigen::MatrixBase<X>&, const Eigen::MatrixBase<Y>& y, const Eigen::MatrixBase<DY>& dy,
                       const Eigen::MatrixBase<DX>& dx) {
    Base::template check_shapes<Y, DY>();
    Base::template check_shapes<Y, DX>();
    out(dx).array() += dy.array() * (S(1) - y.array().square());
  }
};

/// y = sigmoid(x) = 1 / (1 + e^-x).
template <class S, int N>
struct Sigmoid : detail::Elementwise<Sigmoid<S, N>, S, N> {
  using Base = detail::Elementwise<Sigmoid<S, N>, S, N>;
  using Base::backward;
  using Base::forward;

  template <class X, class Y>
  static void forward(const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y) {
    Base::template check_shapes<X, Y>();
    out(y).array() = x.array().logistic();
  }
  /// sigma' = y (1 - y);  dx += dy * y (1 - y).
  template <class X, class Y, class DY, class DX>
  static void backward(const Eigen::MatrixBase<X>&, const Eigen::MatrixBase<Y>& y, const Eigen::MatrixBase<DY>& dy,
                       const Eigen::MatrixBase<DX>& dx) {
    Base::template check_shapes<Y, DY>();
    Base::template check_shapes<Y, DX>();
    out(dx).array() += dy.array() * y.array() * (S(1) - y.array());
  }
};

}  // namespace pig::nn
