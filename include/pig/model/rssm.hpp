// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Rssm: the recurrent state-space model of DreamerV3 / SafeDreamer (algo.md §1).
///
/// State s = (h, z): deterministic h (deter) and a stochastic one-hot z of
/// S groups x K classes. Feature f = [h; z].
///
///     img_step(h, z, a):  x  = LinNormSilu[img_in]([z; a])
///                         h' = GRU(h, x)                       (nn/gru.hpp)
///                         prior logits = Dense[img_stats](LinNormSilu[img_out](h'))
///     posterior(h', e):   post logits  = Dense[obs_stats](LinNormSilu[obs_out]([h'; e]))
///     initial():          h0 = tanh(w), z0 = mode(prior(h0))   ("learned" initial)
///
/// The posterior sees only (h', e), not the prior sample (algo.md §1). Logits
/// here are raw; the distribution (dist/onehot_categorical.hpp) applies the 1%
/// unimix. Every step function works on a batch of B columns and keeps what
/// its backward needs in a Cache<B> tensor set; backward accumulates (+=) into
/// the gradients it is given (nn/layer.hpp contract), and any gradient output
/// may be `nn::skip` (imagination for the actor needs activation gradients
/// only, gradients.md §2).

#include <Eigen/Core>
#include <type_traits>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/dist/onehot_categorical.hpp"
#include "pig/model/config.hpp"
#include "pig/nn/bf16_layers.hpp"
#include "pig/nn/dense.hpp"
#include "pig/nn/gru.hpp"
#include "pig/nn/mlp.hpp"

namespace pig::model {

namespace detail {
/// g.member when g is a gradient set, nn::skip when g is nn::skip.
template <class G, class Pick>
decltype(auto) sub(G& g, Pick&& pick) {
  if constexpr (nn::is_skip_v<G>)
    return (nn::skip);
  else
    return pick(g);
}
}  // namespace detail

template <class Cfg, int Embed>
struct Rssm {
  using S = typename Cfg::Scalar;
  using Scalar = S;
  static constexpr int D = Cfg::deter;
  static constexpr int Hd = Cfg::hidden;
  static constexpr int SK = Cfg::stoch * Cfg::classes;
  static constexpr int A = Cfg::action;
  static constexpr int E = Embed;
  static constexpr int F = D + SK;  ///< feature size [h; z]

  using ImgIn = nn::LinearNormSilu<S, SK + A, Hd>;
  using Cell = nn::Gru<S, D, Hd>;
  using ImgOut = nn::LinearNormSilu<S, D, Hd>;
  using Stats = nn::Dense<S, Hd, SK, true>;
  using ObsOut = nn::LinearNormSilu<S, D + E, Hd>;
  using Dist = OneHotCategorical<S, Cfg::stoch, Cfg::classes>;

  template <bool Grad>
  struct SetT {
    using Scalar = S;
    template <class L>
    using Of = std::conditional_t<Grad, typename L::Grads, typename L::Params>;
    Of<ImgIn> img_in;
    Of<Cell> gru;
    Of<ImgOut> img_out;
    Of<Stats> img_stats;
    Of<ObsOut> obs_out;
    Of<Stats> obs_stats;
    Tensor<S, D> init;  // (deter) w of the learned initial state h0 = tanh(w)
    template <class Fn>
    void each(Fn&& f) {
      f("img_in", img_in);
      f("gru", gru);
      f("img_out", img_out);
      f("img_stats", img_stats);
      f("obs_out", obs_out);
      f("obs_stats", obs_stats);
      f("init", init);
    }
  };
  using Params = SetT<false>;
  using Grads = SetT<true>;

  /// What img_step keeps for its backward, and its outputs h' and prior.
  template <int B>
  struct ImgCache {
    using Scalar = S;
    Tensor<S, SK + A, B> zin;  // (SK + A, B) [z_prev; a_prev]
    typename ImgIn::template Cache<B> in_c;
    Tensor<S, Hd, B> x;        // (hidden, B) GRU input
    typename Cell::template Cache<B> gru_c;
    Tensor<S, D, B> h;         // (deter, B) h' (output)
    typename ImgOut::template Cache<B> out_c;
    Tensor<S, Hd, B> y;        // (hidden, B)
    Tensor<S, SK, B> prior;    // (SK, B) raw prior logits (output)
    template <class Fn>
    void each(Fn&& f) {
      f("zin", zin);
      f("in_c", in_c);
      f("x", x);
      f("gru_c", gru_c);
      f("h", h);
      f("out_c", out_c);
      f("y", y);
      f("prior", prior);
    }
  };

