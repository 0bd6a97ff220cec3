// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// ActorCritic: SafeDreamer's safe actor-critic in imagination (algo.md §3-4,
/// gradients.md §2-3): the actor, the reward critic and the cost critic with
/// their slow copies, the return normaliser and the augmented Lagrangian.
///
/// One update, from N start states s_0 (posteriors of the replay batch, a
/// random subset of the B·T, held constant):
///
///     for k = 0..H:  a_k = μ(sg f_k) + σ(sg f_k)·ε_k                   (Normal head)
///                    s_{k+1} = img_step(s_k, a_k·sg(1/max(1,|a_k|)))  (prior, straight-through)
///     r_k = R(f_{k+1}).mean,  c_k = C(f_{k+1}).mean,  d_k = γ·mode cont(f_{k+1})
///     V_k = v(f_k).mean,      U_k = v_c(f_k).mean
///     R^λ, C^λ: λ-returns (lambda_return.hpp);  S = max(1, P95 − P5) (EMA)
///     L_π = mean_{k<H,n} sg(w_k)·(−(R^λ_k − V_k)/S − η·H[π(·|sg f_k)]) + Ψ(mean_n Ĵ_c,n − d)
///     L_v = mean_{k<H,n} sg(w_k)·(−ln p_v(sg R^λ_k | sg f_k) − slowreg·ln p_v(sg v_slow(f_k)))
///     L_vc likewise with C^λ and the slow cost critic.
///
/// Backward of L_π runs through the λ-returns into the reward and cost heads
/// and both critics (activation gradients only: world-model and critic
/// weights are used, not trained, by it), through every later state of the
/// trajectory (GRU, prior, straight-through samples), into a_k and from there
/// into the actor's weights. The critics' gradients reuse the same forward.
/// Work is built once; update() allocates nothing.
///
/// For finite-difference tests `work.frozen = true` replays the stored noise
/// ε, categorical draws, continue modes, action-clip factors and the actor's
/// (stop-gradient) inputs, and holds
/// the return scale, λ, μ and the critics' targets fixed (they are constants
/// of the sweep, gradients.md §2-3).

#include <Eigen/Core>
#include <array>
#include <memory>
#include <string>
#include <type_traits>

#include "pig/agent/lagrangian.hpp"
#include "pig/agent/lambda_return.hpp"
#include "pig/agent/return_norm.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/dist/bernoulli.hpp"
#include "pig/dist/normal_head.hpp"
#include "pig/io/checkpoint.hpp"
#include "pig/model/heads.hpp"
#include "pig/optim/adam.hpp"
#include "pig/optim/ema.hpp"

namespace pig::agent {

/// Runtime knobs (algo.md §3-5, §8; defaults = SafeDreamer except where noted).
struct ActorCriticConfig {
  double gamma = 1.0 - 1.0 / 333.0;  ///< 1 − 1/horizon
  double lambda = 0.95;              ///< λ of the reward and cost returns
  double actent = 3e-4;              ///< η, actor entropy bonus
  double slowreg = 1.0;              ///< weight of the slow-critic regulariser
  double slow_fraction = 0.02;       ///< slow ← 0.02·fast + 0.98·slow after each critic step
  AdamConfig actor_opt{3e-5, 0.9, 0.999, 1e-5, 100.0};
  AdamConfig critic_opt{3e-5, 0.9, 0.999, 1e-5, 100.0};
  AugmentedLagrangian::Config lagrangian{};
  Constraint constraint = Constraint::Augmented;  ///< which multiplier prices the cost (algo.md §4)
  PidLagrangian::Config pid{};                    ///< used when constraint == Pid
  bool safe = true;                  ///< false: no cost penalty (plain DreamerV3 actor)
};

/// What one update measured (every term is logged).
struct ActorCriticMetrics {
  double actor_loss = 0;
  double critic_loss = 0;
  double cost_critic_loss = 0;
  double entropy = 0;        ///< mean policy entropy over k < H
  double return_mean = 0;    ///< mean R^λ
  double cost_return_mean = 0;
  double value_mean = 0;
  double return_scale = 1;   ///< S
  double imag_reward = 0;    ///< mean imagined reward
  double imag_cost = 0;      ///< mean imagined cost
  double penalty = 0;        ///< Ψ
  double j_c = 0;            ///< mean estimated episode cost Ĵ_c
  double lambda = 0;         ///< λ_k used
  double mu = 0;             ///< μ_k used
  double actor_grad_norm = 0, critic_grad_norm = 0, cost_critic_grad_norm = 0;
};

template <class Cfg, class WM>
struct ActorCritic {
  using S = typename Cfg::Scalar;
  using Scalar = S;
  static constexpr int F = WM::F, HF = WM::HF, A = WM::A, Bins = WM::Bins;
  static constexpr int N = Cfg::imag_starts;
  static constexpr int H = Cfg::horizon;
  static constexpr int K1 = H + 1;
  static constexpr int NC = K1 * N;  ///< columns of the stacked trajectory
  static constexpr int BT = WM::BT;
  using Actor = model::Head<S, F, 2 * A, Cfg::units, Cfg::head_layers>;
  using Critic = model::Head<S, HF, Bins, Cfg::units, Cfg::head_layers>;
  using Normal = NormalHead<S, A, N>;
  using Two = typename WM::Two;
  using Norm = ReturnNormalizer<S, H * N>;
  using RewardHead = typename WM::RewardHead;
  /// The reward and cost heads may read fewer rows than the critics
  /// (Scaffolder's heads on f^+, WM::heads_in); they then need their own workspace.
  static constexpr bool kHeadsShareShape = std::is_same_v<RewardHead, Critic>;
  struct NoWorkspace {
    template <class Fn>
    void each(Fn&&) {}
  };

