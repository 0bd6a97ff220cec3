// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// DreamerV3's MLP (algo.md §1, §2): blocks of
///
///     Linear_LN_SiLU(x) = silu( LayerNorm( W x ) )     (no bias: LN's bias replaces it)
///
/// with compile-time widths, optionally followed by an output Dense with bias
/// (the `Linear` of a `Dist` head, uniform fan-avg init scaled by outscale).
///
///     LinearNormSilu<S, In, Out>        one block
///     Mlp<S, In, W0, W1, ..., Wk>       blocks In->W0->W1->...->Wk
///     UniformMlp<S, In, Units, Layers>  Layers blocks of width Units (SD's `layers x units`)
///     MlpHead<S, In, Out, W0, ..., Wk>  Mlp<S, In, W0..Wk> then Dense<S, Wk, Out, true>
///
/// All are Sequentials (sequential.hpp), so they follow layer.hpp and nest.

#include <array>
#include <cstddef>
#include <utility>

#include "pig/core/rng.hpp"
#include "pig/nn/activations.hpp"
#include "pig/nn/dense.hpp"
#include "pig/nn/layer_norm.hpp"
#include "pig/nn/sequential.hpp"

namespace pig::nn {

/// Dense(no bias) -> LayerNorm -> SiLU: DreamerV3's `Linear(units, act=silu, norm=layer)`.
template <class S, int In, int Out>
using LinearNormSilu = Sequential<Dense<S, In, Out, false>, LayerNorm<S, Out>, Silu<S, Out>>;

namespace detail {

template <std::size_t I, int... Ns>
inline constexpr int nth_v = std::array<int, sizeof...(Ns)>{Ns...}[I];

template <class S, class Seq, int... Sizes>
struct MlpOf;
template <class S, std::size_t... I, int... Sizes>
struct MlpOf<S, std::index_sequence<I...>, Sizes...> {
  using type = Sequential<LinearNormSilu<S, nth_v<I, Sizes...>, nth_v<I + 1, Sizes...>>...>;
};

template <class S, int In, int Units, class Seq>
struct UniformMlpOf;
template <class S, int In, int Units, std::size_t... I>
struct UniformMlpOf<S, In, Units, std::index_sequence<I...>> {
  using type = typename MlpOf<S, std::make_index_sequence<sizeof...(I)>, In, (static_cast<void>(I), Units)...>::type;
};

}  // namespace detail

/// Blocks In -> Widths[0] -> ... -> Widths[k]; out_size = Widths[k].
template <class S, int In, int... Widths>
using Mlp = typename detail::MlpOf<S, std::make_index_sequence<sizeof...(Widths)>, In, Widths...>::type;

/// Layers blocks of width Units, e.g. SafeDreamer's heads `UniformMlp<S, F, 512, 2>`.
template <class S, int In, int Units, int Layers>
using UniformMlp = typename detail::UniformMlpOf<S, In, Units, std::make_index_sequence<Layers>>::type;

/// An MLP trunk followed by an output Dense with bias. Its init gives the
/// trunk the hidden-layer scheme and the output layer the uniform fan-avg
/// scheme with `outscale` (0 for reward head and critics, algo.md §2).
template <class S, int In, int Out, int... Widths>
struct MlpHead : Sequential<Mlp<S, In, Widths...>,
                            Dense<S, detail::nth_v<sizeof...(Widths) - 1, Widths...>, Out, true>> {
  using Base = Sequential<Mlp<S, In, Widths...>, Dense<S, detail::nth_v<sizeof...(Widths) - 1, Widths...>, Out, true>>;
  using typename Base::Params;
  using Trunk = typename Base::template Layer<0>;
  using Output = typename Base::template Layer<1>;

  static void init(Params& p, Rng& rng, double outscale = 1) {
    Trunk::init(Base::template at<0>(p), rng);
    Output::init_output(Base::template at<1>(p), rng, outscale);
  }
};

}  // namespace pig::nn