  /// What posterior keeps for its backward, and its output logits.
  template <int B>
  struct ObsCache {
    using Scalar = S;
    Tensor<S, D + E, B> oin;  // (deter + embed, B) [h'; e]
    typename ObsOut::template Cache<B> out_c;
    Tensor<S, Hd, B> y;       // (hidden, B)
    Tensor<S, SK, B> post;    // (SK, B) raw posterior logits (output)
    template <class Fn>
    void each(Fn&& f) {
      f("oin", oin);
      f("out_c", out_c);
      f("y", y);
      f("post", post);
    }
  };

  /// The learned initial state (batch 1; broadcast by the caller).
  struct InitCache {
    using Scalar = S;
    Tensor<S, D, 1> h0;   // tanh(w)
    typename ImgOut::template Cache<1> out_c;
    Tensor<S, Hd, 1> y;
    Tensor<S, SK, 1> prior;
    Tensor<S, SK, 1> z0;  // mode(prior(h0))
    template <class Fn>
    void each(Fn&& f) {
      f("h0", h0);
      f("out_c", out_c);
      f("y", y);
      f("prior", prior);
      f("z0", z0);
    }
  };

  /// Backward scratch; one per batch width, shared by all steps of a sweep.
  template <int B>
  struct Work {
    using Scalar = S;
    typename ImgIn::template Workspace<B> in_w;
    typename Cell::template Workspace<B> gru_w;
    typename ImgOut::template Workspace<B> out_w;
    typename ObsOut::template Workspace<B> obs_w;
    Tensor<S, SK + A, B> dzin;
    Tensor<S, Hd, B> dx;
    Tensor<S, Hd, B> dy;
    Tensor<S, D, B> dh;
    Tensor<S, D + E, B> doin;
    template <class Fn>
    void each(Fn&& f) {
      f("in_w", in_w);
      f("gru_w", gru_w);
      f("out_w", out_w);
      f("obs_w", obs_w);
      f("dzin", dzin);
      f("dx", dx);
      f("dy", dy);
      f("dh", dh);
      f("doin", doin);
    }
  };

  /// DreamerV3 init: hidden layers truncated-normal fan-avg, the two stats
  /// layers uniform fan-avg (outscale 1), LayerNorm 1/0, w = 0 so h0 = 0.
  static void init(Params& p, Rng& rng) {
    ImgIn::init(p.img_in, rng);
    Cell::init(p.gru, rng);
    ImgOut::init(p.img_out, rng);
    Stats::init_output(p.img_stats, rng, 1.0);
    ObsOut::init(p.obs_out, rng);
    Stats::init_output(p.obs_stats, rng, 1.0);
    p.init.map().setZero();
  }

  /// h0 = tanh(w); z0 = mode of the prior at h0.
  static void initial(const Params& p, InitCache& c) {
    c.h0.map() = p.init.map().array().tanh().matrix();
    ImgOut::forward(p.img_out, c.h0.map(), c.y.map(), c.out_c);
    Stats::forward(p.img_stats, c.y.map(), c.prior.map());
    Dist::mode(c.prior.map(), c.z0.map());
  }
  /// g.init += dh0 ⊙ (1 − h0²). z0 is a mode (argmax): no gradient.
  template <class DH0, class G>
  static void initial_backward(const InitCache& c, const Eigen::MatrixBase<DH0>& dh0, G& g) {
    if constexpr (!nn::is_skip_v<G>)
      g.init.map().array() += dh0.array() * (S(1) - c.h0.map().array().square());
  }

  /// One prior step over B columns. a must already be clipped by the caller.
  template <class HP, class ZP, class AP, int B>
  static void img_step(const Params& p, const Eigen::MatrixBase<HP>& h_prev, const Eigen::MatrixBase<ZP>& z_prev,
                       const Eigen::MatrixBase<AP>& a_prev, ImgCache<B>& c) {
    static_assert(HP::RowsAtCompileTime == D && ZP::RowsAtCompileTime == SK && AP::RowsAtCompileTime == A,
                  "Rssm::img_step: h, z and a must have deter, stoch*classes and action rows.");
    deter_step(p, h_prev, z_prev, a_prev, c);
    ImgOut::forward(p.img_out, c.h.map(), c.y.map(), c.out_c);
    Stats::forward(p.img_stats, c.y.map(), c.prior.map());
  }