  struct Work {
    using Scalar = S;
    Tensor<S, HF, NC> feat;     // (HF, (H+1)·N): block k holds the heads' feature of all starts
    Tensor<S, F, NC> actor_in;  // sg(f_k): the actor's input (top F rows of feat), a constant copy
    Tensor<S, 1, N> cont0;      // 1 − is_terminal of the starts
    std::array<typename WM::template ImagCache<N>, H> img;
    typename WM::template ImagWork<N> iw;
    std::array<typename Actor::template Cache<N>, K1> act_c;
    std::array<typename Normal::Cache, K1> norm_c;
    Tensor<S, 2 * A, NC> act_out;
    Tensor<S, A, NC> act, clip, eps;
    typename WM::RewardHead::template Cache<NC> rew_c, cost_c;
    typename WM::ContHead::template Cache<NC> cont_c;
    typename Critic::template Cache<NC> crit_c, ccrit_c, slow_c, cslow_c;
    Tensor<S, Bins, NC> rew_l, cost_l, crit_l, ccrit_l, slow_l, cslow_l;
    Tensor<S, 1, NC> cont_l, cont_mode, rew_m, cost_m, val_m, cval_m, slow_m, cslow_m;
    Tensor<S, H, N> r, c, disc, ret, cret, dret, dcret, dr, dc, adv;
    Tensor<S, H, N> ret0, cret0;  // the critics' targets sg(R^λ), sg(C^λ) as of the last unfrozen pass
    Tensor<S, K1, N> v, cv, w, dv, dcv;
    Tensor<S, 1, N> ent, dent;
    Tensor<S, 1, NC> dm, tgt, dscale, lrow;
    Tensor<S, Bins, NC> dlogits;
    Tensor<S, HF, NC> dfeat;
    typename Critic::template Workspace<NC> head_w;
    std::conditional_t<kHeadsShareShape, NoWorkspace, typename RewardHead::template Workspace<NC>> rhead_w;
    typename Actor::template Workspace<N> actor_w;
    Tensor<S, 2 * A, N> dout;
    Tensor<S, A, N> da;

    bool frozen = false;
    double frozen_scale = 1;
    std::array<int, BT> perm{};

