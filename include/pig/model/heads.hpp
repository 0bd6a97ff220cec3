// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Head: an MLP of `Layers` blocks of `Units` (Dense -> LayerNorm -> SiLU, no
/// bias) followed by an output Dense with bias: the reward, cost, continue,
/// critic and actor heads of algo.md §2-3 (SafeDreamer bsrp_lag: 2 x 512).

#include <utility>

#include "pig/nn/mlp.hpp"

namespace pig::model {

namespace detail {
template <class S, int In, int Out, int Units, class Seq>
struct HeadOf;
template <class S, int In, int Out, int Units, std::size_t... I>
struct HeadOf<S, In, Out, Units, std::index_sequence<I...>> {
  using type = nn::MlpHead<S, In, Out, (static_cast<void>(I), Units)...>;
};
}  // namespace detail

template <class S, int In, int Out, int Units, int Layers>
using Head = typename detail::HeadOf<S, In, Out, Units, std::make_index_sequence<Layers>>::type;

}  // namespace pig::model