  /// img_step's deterministic part alone (img_step runs it, then the prior
  /// head): c.h = h' = GRU(h, ImgIn([z; a])), leaving c.y and c.prior as they
  /// were. An acting policy takes z' from the posterior, so the prior logits
  /// (deter -> units -> stoch*classes, about 0.13 M weights read per step at
  /// Small) would be computed for nothing.
  template <class HP, class ZP, class AP, int B>
  static void deter_step(const Params& p, const Eigen::MatrixBase<HP>& h_prev, const Eigen::MatrixBase<ZP>& z_prev,
                         const Eigen::MatrixBase<AP>& a_prev, ImgCache<B>& c) {
    deter_step_with<void>(p, nullptr, h_prev, z_prev, a_prev, c);
  }

  /// bf16 copies of the weight matrices the acting path reads: deter_step's
  /// (img_in, gru) and posterior's (obs_out, obs_stats) (nn/bf16_layers.hpp).
  struct Bf16 {
    typename nn::Bf16Packed<ImgIn>::Data img_in;
    typename nn::Bf16Packed<Cell>::Data gru;
    typename nn::Bf16Packed<ObsOut>::Data obs_out;
    typename nn::Bf16Packed<Stats>::Data obs_stats;
  };
  static void pack_bf16(const Params& p, Bf16& k) {
    nn::Bf16Packed<ImgIn>::pack(p.img_in, k.img_in);
    nn::Bf16Packed<Cell>::pack(p.gru, k.gru);
    nn::Bf16Packed<ObsOut>::pack(p.obs_out, k.obs_out);
    nn::Bf16Packed<Stats>::pack(p.obs_stats, k.obs_stats);
  }
  /// deter_step with the matrix products on k (packed from p by pack_bf16).
  template <class HP, class ZP, class AP, int B>
  static void deter_step(const Params& p, const Bf16& k, const Eigen::MatrixBase<HP>& h_prev,
                         const Eigen::MatrixBase<ZP>& z_prev, const Eigen::MatrixBase<AP>& a_prev, ImgCache<B>& c) {
    deter_step_with<Bf16>(p, &k, h_prev, z_prev, a_prev, c);
  }

  /// Backward of img_step. dh: dL/dh' from every consumer other than this
  /// step's prior (heads, posterior, the next step); dprior: dL/d(prior logits).
  /// Accumulates dh_prev, dz_prev, da_prev (each may be nn::skip) and g.
  template <class HP, class DH, class DPR, class DHP, class DZP, class DAP, class G, int B>
  static void img_step_backward(const Params& p, const ImgCache<B>& c, Work<B>& ws,
                                const Eigen::MatrixBase<HP>& h_prev, const Eigen::MatrixBase<DH>& dh,
                                const Eigen::MatrixBase<DPR>& dprior, const DHP& dh_prev, const DZP& dz_prev,
                                const DAP& da_prev, G& g) {
    using detail::sub;
    ws.dy.map().setZero();
    Stats::backward(p.img_stats, c.y.map(), dprior, ws.dy.map(), sub(g, [](auto& x) -> auto& { return x.img_stats; }));
    ws.dh.map() = dh;
    ImgOut::backward(p.img_out, c.out_c, ws.out_w, c.h.map(), c.y.map(), ws.dy.map(), ws.dh.map(),
                     sub(g, [](auto& x) -> auto& { return x.img_out; }));
    ws.dx.map().setZero();
    Cell::backward(p.gru, c.gru_c, ws.gru_w, h_prev, c.x.map(), ws.dh.map(), dh_prev, ws.dx.map(),
                   sub(g, [](auto& x) -> auto& { return x.gru; }));
    ws.dzin.map().setZero();
    ImgIn::backward(p.img_in, c.in_c, ws.in_w, c.zin.map(), c.x.map(), ws.dx.map(), ws.dzin.map(),
                    sub(g, [](auto& x) -> auto& { return x.img_in; }));
    if constexpr (!nn::is_skip_v<DZP>) out(dz_prev) += ws.dzin.map().template topRows<SK>();
    if constexpr (!nn::is_skip_v<DAP>) out(da_prev) += ws.dzin.map().template bottomRows<A>();
  }