    template <class Fn>
    void each(Fn&& f) {
      f("feat", feat);
      f("actor_in", actor_in);
      f("cont0", cont0);
      f("img", img);
      f("iw", iw);
      f("act_c", act_c);
      f("norm_c", norm_c);
      f("act_out", act_out);
      f("act", act);
      f("clip", clip);
      f("eps", eps);
      f("rew_c", rew_c);
      f("cost_c", cost_c);
      f("cont_c", cont_c);
      f("crit_c", crit_c);
      f("ccrit_c", ccrit_c);
      f("slow_c", slow_c);
      f("cslow_c", cslow_c);
      f("rew_l", rew_l);
      f("cost_l", cost_l);
      f("crit_l", crit_l);
      f("ccrit_l", ccrit_l);
      f("slow_l", slow_l);
      f("cslow_l", cslow_l);
      f("cont_l", cont_l);
      f("cont_mode", cont_mode);
      f("rew_m", rew_m);
      f("cost_m", cost_m);
      f("val_m", val_m);
      f("cval_m", cval_m);
      f("slow_m", slow_m);
      f("cslow_m", cslow_m);
      f("r", r);
      f("c", c);
      f("disc", disc);
      f("ret", ret);
      f("cret", cret);
      f("dret", dret);
      f("dcret", dcret);
      f("dr", dr);
      f("dc", dc);
      f("adv", adv);
      f("ret0", ret0);
      f("cret0", cret0);
      f("v", v);
      f("cv", cv);
      f("w", w);
      f("dv", dv);
      f("dcv", dcv);
      f("ent", ent);
      f("dent", dent);
      f("dm", dm);
      f("tgt", tgt);
      f("dscale", dscale);
      f("lrow", lrow);
      f("dlogits", dlogits);
      f("dfeat", dfeat);
      f("head_w", head_w);
      if constexpr (!kHeadsShareShape) f("rhead_w", rhead_w);
      f("actor_w", actor_w);
      f("dout", dout);
      f("da", da);
    }
  };

  // Parameters and optimizer state of the three trained groups.
  ActorCriticConfig cfg;
  Bound<typename Actor::Params> actor;
  Bound<typename Actor::Grads> actor_g;
  Bound<typename Critic::Params> critic, cost_critic;
  Bound<typename Critic::Grads> critic_g, cost_critic_g;
  AdamGroup<typename Actor::Params> actor_opt;
  AdamGroup<typename Critic::Params> critic_opt, cost_critic_opt;
  Ema<typename Critic::Params> critic_slow, cost_critic_slow;
  Norm retnorm;
  AugmentedLagrangian lagrangian;
  PidLagrangian pid;
  std::unique_ptr<Bound<Work>> work;

  explicit ActorCritic(const ActorCriticConfig& c, Rng& rng)
      : cfg(c),
        actor_opt("actor", c.actor_opt),
        critic_opt("critic", c.critic_opt),
        cost_critic_opt("cost_critic", c.critic_opt),
        critic_slow(c.slow_fraction),
        cost_critic_slow(c.slow_fraction),
        lagrangian(c.lagrangian),
        pid(c.pid),
        work(std::make_unique<Bound<Work>>()) {
    warm_up_gemm<S>();
    Actor::init(actor.set, rng, 1.0);
    Critic::init(critic.set, rng, 0.0);  // critics start predicting exactly 0 (algo.md §11)
    Critic::init(cost_critic.set, rng, 0.0);
    critic_slow.update(critic.buffer);  // the slow copies start equal to the critics
    cost_critic_slow.update(cost_critic.buffer);
    for (int j = 0; j < BT; ++j) work->set.perm[static_cast<std::size_t>(j)] = j;
  }

  /// Picks N of the B·T posterior states of the last world-model forward as
  /// starts (all of them, in order, when N == B·T; else a uniform random
  /// subset). The starts are constants.
  void select_starts(const typename WM::Work& wm, Rng& rng) {
    Work& w = work->set;
    if constexpr (N < BT) {
      // Partial Fisher-Yates from the identity each time: the choice depends
      // only on rng, so a resumed run picks the same starts.
      for (int j = 0; j < BT; ++j) w.perm[static_cast<std::size_t>(j)] = j;
      for (int i = 0; i < N; ++i) {
        const int j = i + static_cast<int>(rng.below(static_cast<std::uint64_t>(BT - i)));
        std::swap(w.perm[static_cast<std::size_t>(i)], w.perm[static_cast<std::size_t>(j)]);
      }
    }
    for (int i = 0; i < N; ++i) {
      const int j = w.perm[static_cast<std::size_t>(i)];
      w.feat.map().col(i) = WM::features(wm).map().col(j);
      w.cont0(0, i) = wm.cont(0, j);
    }
  }

  /// Imagines from the selected starts, computes every loss, and fills the
  /// actor, critic and cost-critic gradients (zeroed first). Does not step
  /// the optimizers (see update()).
  ActorCriticMetrics loss_and_grads(const typename WM::Params& wm, Rng& rng) {
    Work& w = work->set;
    imagine(wm, rng, w);
    ActorCriticMetrics m = losses(w);
    actor_g.buffer.set_zero();
    critic_g.buffer.set_zero();
    cost_critic_g.buffer.set_zero();
    backward(wm, w);
    return m;
  }

