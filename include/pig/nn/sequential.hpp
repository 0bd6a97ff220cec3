// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Sequential<L0, L1, ..., Ln>: layers applied one after the other,
///
///     y = Ln( ... L1( L0(x) ) ... )
///
/// checked at compile time: every adjacent pair must satisfy
/// `L[i]::out_size == L[i+1]::in_size` (a static_assert per pair, so a
/// mismatch is one sentence, not pages of Eigen internals), and all layers
/// must share one Scalar. A Sequential is itself a layer (layer.hpp), so
/// chains nest: an MLP is a Sequential of Dense->LayerNorm->SiLU chains.
///
/// Storage. Cache<B> holds each layer's cache and the n intermediate
/// activations a_i = output of layer i (i < n); Workspace<B> holds each
/// layer's workspace and the gradients dL/da_i. Backward walks the layers in
/// reverse, one call per forward call (llm.c's gpt2_backward): each dL/da_i
/// is zeroed, then accumulated by layer i+1 (layer.hpp's `+=` contract).
/// Parameter tensors are named "i.<name>" for layer i.

#include <Eigen/Core>
#include <cstddef>
#include <tuple>
#include <type_traits>
#include <utility>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/layer.hpp"

namespace pig::nn {

namespace detail {

/// One adjacent pair of a Sequential; instantiated for I = 0 .. n-1, so the
/// diagnostic names the offending pair index I and both layer types.
template <std::size_t I, class A, class B>
struct AdjacentPair {
  static_assert(A::out_size == B::in_size,
                "Sequential: the out_size of layer I must equal the in_size of layer I+1 (see the AdjacentPair<I, "
                "layer I, layer I+1> instantiation below for which pair and sizes).");
  static_assert(std::is_same_v<typename A::Scalar, typename B::Scalar>,
                "Sequential: all layers must use the same Scalar type.");
  static constexpr bool value = true;
};

template <class Tuple, std::size_t... I>
constexpr bool check_chain(std::index_sequence<I...>) {
  return (true && ... &&
          AdjacentPair<I, std::tuple_element_t<I, Tuple>, std::tuple_element_t<I + 1, Tuple>>::value);
}

}  // namespace detail

template <class... Ls>
struct Sequential {
  static_assert(sizeof...(Ls) >= 1, "Sequential needs at least one layer.");
  static_assert(sizeof...(Ls) <= detail::kMaxIndexNames, "Sequential holds at most 32 layers; nest them.");
  static constexpr std::size_t num_layers = sizeof...(Ls);
  static_assert(detail::check_chain<std::tuple<Ls...>>(std::make_index_sequence<num_layers - 1>{}),
                "Sequential: adjacent layer sizes must match.");

  /// Layer type number I.
  template <std::size_t I>
  using Layer = std::tuple_element_t<I, std::tuple<Ls...>>;
  using Scalar = typename Layer<0>::Scalar;
  using S = Scalar;
  static constexpr int in_size = Layer<0>::in_size;
  static constexpr int out_size = Layer<num_layers - 1>::out_size;

  struct Params : detail::TupleSet<S, typename Ls::Params...> {};
  struct Grads : detail::TupleSet<S, typename Ls::Grads...> {};

 private:
  template <int B, class Seq>
  struct ActsOf;
  template <int B, std::size_t... I>
  struct ActsOf<B, std::index_sequence<I...>> {
    using type = detail::TupleSet<S, Tensor<S, Layer<I>::out_size, B>...>;
  };
  template <int B>
  using Acts = typename ActsOf<B, std::make_index_sequence<num_layers - 1>>::type;

 public:
  template <int B>
  struct Cache {
    using Scalar = S;
    detail::TupleSet<S, typename Ls::template Cache<B>...> layers;
    Acts<B> acts;  // acts.i: (Layer<i>::out_size, batch), output of layer i, i < n
    template <class F>
    void each(F&& f) {
      f("layers", layers);
      f("acts", acts);
    }
  };
  template <int B>
  struct Workspace {
    using Scalar = S;
    detail::TupleSet<S, typename Ls::template Workspace<B>...> layers;
    Acts<B> grads;  // grads.i: dL/d(acts.i), same shape
    template <class F>
    void each(F&& f) {
      f("layers", layers);
      f("grads", grads);
    }
  };