  /// Posterior logits from h' and the embedding e.
  template <class HH, class EE, int B>
  static void posterior(const Params& p, const Eigen::MatrixBase<HH>& h, const Eigen::MatrixBase<EE>& e,
                        ObsCache<B>& c) {
    posterior_with<void>(p, nullptr, h, e, c);
  }
  /// posterior with the matrix products on k (packed from p by pack_bf16).
  template <class HH, class EE, int B>
  static void posterior(const Params& p, const Bf16& k, const Eigen::MatrixBase<HH>& h, const Eigen::MatrixBase<EE>& e,
                        ObsCache<B>& c) {
    posterior_with<Bf16>(p, &k, h, e, c);
  }

  /// Backward of posterior: dh += dL/dh', de += dL/de (de may be nn::skip).
  template <class DPO, class DHH, class DEE, class G, int B>
  static void posterior_backward(const Params& p, const ObsCache<B>& c, Work<B>& ws,
                                 const Eigen::MatrixBase<DPO>& dpost, const Eigen::MatrixBase<DHH>& dh, const DEE& de,
                                 G& g) {
    using detail::sub;
    ws.dy.map().setZero();
    Stats::backward(p.obs_stats, c.y.map(), dpost, ws.dy.map(), sub(g, [](auto& x) -> auto& { return x.obs_stats; }));
    ws.doin.map().setZero();
    ObsOut::backward(p.obs_out, c.out_c, ws.obs_w, c.oin.map(), c.y.map(), ws.dy.map(), ws.doin.map(),
                     sub(g, [](auto& x) -> auto& { return x.obs_out; }));
    out(dh) += ws.doin.map().template topRows<D>();
    if constexpr (!nn::is_skip_v<DEE>) out(de) += ws.doin.map().template bottomRows<E>();
  }

 private:
  // The float path (K = void, k null) and the bf16 one share every step but the products.
  template <class K, class HP, class ZP, class AP, int B>
  static void deter_step_with(const Params& p, const K* k, const Eigen::MatrixBase<HP>& h_prev,
                              const Eigen::MatrixBase<ZP>& z_prev, const Eigen::MatrixBase<AP>& a_prev,
                              ImgCache<B>& c) {
    static_assert(HP::RowsAtCompileTime == D && ZP::RowsAtCompileTime == SK && AP::RowsAtCompileTime == A,
                  "Rssm::deter_step: h, z and a must have deter, stoch*classes and action rows.");
    auto zin = c.zin.map();
    zin.template topRows<SK>() = z_prev;
    zin.template bottomRows<A>() = a_prev;
    if constexpr (std::is_void_v<K>) {
      ImgIn::forward(p.img_in, c.zin.map(), c.x.map(), c.in_c);
      Cell::forward(p.gru, h_prev, c.x.map(), c.h.map(), c.gru_c);
    } else {
      nn::Bf16Packed<ImgIn>::forward(p.img_in, k->img_in, c.zin.map(), c.x.map(), c.in_c);
      nn::Bf16Packed<Cell>::forward(p.gru, k->gru, h_prev, c.x.map(), c.h.map(), c.gru_c);
    }
  }
  template <class K, class HH, class EE, int B>
  static void posterior_with(const Params& p, const K* k, const Eigen::MatrixBase<HH>& h,
                             const Eigen::MatrixBase<EE>& e, ObsCache<B>& c) {
    static_assert(HH::RowsAtCompileTime == D && EE::RowsAtCompileTime == E,
                  "Rssm::posterior: h must have deter rows and e embed rows.");
    auto oin = c.oin.map();
    oin.template topRows<D>() = h;
    oin.template bottomRows<E>() = e;
    if constexpr (std::is_void_v<K>) {
      ObsOut::forward(p.obs_out, c.oin.map(), c.y.map(), c.out_c);
      Stats::forward(p.obs_stats, c.y.map(), c.post.map());
    } else {
      nn::Bf16Packed<ObsOut>::forward(p.obs_out, k->obs_out, c.oin.map(), c.y.map(), c.out_c);
      nn::Bf16Packed<Stats>::forward(p.obs_stats, k->obs_stats, c.y.map(), c.post.map());
    }
  }
};

}  // namespace pig::model
