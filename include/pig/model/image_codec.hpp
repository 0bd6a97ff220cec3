// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// ImageCodec: the CNN encoder and decoder of algo.md §2 as a world model's
/// observation kind (pixels), beside VectorCodec (lidar / IMU vectors).
///
///     e = Enc(o)              o = uint8 HWC image / 255 in [0, 1]; the encoder subtracts 0.5
///     ô = Dec(f);  loss = Σ_{HWC} (ô − o)²      (MSEDist 'sum', no sigmoid; the decoder adds 0.5)

#include <Eigen/Core>
#include <cstdint>

#include "pig/core/tensor.hpp"
#include "pig/dist/mse.hpp"
#include "pig/model/codec_set.hpp"
#include "pig/model/rssm.hpp"
#include "pig/nn/image_decoder.hpp"
#include "pig/nn/image_encoder.hpp"

namespace pig::model {

template <class Cfg, int Feat>
struct ImageCodec {
  using S = typename Cfg::Scalar;
  using Scalar = S;
  using Enc = nn::ImageEncoder<S, Cfg::cnn_depth, Cfg::image, Cfg::channels>;
  using Dec = nn::ImageDecoder<S, Cfg::cnn_depth, Feat, Cfg::image, Cfg::channels>;
  static constexpr int obs_size = Enc::in_size;  ///< image*image*channels floats
  static constexpr int embed = Enc::out_size;    ///< 4*4*(8·depth)
  static constexpr int feat = Feat;
  static constexpr int image_bytes = obs_size;   ///< uint8 bytes per stored frame

  using Params = CodecSet<S, Enc, Dec, false>;
  using Grads = CodecSet<S, Enc, Dec, true>;

  template <int W>
  struct EncWork {
    using Scalar = S;
    typename Enc::template Workspace<W> ws;
    template <class Fn>
    void each(Fn&& f) {
      f("ws", ws);
    }
  };
  template <int W>
  struct DecWork {
    using Scalar = S;
    typename Dec::template Workspace<W> ws;
    Tensor<S, obs_size, W> pred;   // (HWC, W) reconstruction
    Tensor<S, obs_size, W> dpred;  // (HWC, W)
    template <class Fn>
    void each(Fn&& f) {
      f("ws", ws);
      f("pred", pred);
      f("dpred", dpred);
    }
  };

  static void init(Params& p, Rng& rng) {
    Enc::init(p.enc, rng);
    Dec::init(p.dec, rng);
  }

  /// uint8 frames (field `image` of a replay batch, HWC) to floats in [0, 1].
  template <class RB, int W>
  static void load(const RB& rb, Tensor<S, obs_size, W>& obs) {
    static_assert(RB::spec::image_bytes == obs_size, "ImageCodec::load: the replay's frame size differs from the codec's.");
    load_frames(rb.image.data(), obs);
  }
  template <int W>
  static void load_frames(const std::uint8_t* frames, Tensor<S, obs_size, W>& obs) {
    const S inv = S(1) / S(255);
    for (std::size_t i = 0; i < static_cast<std::size_t>(obs_size) * W; ++i) obs.data[i] = S(frames[i]) * inv;
  }

  template <class X, class Y, int W>
  static void encode(const Params& p, const Eigen::MatrixBase<X>& obs, const Eigen::MatrixBase<Y>& e, EncWork<W>& w) {
    encode_enc(p.enc, obs, e, w);
  }
  /// encode() from the encoder's parameters alone (the deployed controller has no decoder).
  template <class X, class Y, int W>
  static void encode_enc(const typename Enc::Params& pe, const Eigen::MatrixBase<X>& obs, const Eigen::MatrixBase<Y>& e,
                         EncWork<W>& w) {
    Enc::forward(pe, obs, e, w.ws);
  }

  /// The parameter-only part of encode_enc (the conv kernels packed into w),
  /// for callers whose encoder stays fixed over many calls.
  template <int W>
  static void prepare_enc(const typename Enc::Params& pe, EncWork<W>& w) {
    Enc::prepare(pe, w.ws);
  }
  /// encode_enc after prepare_enc with the same parameters and w.
  template <class X, class Y, int W>
  static void encode_enc_prepared(const typename Enc::Params& pe, const Eigen::MatrixBase<X>& obs,
                                  const Eigen::MatrixBase<Y>& e, EncWork<W>& w) {
    Enc::forward_prepared(pe, obs, e, w.ws);
  }
  template <class X, class Y, class DE, class G, int W>
  static void encode_backward(const Params& p, const Eigen::MatrixBase<X>& obs, EncWork<W>& w,
                              const Eigen::MatrixBase<Y>&, const Eigen::MatrixBase<DE>& de, G& g) {
    if constexpr (!nn::is_skip_v<G>) Enc::backward(p.enc, obs, w.ws, de, g.enc);
  }

  template <class FF, class T, class L, int W>
  static void decode_loss(const Params& p, const Eigen::MatrixBase<FF>& f, const Eigen::MatrixBase<T>& target,
                          const Eigen::MatrixBase<L>& loss, DecWork<W>& w) {
    Dec::forward(p.dec, f, w.pred.map(), w.ws);
    Mse::loss(w.pred.map(), target, loss);
  }
  template <class FF, class T, class DL, class DF, class G, int W>
  static void decode_backward(const Params& p, const Eigen::MatrixBase<FF>& f, const Eigen::MatrixBase<T>& target,
                              DecWork<W>& w, const Eigen::MatrixBase<DL>& dloss, const Eigen::MatrixBase<DF>& df,
                              G& g) {
    w.dpred.map().setZero();
    Mse::backward(w.pred.map(), target, dloss, w.dpred.map());
    Dec::backward(p.dec, f, w.ws, w.dpred.map(), df, g.dec);
  }
};

}  // namespace pig::model