  /// One full actor-critic update: losses, gradients, Adam steps of the three
  /// groups, slow-critic EMA. The Lagrange multipliers advance inside.
  ActorCriticMetrics update(const typename WM::Params& wm, const typename WM::Work& wmw, Rng& rng) {
    select_starts(wmw, rng);
    ActorCriticMetrics m = loss_and_grads(wm, rng);
    m.actor_grad_norm = actor_opt.step(actor.buffer, actor_g.buffer).grad_norm;
    m.critic_grad_norm = critic_opt.step(critic.buffer, critic_g.buffer).grad_norm;
    m.cost_critic_grad_norm = cost_critic_opt.step(cost_critic.buffer, cost_critic_g.buffer).grad_norm;
    critic_slow.update(critic.buffer);
    cost_critic_slow.update(cost_critic.buffer);
    return m;
  }

  /// Registers the three trained groups, their optimizers, the slow copies,
  /// the return normaliser and the multipliers under `prefix` (names as
  /// "<prefix>actor", "<prefix>lagrangian.lambda", ...), so that a resumed run
  /// continues bit-for-bit. Call sync_to_checkpoint() before saving and
  /// sync_from_checkpoint() after loading.
  void add_to(Checkpoint& ck, const std::string& prefix) {
    ck.add(prefix + "actor", actor).add(prefix + "actor_opt", actor_opt);
    ck.add(prefix + "critic", critic).add(prefix + "critic_opt", critic_opt).add(prefix + "critic_slow", critic_slow);
    ck.add(prefix + "cost_critic", cost_critic)
        .add(prefix + "cost_critic_opt", cost_critic_opt)
        .add(prefix + "cost_critic_slow", cost_critic_slow);
    ck.add_value(prefix + "retnorm", retnorm_state_);
    ck.add_value(prefix + "lagrangian.lambda", lagrangian.lambda).add_value(prefix + "lagrangian.mu", lagrangian.mu);
    // Only PID runs carry the controller, so augmented-Lagrangian checkpoints keep their layout.
    if (cfg.constraint == Constraint::Pid) ck.add_value(prefix + "lagrangian.pid", pid);
  }

  /// The cost of one finished training episode: advances the PID controller
  /// (nothing else uses it; the augmented Lagrangian moves per actor update).
  void end_episode(double episode_cost) {
    if (cfg.safe && cfg.constraint == Constraint::Pid) pid.update(episode_cost);
  }
  /// The multiplier currently pricing the cost: λ, or the PID penalty.
  double multiplier() const { return cfg.constraint == Constraint::Pid ? pid.penalty : lagrangian.lambda; }
  /// The quadratic weight μ_k of the augmented Lagrangian; 0 under PID, which has none
  /// (as the per-update metrics report it).
  double quadratic_weight() const { return cfg.constraint == Constraint::Pid ? 0.0 : lagrangian.mu; }
  /// The normaliser's state is not a plain field: copy it out / back in.
  void sync_to_checkpoint() { retnorm_state_ = {retnorm.lo(), retnorm.hi()}; }
  void sync_from_checkpoint() { retnorm.set_state(retnorm_state_.lo, retnorm_state_.hi); }

  /// Imagination and all losses from the selected starts, no gradients
  /// (finite-difference checks call this on the frozen surrogate).
  ActorCriticMetrics evaluate(const typename WM::Params& wm, Rng& rng) {
    Work& w = work->set;
    imagine(wm, rng, w);
    return losses(w);
  }

