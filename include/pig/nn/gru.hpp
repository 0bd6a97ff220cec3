// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Gru<S, Deter, In>: the RSSM's recurrent cell, DreamerV3 2023 `GRU` with
/// LayerNorm (algo.md §1, SD `nets.py: RSSM._gru`):
///
///     g       = LN( W [h; x] )                    W: (3D x (D + In)), no bias;
///                                                 LN over all 3D rows
///     [reset, cand, update] = g                    split in this order
///     r       = sigma(reset)
///     c       = tanh(r * cand)
///     u       = sigma(update - 1)                  update bias -1
///     h'      = u * c + (1 - u) * h
///
/// One call is one step over a batch of B columns. backward is one step too:
/// given dL/dh' it accumulates dL/dh, dL/dx and the parameter gradients, so
/// backpropagation through time is the caller's loop over t = T-1 .. 0 with
/// one Cache per step and a single shared Workspace:
///
///     dh = dL/dh_T
///     for t = T-1 .. 0:  dh_prev = dL/dh_t (direct loss terms)
///                        backward(p, cache[t], ws, h_t, x_t, dh, dh_prev, dx_t, g)
///                        dh = dh_prev
///
/// The cell takes two inputs (h, x), so it is not a single-input layer for
/// Sequential; otherwise it follows layer.hpp (accumulating backward, skip
/// tags, no allocation).

#include <Eigen/Core>

#include "pig/kernels/gemm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/nn/layer.hpp"
#include "pig/nn/layer_norm.hpp"

namespace pig::nn {

template <class S, int Deter, int In>
struct Gru {
  static_assert(Deter > 0 && In > 0, "Gru: state and input sizes must be positive.");
  using Scalar = S;
  static constexpr int deter = Deter;            ///< state size D
  static constexpr int in_size = In;             ///< input size (x)
  static constexpr int out_size = Deter;         ///< h' has the state size
  static constexpr int gate_size = 3 * Deter;    ///< rows of W [h; x]
  using Norm = LayerNorm<S, gate_size>;

  struct Params {
    using Scalar = S;
    Tensor<S, gate_size, Deter + In> w;  // (3D, D + in): columns [0, D) read h, [D, D + in) read x
    typename Norm::Params norm;          // scale, bias (3D)
    template <class F>
    void each(F&& f) {
      f("w", w);
      f("norm", norm);
    }
  };
  struct Grads : Params {};

  template <int B>
  struct Cache {
    using Scalar = S;
    Tensor<S, gate_size, B> pre;        // (3D, batch) W [h; x], the LayerNorm input
    typename Norm::template Cache<B> norm;  // mean, 1/sigma per column
    Tensor<S, gate_size, B> gate;       // (3D, batch) rows [r; c; u]
    template <class F>
    void each(F&& f) {
      f("pre", pre);
      f("norm", norm);
      f("gate", gate);
    }
  };
  template <int B>
  struct Workspace {
    using Scalar = S;
    Tensor<S, gate_size, B> dnorm;  // (3D, batch) dL/d(LN output)
    Tensor<S, gate_size, B> dpre;   // (3D, batch) dL/d(W [h; x])
    template <class F>
    void each(F&& f) {
      f("dnorm", dnorm);
      f("dpre", dpre);
    }
  };

  /// W truncated-normal fan-avg (fan_in = D + In, fan_out = 3D), LN scale 1,
  /// bias 0: SD's `Linear(3 * deter, norm=layer)` defaults (algo.md §1).
  static void init(Params& p, Rng& rng) {
    init_normal_fan_avg(p.w, Deter + In, gate_size, 1.0, rng);
    Norm::init(p.norm, rng);
  }

  /// One step: h_next = GRU(h, x). h_next must not alias h (backward needs h).
  template <class H, class X, class HN, int B>
  static void forward(const Params& p, const Eigen::MatrixBase<H>& h, const Eigen::MatrixBase<X>& x,
                      const Eigen::MatrixBase<HN>& h_next_, Cache<B>& c) {
    check_shapes<H, X, HN, B>();
    auto pre = c.pre.map();
    //   pre = W_h h + W_x x  =  W [h; x]   (two GEMMs on column blocks of W)
    gemm(pre, p.w.map().template leftCols<Deter>(), h);
    gemm(pre, p.w.map().template rightCols<In>(), x, S(1), S(1));
    forward_gates(p, h, h_next_, c);
  }

  /// The rest of forward once c.pre holds W [h; x]: the norm, the gates and
  /// h'. The bf16 acting path (nn/bf16_layers.hpp) fills c.pre its own way.
  template <class H, class HN, int B>
  static void forward_gates(const Params& p, const Eigen::MatrixBase<H>& h, const Eigen::MatrixBase<HN>& h_next_,
                            Cache<B>& c) {
    HN& h_next = out(h_next_);
    auto pre = c.pre.map();
    auto gate = c.gate.map();
    //   g = LN(pre), written into gate, then activated in place
    Norm::forward(p.norm, pre, gate, c.norm);
    auto r = gate.template topRows<Deter>();
    auto cand = gate.template middleRows<Deter>(Deter);
    auto u = gate.template bottomRows<Deter>();
    //   r = sigma(reset)
    r.array() = r.array().logistic();
    //   c = tanh(r * cand)       (cand is overwritten by c; backward recomputes it)
    cand.array() = (r.array() * cand.array()).tanh();
    //   u = sigma(update - 1)
    u.array() = (u.array() - S(1)).logistic();
    //   h' = u * c + (1 - u) * h
    h_next.array() = u.array() * cand.array() + (S(1) - u.array()) * h.array();
  }

