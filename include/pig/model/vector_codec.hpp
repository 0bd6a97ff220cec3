// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// VectorCodec: encoder and decoder for vector observations (lidar, IMU, or the
/// privileged vector of PIGDreamer's privileged model), algo.md §2:
///
///     e = MLP(symlog(x))                      (symlog_inputs: True)
///     x̂ = Head(f);   loss = Σ (x̂ − symlog(x))²  (symlog_mse; prediction symexp(x̂))
///
/// Together with ImageCodec it is the observation kind of a world model, a
/// template choice: the same agent runs on pixels or on lidar.

#include <Eigen/Core>

#include "pig/core/math.hpp"
#include "pig/core/tensor.hpp"
#include "pig/dist/mse.hpp"
#include "pig/model/codec_set.hpp"
#include "pig/model/heads.hpp"
#include "pig/model/rssm.hpp"
#include "pig/nn/mlp.hpp"

namespace pig::model {

template <class Cfg, int N, int Feat>
struct VectorCodec {
  using S = typename Cfg::Scalar;
  using Scalar = S;
  static constexpr int obs_size = N;           ///< floats per observation
  static constexpr int embed = Cfg::vec_units;  ///< encoder output
  static constexpr int feat = Feat;            ///< decoder input
  using Enc = nn::UniformMlp<S, N, Cfg::vec_units, Cfg::vec_layers>;
  using Dec = Head<S, Feat, N, Cfg::vec_units, Cfg::vec_layers>;

  using Params = CodecSet<S, Enc, Dec, false>;
  using Grads = CodecSet<S, Enc, Dec, true>;

  template <int W>
  struct EncWork {
    using Scalar = S;
    Tensor<S, N, W> x;  // (N, W) symlog(observation)
    typename Enc::template Cache<W> c;
    typename Enc::template Workspace<W> w;
    template <class Fn>
    void each(Fn&& f) {
      f("x", x);
      f("c", c);
      f("w", w);
    }
  };
  template <int W>
  struct DecWork {
    using Scalar = S;
    typename Dec::template Cache<W> c;
    typename Dec::template Workspace<W> w;
    Tensor<S, N, W> pred;   // (N, W) x̂ in symlog space
    Tensor<S, N, W> dpred;  // (N, W)
    template <class Fn>
    void each(Fn&& f) {
      f("c", c);
      f("w", w);
      f("pred", pred);
      f("dpred", dpred);
    }
  };

  static void init(Params& p, Rng& rng) {
    Enc::init(p.enc, rng);
    Dec::init(p.dec, rng, 1.0);
  }

  /// Copies the vector observations of a replay batch (field `vec`) into
  /// (N x W) columns, in the batch's time-major order.
  template <class RB, int W>
  static void load(const RB& rb, Tensor<S, N, W>& obs) {
    static_assert(RB::spec::vec_size == N, "VectorCodec::load: the replay's vector size differs from the codec's.");
    for (int j = 0; j < W; ++j)
      for (int r = 0; r < N; ++r) obs(r, j) = S(rb.vec[static_cast<std::size_t>(j) * N + static_cast<std::size_t>(r)]);
  }

  /// Observations are used as given (finite floats); the target of the decoder
  /// is the same matrix.
  template <class X, class Y, int W>
  static void encode(const Params& p, const Eigen::MatrixBase<X>& obs, const Eigen::MatrixBase<Y>& e, EncWork<W>& w) {
    encode_enc(p.enc, obs, e, w);
  }
  /// encode() from the encoder's parameters alone (the deployed controller has no decoder).
  template <class X, class Y, int W>
  static void encode_enc(const typename Enc::Params& pe, const Eigen::MatrixBase<X>& obs, const Eigen::MatrixBase<Y>& e,
                         EncWork<W>& w) {
    w.x.map() = obs.unaryExpr([](S v) { return symlog(v); });
    Enc::forward(pe, w.x.map(), e, w.c);
  }

  /// The parameter-only part of encode_enc: nothing (an MLP reads its weights in place).
  template <int W>
  static void prepare_enc(const typename Enc::Params&, EncWork<W>&) {}
  /// encode_enc after prepare_enc (the same computation).
  template <class X, class Y, int W>
  static void encode_enc_prepared(const typename Enc::Params& pe, const Eigen::MatrixBase<X>& obs,
                                  const Eigen::MatrixBase<Y>& e, EncWork<W>& w) {
    encode_enc(pe, obs, e, w);
  }
  /// Accumulates encoder parameter gradients from de; the observation is a constant.
  template <class X, class Y, class DE, class G, int W>
  static void encode_backward(const Params& p, const Eigen::MatrixBase<X>&, EncWork<W>& w,
                              const Eigen::MatrixBase<Y>& e, const Eigen::MatrixBase<DE>& de, G& g) {
    Enc::backward(p.enc, w.c, w.w, w.x.map(), e, de, nn::skip, detail::sub(g, [](auto& x) -> auto& { return x.enc; }));
  }

  /// loss (1 x W) = Σ_r (x̂ − symlog(target))².
  template <class FF, class T, class L, int W>
  static void decode_loss(const Params& p, const Eigen::MatrixBase<FF>& f, const Eigen::MatrixBase<T>& target,
                          const Eigen::MatrixBase<L>& loss, DecWork<W>& w) {
    Dec::forward(p.dec, f, w.pred.map(), w.c);
    SymlogMse::loss(w.pred.map(), target, loss);
  }
  /// df += dL/df, g += dL/dparams for dL/dloss = dloss (1 x W).
  template <class FF, class T, class DL, class DF, class G, int W>
  static void decode_backward(const Params& p, const Eigen::MatrixBase<FF>& f, const Eigen::MatrixBase<T>& target,
                              DecWork<W>& w, const Eigen::MatrixBase<DL>& dloss, const Eigen::MatrixBase<DF>& df,
                              G& g) {
    w.dpred.map().setZero();
    SymlogMse::backward(w.pred.map(), target, dloss, w.dpred.map());
    Dec::backward(p.dec, w.c, w.w, f, w.pred.map(), w.dpred.map(), df,
                  detail::sub(g, [](auto& x) -> auto& { return x.dec; }));
  }
};

}  // namespace pig::model