 private:
  void imagine(const typename WM::Params& wm, Rng& rng, Work& w) {
    for (int k = 0; k <= H; ++k) {
      auto fk = w.feat.map().template middleCols<N>(k * N);
      auto in_k = w.actor_in.map().template middleCols<N>(k * N);
      // The actor reads sg(f_k) (for PIGDreamer the naive f^-_k, the top F
      // rows). Frozen mode keeps the stored copy, so a perturbed actor does not
      // see the states its own perturbation moved.
      if (!w.frozen) in_k = fk.template topRows<F>();
      auto out_k = w.act_out.map().template middleCols<N>(k * N);
      auto a_k = w.act.map().template middleCols<N>(k * N);
      auto eps_k = w.eps.map().template middleCols<N>(k * N);
      auto& nc = w.norm_c[static_cast<std::size_t>(k)];
      Actor::forward(actor.set, in_k, out_k, w.act_c[static_cast<std::size_t>(k)]);
      if (!w.frozen) {
        Normal::forward(out_k, rng, nc, a_k);
        eps_k = nc.eps.map();
      } else {
        Normal::params(out_k, nc);
        nc.eps.map() = eps_k;
        a_k = (nc.mean.map().array() + nc.stddev.map().array() * eps_k.array()).matrix();
      }
      if (k == H) break;
      // RSSM action clip: a·sg(1/max(1, |a|)) (algo.md §1).
      auto clip_k = w.clip.map().template middleCols<N>(k * N);
      if (!w.frozen) clip_k = a_k.unaryExpr([](S x) { return S(1) / std::max(S(1), std::abs(x)); });
      WM::template imag_step<N>(wm, fk, (a_k.array() * clip_k.array()).matrix(), w.img[static_cast<std::size_t>(k)],
                                w.feat.map().template middleCols<N>((k + 1) * N), rng, w.frozen, w.iw);
    }
    // Heads and critics over the whole stacked trajectory at once.
    RewardHead::forward(wm.reward, WM::heads_in(w.feat.map()), w.rew_l.map(), w.rew_c);
    RewardHead::forward(wm.cost, WM::heads_in(w.feat.map()), w.cost_l.map(), w.cost_c);
    WM::ContHead::forward(wm.cont, WM::heads_in(w.feat.map()), w.cont_l.map(), w.cont_c);
    Critic::forward(critic.set, w.feat.map(), w.crit_l.map(), w.crit_c);
    Critic::forward(cost_critic.set, w.feat.map(), w.ccrit_l.map(), w.ccrit_c);
    Critic::forward(critic_slow.slow().set, w.feat.map(), w.slow_l.map(), w.slow_c);
    Critic::forward(cost_critic_slow.slow().set, w.feat.map(), w.cslow_l.map(), w.cslow_c);
    Two::mean(w.rew_l.map(), w.rew_m.map());
    Two::mean(w.cost_l.map(), w.cost_m.map());
    Two::mean(w.crit_l.map(), w.val_m.map());
    Two::mean(w.ccrit_l.map(), w.cval_m.map());
    Two::mean(w.slow_l.map(), w.slow_m.map());
    Two::mean(w.cslow_l.map(), w.cslow_m.map());
    if (!w.frozen) Bernoulli<S>::mode(w.cont_l.map(), w.cont_mode.map());
  }

  ActorCriticMetrics losses(Work& w) {
    const S gamma = static_cast<S>(cfg.gamma);
    for (int n = 0; n < N; ++n) {
      for (int k = 0; k < H; ++k) {
        const int j = (k + 1) * N + n;
        w.r(k, n) = w.rew_m(0, j);
        w.c(k, n) = w.cost_m(0, j);
        w.disc(k, n) = gamma * w.cont_mode(0, j);
      }
      for (int k = 0; k <= H; ++k) {
        w.v(k, n) = w.val_m(0, k * N + n);
        w.cv(k, n) = w.cval_m(0, k * N + n);
      }
    }
    discount_weights(w.disc.map(), w.cont0.map(), w.w.map());
    const S lam = static_cast<S>(cfg.lambda);
    lambda_return(w.r.map(), w.v.map(), w.disc.map(), lam, w.ret.map());
    lambda_return(w.c.map(), w.cv.map(), w.disc.map(), lam, w.cret.map());
    const double scale = w.frozen ? w.frozen_scale : static_cast<double>(retnorm.update(w.ret.data));
    w.frozen_scale = scale;
    if (!w.frozen) {
      w.ret0.map() = w.ret.map();
      w.cret0.map() = w.cret.map();
    }

    ActorCriticMetrics m;
    const double hn = double(H) * N;
    double actor_loss = 0, ent_sum = 0;
    for (int k = 0; k < H; ++k) {
      Normal::entropy(w.norm_c[static_cast<std::size_t>(k)], w.ent.map());
      for (int n = 0; n < N; ++n) {
        const double adv = (double(w.ret(k, n)) - double(w.v(k, n))) / scale;
        actor_loss += double(w.w(k, n)) * (-adv - cfg.actent * double(w.ent(0, n)));
        ent_sum += double(w.ent(0, n));
      }
    }
    actor_loss /= hn;
    // Constraint: Ĵ_c per start from its cost returns (column n of cret, H
    // contiguous entries), then the penalty. The estimator is the augmented
    // Lagrangian's under either constraint.
    double jc = 0;
    for (int n = 0; n < N; ++n) jc += lagrangian.episode_cost(&w.cret(0, n), H);
    jc /= N;
    PenaltyStep lag{};
    if (cfg.safe) {
      if (cfg.constraint == Constraint::Pid)
        lag = pid.evaluate(jc);
      else
        lag = w.frozen ? lagrangian.evaluate(jc) : lagrangian.update(jc);
      actor_loss += lag.psi;
    }
    m.actor_loss = actor_loss;
    m.penalty = lag.psi;
    m.j_c = jc;
    m.lambda = lag.lambda;
    m.mu = lag.mu;
    dpsi_dg_ = lag.dpsi_dg;
    m.entropy = ent_sum / hn;
    m.return_scale = scale;
    m.return_mean = w.ret.map().template cast<double>().mean();
    m.cost_return_mean = w.cret.map().template cast<double>().mean();
    m.value_mean = w.v.map().template cast<double>().mean();
    m.imag_reward = w.r.map().template cast<double>().mean();
    m.imag_cost = w.c.map().template cast<double>().mean();
    m.critic_loss = critic_loss(w, w.crit_l, w.ret0, w.slow_m);
    m.cost_critic_loss = critic_loss(w, w.ccrit_l, w.cret0, w.cslow_m);
    return m;
  }

