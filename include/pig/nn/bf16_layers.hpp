// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Bf16Packed<L>: layer L's forward with its weight matrices read from bf16
/// copies (kernels/bf16_matrix.hpp), for the batch-1 acting path that
/// nn::Weights::Bf16 selects (agent/policy.hpp, deploy/controller.hpp).
///
///     Data                     the bf16 copies of L's weight matrices (none
///                              for a layer without one); allocated once
///     pack(p, d)               rounds p's matrices into d
///     forward(p, d, x, y, c)   L::forward with W x from d; every other
///                              parameter (biases, norm scales) is read from p
///
/// Only forward exists: nothing trains through the copies. The float layer
/// code does everything but the matrix products (Gru::forward_gates, the norms
/// and activations), so the two forms differ only in the weights' rounding
/// and the order of the sums (tests/nn/test_bf16.cpp checks them against the
/// float layer holding the rounded weights).

#include <Eigen/Core>
#include <cstddef>
#include <tuple>
#include <utility>

#include "pig/kernels/bf16_matrix.hpp"
#include "pig/kernels/dispatch.hpp"
#include "pig/nn/dense.hpp"
#include "pig/nn/gru.hpp"
#include "pig/nn/mlp.hpp"
#include "pig/nn/sequential.hpp"

namespace pig::nn {

/// How the acting path stores its weights: as trained (Float); the dense
/// layers' weights rounded to bfloat16 at freeze time, half the bytes
/// streamed per step (Bf16); or Bf16 and also the image encoder's
/// convolutions as bf16 dot products, their image side rounded to bf16 too
/// (Bf16Conv, nn/bf16_encoder.hpp: fast on CPUs with AVX512_BF16, the same
/// bits and much slower elsewhere).
enum class Weights { Float, Bf16, Bf16Conv };

/// Layers with no weight matrix (norms, activations) run as they are.
template <class L>
struct Bf16Packed {
  struct Data {};
  static void pack(const typename L::Params&, Data&) {}
  template <class X, class Y, int B>
  static void forward(const typename L::Params& p, const Data&, const Eigen::MatrixBase<X>& x,
                      const Eigen::MatrixBase<Y>& y, typename L::template Cache<B>& c) {
    L::forward(p, x, y, c);
  }
};

template <class S, int In, int Out, bool Bias>
struct Bf16Packed<Dense<S, In, Out, Bias>> {
  using L = Dense<S, In, Out, Bias>;
  struct Data {
    Bf16Matrix<Out, In> w;
  };
  static void pack(const typename L::Params& p, Data& d) { d.w.pack(p.w.map()); }
  /// y = W_bf16 x + b
  template <class X, class Y>
  static void forward(const typename L::Params& p, const Data& d, const Eigen::MatrixBase<X>& x,
                      const Eigen::MatrixBase<Y>& y) {
    d.w.product(x, y, false, dispatch::simd_kernel());
    if constexpr (Bias) out(y).colwise() += p.b.map();
  }
  template <class X, class Y, int B>
  static void forward(const typename L::Params& p, const Data& d, const Eigen::MatrixBase<X>& x,
                      const Eigen::MatrixBase<Y>& y, typename L::template Cache<B>&) {
    forward(p, d, x, y);
  }
};

template <class S, int Deter, int In>
struct Bf16Packed<Gru<S, Deter, In>> {
  using L = Gru<S, Deter, In>;
  struct Data {
    Bf16Matrix<L::gate_size, Deter> wh;  // W's columns that read h
    Bf16Matrix<L::gate_size, In> wx;     // and those that read x
  };
  static void pack(const typename L::Params& p, Data& d) {
    d.wh.pack(p.w.map().template leftCols<Deter>());
    d.wx.pack(p.w.map().template rightCols<In>());
  }
  /// pre = W_h h + W_x x from the copies, then Gru::forward_gates.
  template <class H, class X, class HN, int B>
  static void forward(const typename L::Params& p, const Data& d, const Eigen::MatrixBase<H>& h,
                      const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<HN>& h_next,
                      typename L::template Cache<B>& c) {
    d.wh.product(h, c.pre.map(), false, dispatch::simd_kernel());
    d.wx.product(x, c.pre.map(), true, dispatch::simd_kernel());
    L::forward_gates(p, h, h_next, c);
  }
};

template <class... Ls>
struct Bf16Packed<Sequential<Ls...>> {
  using L = Sequential<Ls...>;
  static constexpr std::size_t n = sizeof...(Ls);
  struct Data {
    std::tuple<typename Bf16Packed<Ls>::Data...> layers;
  };
  static void pack(const typename L::Params& p, Data& d) { pack_from<0>(p, d); }
  template <class X, class Y, int B>
  static void forward(const typename L::Params& p, const Data& d, const Eigen::MatrixBase<X>& x,
                      const Eigen::MatrixBase<Y>& y, typename L::template Cache<B>& c) {
    forward_from<0>(p, d, x, y, c);
  }

 private:
  template <std::size_t I>
  using Layer = typename L::template Layer<I>;

  template <std::size_t I>
  static void pack_from(const typename L::Params& p, Data& d) {
    Bf16Packed<Layer<I>>::pack(L::template at<I>(p), std::get<I>(d.layers));
    if constexpr (I + 1 < n) pack_from<I + 1>(p, d);
  }
  // Sequential::forward's chain, layer by layer through the same cache.
  template <std::size_t I, class X, class Y, int B>
  static void forward_from(const typename L::Params& p, const Data& d, const Eigen::MatrixBase<X>& x,
                           const Eigen::MatrixBase<Y>& y, typename L::template Cache<B>& c) {
    if constexpr (I + 1 == n) {
      Bf16Packed<Layer<I>>::forward(L::template at<I>(p), std::get<I>(d.layers), x, y, L::template at<I>(c.layers));
    } else {
      auto& a = L::template at<I>(c.acts);
      Bf16Packed<Layer<I>>::forward(L::template at<I>(p), std::get<I>(d.layers), x, a.map(),
                                    L::template at<I>(c.layers));
      forward_from<I + 1>(p, d, a.map(), y, c);
    }
  }
};

/// An MlpHead is its Sequential (trunk, output Dense).
template <class S, int In, int Out, int... Widths>
struct Bf16Packed<MlpHead<S, In, Out, Widths...>> : Bf16Packed<typename MlpHead<S, In, Out, Widths...>::Base> {};

}  // namespace pig::nn
