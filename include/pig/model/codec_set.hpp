// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// CodecSet: the parameters (or gradients) of an observation codec, its encoder
/// and its decoder under the checkpoint names "enc" and "dec". ImageCodec and
/// VectorCodec differ in their layers, not in how the pair is stored, so they
/// share this one set.

#include <type_traits>

namespace pig::model {

template <class S, class Enc, class Dec, bool Grad>
struct CodecSet {
  using Scalar = S;
  std::conditional_t<Grad, typename Enc::Grads, typename Enc::Params> enc;
  std::conditional_t<Grad, typename Dec::Grads, typename Dec::Params> dec;
  template <class Fn>
  void each(Fn&& f) {
    f("enc", enc);
    f("dec", dec);
  }
};

}  // namespace pig::model