  /// mean_{k<H,n} w_k (NLL(R_k) + slowreg·NLL(v_slow,k)); leaves tgt/dscale for backward.
  double critic_loss(Work& w, Tensor<S, Bins, NC>& logits, Tensor<S, H, N>& target, Tensor<S, 1, NC>& slow) {
    const double hn = double(H) * N;
    double total = 0;
    set_targets(w, target);
    Two::loss(logits.map(), w.tgt.map(), w.lrow.map());
    for (int j = 0; j < H * N; ++j) total += double(w.dscale(0, j)) * hn * double(w.lrow(0, j));
    Two::loss(logits.map(), slow.map(), w.lrow.map());
    for (int j = 0; j < H * N; ++j) total += cfg.slowreg * double(w.dscale(0, j)) * hn * double(w.lrow(0, j));
    return total / hn;
  }
  void set_targets(Work& w, const Tensor<S, H, N>& target) {
    const S inv = S(1.0 / (double(H) * N));
    w.tgt.map().setZero();
    w.dscale.map().setZero();
    for (int k = 0; k < H; ++k)
      for (int n = 0; n < N; ++n) {
        w.tgt(0, k * N + n) = target(k, n);
        w.dscale(0, k * N + n) = w.w(k, n) * inv;
      }
  }

  void backward(const typename WM::Params& wm, Work& w) {
    const double hn = double(H) * N;
    const S scale = static_cast<S>(w.frozen_scale);
    // dL_π/dR_k = −w_k/(S·HN); dL_π/dV_k (direct) = +w_k/(S·HN).
    w.dv.map().setZero();
    w.dcv.map().setZero();
    w.dr.map().setZero();
    w.dc.map().setZero();
    for (int k = 0; k < H; ++k)
      for (int n = 0; n < N; ++n) {
        w.dret(k, n) = static_cast<S>(-double(w.w(k, n)) / (double(scale) * hn));
        w.dv(k, n) += static_cast<S>(double(w.w(k, n)) / (double(scale) * hn));
      }
    const S lam = static_cast<S>(cfg.lambda);
    lambda_return_backward(w.dret.map(), w.disc.map(), lam, w.dr.map(), w.dv.map());
    // Ψ: dΨ/dC_{k,n} = dΨ/dg · (1/N) · dĴ/dC.
    const double dj = lagrangian.episode_cost_grad(H);
    w.dcret.map().setConstant(static_cast<S>(cfg.safe ? dpsi_dg_ * dj / N : 0.0));
    lambda_return_backward(w.dcret.map(), w.disc.map(), lam, w.dc.map(), w.dcv.map());
    // Into the heads and critics (activation gradients only).
    w.dfeat.map().setZero();
    head_backward<RewardHead>(wm.reward, w.rew_c, w.rew_l, w, w.dr, 1);
    head_backward<RewardHead>(wm.cost, w.cost_c, w.cost_l, w, w.dc, 1);
    head_backward<Critic>(critic.set, w.crit_c, w.crit_l, w, w.dv, 0);
    head_backward<Critic>(cost_critic.set, w.ccrit_c, w.ccrit_l, w, w.dcv, 0);
    // Reverse sweep through the trajectory into the actions and the actor.
    const S eta = static_cast<S>(cfg.actent);
    for (int k = H; k >= 1; --k) {
      // dfeat block k is complete (heads, critics and step k+1); the step's
      // backward adds its share into block k−1 and into the action.
      w.da.map().setZero();
      WM::template imag_step_backward<N>(wm, w.img[static_cast<std::size_t>(k - 1)], w.iw,
                                         w.feat.map().template middleCols<N>((k - 1) * N),
                                         w.feat.map().template middleCols<N>(k * N),
                                         w.dfeat.map().template middleCols<N>(k * N),
                                         w.dfeat.map().template middleCols<N>((k - 1) * N), w.da.map());
      w.da.map().array() *= w.clip.map().template middleCols<N>((k - 1) * N).array();
      auto& nc = w.norm_c[static_cast<std::size_t>(k - 1)];
      w.dout.map().setZero();
      Normal::sample_backward(nc, w.da.map(), w.dout.map());
      for (int n = 0; n < N; ++n) w.dent(0, n) = static_cast<S>(-double(eta) * double(w.w(k - 1, n)) / hn);
      Normal::entropy_backward(nc, w.dent.map(), w.dout.map());
      Actor::backward(actor.set, w.act_c[static_cast<std::size_t>(k - 1)], w.actor_w,
                      w.actor_in.map().template middleCols<N>((k - 1) * N),
                      w.act_out.map().template middleCols<N>((k - 1) * N), w.dout.map(), nn::skip, actor_g.set);
    }
    // Critics: their own losses on the same (constant) trajectory.
    critic_backward(critic.set, w.crit_c, w.crit_l, w.ret0, w.slow_m, critic_g.set, w);
    critic_backward(cost_critic.set, w.ccrit_c, w.ccrit_l, w.cret0, w.cslow_m, cost_critic_g.set, w);
  }