  /// The part of a Params, Grads, Cache::layers or Workspace::layers that
  /// belongs to layer I.
  template <std::size_t I, class Set>
  static auto& at(Set& s) {
    return std::get<I>(s.items);
  }

  /// Each layer's default init in order (Dense: hidden-layer init). Re-init
  /// an output layer afterwards, e.g. Dense::init_output(at<k>(p), rng, s).
  static void init(Params& p, Rng& rng) { init_from<0>(p, rng); }

  /// y = L_n(...L_0(x)); the intermediates go to the cache.
  template <class X, class Y, int B>
  static void forward(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y, Cache<B>& c) {
    static_assert(rows_v<X> == in_size && rows_v<Y> == out_size,
                  "Sequential::forward: x must have in_size rows and y out_size rows.");
    static_assert(cols_v<X> == B && cols_v<Y> == B,
                  "Sequential::forward: x, y and the cache must have the same batch.");
    forward_from<0>(p, x, y, c);
  }

  /// Reverse sweep: dx += dL/dx, g += dL/dparams (either may be skip).
  template <class X, class Y, class DY, class DX, class G, int B>
  static void backward(const Params& p, const Cache<B>& c, Workspace<B>& ws, const Eigen::MatrixBase<X>& x,
                       const Eigen::MatrixBase<Y>& y, const Eigen::MatrixBase<DY>& dy, const DX& dx, G& g) {
    static_assert(is_skip_v<G> || std::is_same_v<G, Grads>,
                  "Sequential::backward: g must be this chain's Grads or pig::nn::skip.");
    static_assert(rows_v<DY> == out_size && cols_v<DY> == B,
                  "Sequential::backward: dy must have the shape of y.");
    backward_from<num_layers - 1>(p, c, ws, x, y, dy, dx, g);
  }

 private:
  template <std::size_t I>
  static void init_from(Params& p, Rng& rng) {
    Layer<I>::init(at<I>(p), rng);
    if constexpr (I + 1 < num_layers) init_from<I + 1>(p, rng);
  }

  template <std::size_t I, class X, class Y, int B>
  static void forward_from(const Params& p, const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<Y>& y,
                           Cache<B>& c) {
    if constexpr (I + 1 == num_layers) {
      Layer<I>::forward(at<I>(p), x, y, at<I>(c.layers));
    } else {
      auto& a = at<I>(c.acts);
      Layer<I>::forward(at<I>(p), x, a.map(), at<I>(c.layers));
      forward_from<I + 1>(p, a.map(), y, c);
    }
  }

  template <std::size_t I, class G>
  static decltype(auto) grads_of(G& g) {
    if constexpr (is_skip_v<G>)
      return (g);
    else
      return (at<I>(g));
  }

  /// Backward of layer I, whose output is yi with gradient dyi; then recurse.
  template <std::size_t I, class X, class YI, class DYI, class DX, class G, int B>
  static void backward_from(const Params& p, const Cache<B>& c, Workspace<B>& ws, const Eigen::MatrixBase<X>& x,
                            const Eigen::MatrixBase<YI>& yi, const Eigen::MatrixBase<DYI>& dyi, const DX& dx, G& g) {
    auto& gi = grads_of<I>(g);
    if constexpr (I == 0) {
      Layer<0>::backward(at<0>(p), at<0>(c.layers), at<0>(ws.layers), x, yi, dyi, dx, gi);
    } else {
      const auto& a_in = at<I - 1>(c.acts);
      auto& d_in = at<I - 1>(ws.grads);
      d_in.flat().setZero();
      Layer<I>::backward(at<I>(p), at<I>(c.layers), at<I>(ws.layers), a_in.map(), yi, dyi, d_in.map(), gi);
      backward_from<I - 1>(p, c, ws, x, a_in.map(), d_in.map(), dx, g);
    }
  }
};

}  // namespace pig::nn
