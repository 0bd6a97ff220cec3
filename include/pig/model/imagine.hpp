// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Imagine: one RSSM prior step of imagination on N columns, on the feature
/// f = [h; z] of that RSSM (algo.md §3, gradients.md §2):
///
///     h', prior = img_step(h, z, a);   z' ~ prior (straight-through);   f' = [h'; z']
///
/// SafeDreamer's actor-critic imagines with one; PIGDreamer's Twisted
/// Imagination (algo.md §7) steps the naive and the privileged RSSM with the
/// same action, each from its own prior. The backward produces activation
/// gradients only (dL/df, dL/da): the actor update trains no world-model
/// weight. Frozen mode (finite-difference tests) reuses the stored draws:
/// z' = s + p(θ) − p₀, the straight-through surrogate.

#include <Eigen/Core>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/layer.hpp"

namespace pig::model {

template <class R, int N>
struct Imagine {
  using S = typename R::S;
  static constexpr int D = R::D, SK = R::SK, F = R::F;
  using Dist = typename R::Dist;

  /// What one step keeps for its backward.
  struct Cache {
    using Scalar = S;
    typename R::template ImgCache<N> img;
    Tensor<S, SK, N> zs, zp0;  // the draw and its probabilities (frozen mode)
    template <class Fn>
    void each(Fn&& f) {
      f("img", img);
      f("zs", zs);
      f("zp0", zp0);
    }
  };
  /// Scratch shared by all steps.
  struct Work {
    using Scalar = S;
    typename R::template Work<N> rw;
    Tensor<S, SK, N> pcur, dprior;
    Tensor<S, D, N> dh;
    template <class Fn>
    void each(Fn&& f) {
      f("rw", rw);
      f("pcur", pcur);
      f("dprior", dprior);
      f("dh", dh);
    }
  };

  /// fk, fn: (F x N) feature blocks of this RSSM; a: (A x N), already clipped.
  template <class FK, class AK, class FN>
  static void step(const typename R::Params& p, const Eigen::MatrixBase<FK>& fk, const Eigen::MatrixBase<AK>& a,
                   Cache& c, const Eigen::MatrixBase<FN>& fn_, Rng& rng, bool frozen, Work& w) {
    auto fn = out(fn_);
    R::img_step(p, fk.template topRows<D>(), fk.template bottomRows<SK>(), a, c.img);
    fn.template topRows<D>() = c.img.h.map();
    if (!frozen) {
      Dist::sample(c.img.prior.map(), rng, c.zs.map());
      Dist::probs(c.img.prior.map(), c.zp0.map());
      fn.template bottomRows<SK>() = c.zs.map();
    } else {
      Dist::probs(c.img.prior.map(), w.pcur.map());
      fn.template bottomRows<SK>() = c.zs.map() + w.pcur.map() - c.zp0.map();
    }
  }

  /// dfn: total dL/df' of this step's output; adds dL/df into dfk and dL/da
  /// (the clipped action) into da.
  template <class FK, class DFN, class DFK, class DA>
  static void step_backward(const typename R::Params& p, const Cache& c, Work& w, const Eigen::MatrixBase<FK>& fk,
                            const Eigen::MatrixBase<DFN>& dfn, const Eigen::MatrixBase<DFK>& dfk_,
                            const Eigen::MatrixBase<DA>& da) {
    auto dfk = out(dfk_);
    w.dprior.map().setZero();
    Dist::sample_backward(c.img.prior.map(), dfn.template bottomRows<SK>(), w.dprior.map());
    w.dh.map() = dfn.template topRows<D>();
    R::img_step_backward(p, c.img, w.rw, fk.template topRows<D>(), w.dh.map(), w.dprior.map(),
                         dfk.template topRows<D>(), dfk.template bottomRows<SK>(), da, nn::skip);
  }
};

}  // namespace pig::model