  /// dfeat += J^T of head mean at the columns given by the (rows x N) gradient
  /// `g`, whose row k maps to trajectory block k + offset. A world-model head
  /// (L = RewardHead) reads and writes only its WM::heads_in rows.
  template <class L, class C, int Rows>
  void head_backward(const typename L::Params& p, const C& cache, Tensor<S, Bins, NC>& logits, Work& w,
                     const Tensor<S, Rows, N>& g, int offset) {
    w.dm.map().setZero();
    for (int k = 0; k < Rows; ++k)
      for (int n = 0; n < N; ++n) w.dm(0, (k + offset) * N + n) = g(k, n);
    w.dlogits.map().setZero();
    Two::mean_backward(logits.map(), w.dm.map(), w.dlogits.map());
    if constexpr (std::is_same_v<L, Critic>) {
      Critic::backward(p, cache, w.head_w, w.feat.map(), logits.map(), w.dlogits.map(), w.dfeat.map(), nn::skip);
    } else {
      auto& ws = [&w]() -> auto& {
        if constexpr (kHeadsShareShape)
          return w.head_w;
        else
          return w.rhead_w;
      }();
      L::backward(p, cache, ws, WM::heads_in(w.feat.map()), logits.map(), w.dlogits.map(),
                  WM::heads_in(w.dfeat.map()), nn::skip);
    }
  }

  template <class C, class G>
  void critic_backward(const typename Critic::Params& p, const C& cache, Tensor<S, Bins, NC>& logits,
                       const Tensor<S, H, N>& target, Tensor<S, 1, NC>& slow, G& g, Work& w) {
    set_targets(w, target);
    w.dlogits.map().setZero();
    Two::loss_backward(logits.map(), w.tgt.map(), w.dscale.map(), w.dlogits.map());
    w.dscale.map() *= static_cast<S>(cfg.slowreg);
    Two::loss_backward(logits.map(), slow.map(), w.dscale.map(), w.dlogits.map());
    Critic::backward(p, cache, w.head_w, w.feat.map(), logits.map(), w.dlogits.map(), nn::skip, g);
  }

  double dpsi_dg_ = 0;
  struct RetnormState {
    S lo = 0, hi = 0;
  };
  RetnormState retnorm_state_;
};

}  // namespace pig::agent