  /// One step back, dhn = dL/dh_next. With z = r * cand:
  ///
  ///     dh      += dhn * (1 - u)                       (direct path)
  ///     d update = dhn * (c - h) * u (1 - u)
  ///     dz       = dhn * u * (1 - c^2)
  ///     d cand   = dz * r
  ///     d reset  = dz * cand * r (1 - r)
  ///     d pre    = LN backward of [d reset; d cand; d update]
  ///     dh += W_h^T d pre,  dx += W_x^T d pre,  dW += d pre [h; x]^T
  ///
  /// dh, dx and g accumulate; each may be pig::nn::skip. dh must not alias
  /// dhn (BPTT keeps two state-gradient buffers and swaps them).
  template <class H, class X, class DHN, class DH, class DX, class G, int B>
  static void backward(const Params& p, const Cache<B>& c, Workspace<B>& ws, const Eigen::MatrixBase<H>& h,
                       const Eigen::MatrixBase<X>& x, const Eigen::MatrixBase<DHN>& dhn, const DH& dh, const DX& dx,
                       G& g) {
    check_shapes<H, X, DHN, B>();
    static_assert(is_skip_v<G> || std::is_same_v<G, Grads>, "Gru::backward: g must be Gru::Grads or pig::nn::skip.");
    if constexpr (!is_skip_v<DH>)
      static_assert(rows_v<DH> == Deter && cols_v<DH> == B,
                    "Gru::backward: dh must have the shape of h (deter x batch).");
    if constexpr (!is_skip_v<DX>)
      static_assert(rows_v<DX> == In && cols_v<DX> == B,
                    "Gru::backward: dx must have the shape of x (in_size x batch).");
    const auto pre = c.pre.map();
    const auto gate = c.gate.map();
    auto dnorm = ws.dnorm.map();
    auto dpre = ws.dpre.map();
    const auto scale_c = p.norm.scale.map().template middleRows<Deter>(Deter).array();
    const auto bias_c = p.norm.bias.map().template middleRows<Deter>(Deter).array();
    for (int j = 0; j < B; ++j) {
      const auto r = gate.col(j).template head<Deter>().array();
      const auto cc = gate.col(j).template segment<Deter>(Deter).array();
      const auto u = gate.col(j).template tail<Deter>().array();
      const auto dn = dhn.col(j).array();
      const auto hj = h.col(j).array();
      //   cand = LN output rows [D, 2D), recomputed from pre
      const S mu = c.norm.mean(0, j), rs = c.norm.rstd(0, j);
      const auto cand = (pre.col(j).template segment<Deter>(Deter).array() - mu) * rs * scale_c + bias_c;
      //   dz = dhn * u * (1 - c^2)
      const auto dz = dn * u * (S(1) - cc.square());
      dnorm.col(j).template head<Deter>().array() = dz * cand * r * (S(1) - r);
      dnorm.col(j).template segment<Deter>(Deter).array() = dz * r;
      dnorm.col(j).template tail<Deter>().array() = dn * (cc - hj) * u * (S(1) - u);
      if constexpr (!is_skip_v<DH>) out(dh).col(j).array() += dn * (S(1) - u);
    }
    dpre.setZero();
    if constexpr (is_skip_v<G>)
      Norm::backward(p.norm, c.norm, pre, dnorm, dpre, skip);
    else
      Norm::backward(p.norm, c.norm, pre, dnorm, dpre, g.norm);
    if constexpr (!is_skip_v<DH>) gemm(dh, p.w.map().template leftCols<Deter>().transpose(), dpre, S(1), S(1));
    if constexpr (!is_skip_v<DX>) gemm(dx, p.w.map().template rightCols<In>().transpose(), dpre, S(1), S(1));
    if constexpr (!is_skip_v<G>) {
      gemm(g.w.map().template leftCols<Deter>(), dpre, h.transpose(), S(1), S(1));
      gemm(g.w.map().template rightCols<In>(), dpre, x.transpose(), S(1), S(1));
    }
  }

 private:
  template <class H, class X, class HN, int B>
  static constexpr void check_shapes() {
    static_assert(std::is_same_v<typename H::Scalar, S> && std::is_same_v<typename X::Scalar, S> &&
                      std::is_same_v<typename HN::Scalar, S>,
                  "Gru: operands must have the cell's scalar type.");
    static_assert(rows_v<H> == Deter && rows_v<HN> == Deter,
                  "Gru: the state h and the next state (or its gradient) must have deter rows.");
    static_assert(rows_v<X> == In, "Gru: the input x must have in_size rows.");
    static_assert(cols_v<H> == B && cols_v<X> == B && cols_v<HN> == B,
                  "Gru: h, x, the next state and the cache must have the same batch (column count).");
  }
};

}  // namespace pig::nn
