// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Constraint handling of SafeDreamer / PIGDreamer: the augmented Lagrangian
/// (the paper's appendix and algo.md §4, SafeDreamer `jaxutils.Lagrange`) and,
/// as an option, the PID Lagrangian (algo.md §4, SafeDreamer `PIDLagrangian`).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

namespace pig::agent {

/// How the episode cost is estimated from the cost λ-returns C^λ (H x N).
enum class CostEstimator {
  PessimisticSum,  ///< Ĵ_c,n = Σ_{k<H} C^λ_{k,n} (SafeDreamer bsrp_lag; ≈ H× harsher)
  Mean,            ///< Ĵ_c,n = mean_{k<H} C^λ_{k,n}
};

/// Which multiplier prices the cost in the actor loss.
enum class Constraint {
  Augmented,  ///< AugmentedLagrangian, advanced once per actor update (the paper's choice)
  Pid,        ///< PidLagrangian, advanced once per finished training episode (option)
};

/// What one actor update computed from the constraint (all of it is logged).
struct PenaltyStep {
  double j_c = 0;       ///< mean_n Ĵ_c,n
  double g = 0;         ///< j_c − d
  double psi = 0;       ///< penalty added to the actor loss
  double dpsi_dg = 0;   ///< slope of Ψ in g
  bool active = false;  ///< the penalty acts on the actor
  double lambda = 0;    ///< multiplier used in this step (λ_k, or the PID penalty)
  double mu = 0;        ///< μ_k used in this step (0 under PID)
};

/// The augmented Lagrangian. Per actor update:
///
///     g    = mean_n(Ĵ_c,n) − d
///     cond = λ_k + μ_k g
///     Ψ    = cond > 0 ? λ_k g + (μ_k/2) g²  :  −λ_k² / (2 μ_k)
///     λ_{k+1} = max(0, cond),   μ_{k+1} = clip(μ_k (1 + growth), μ_k, μ_max)
///
/// Ψ is added to the actor loss; its gradient flows only through g (λ_k and μ_k
/// are constants of the sweep): dΨ/dg = λ_k + μ_k g when active, 0 otherwise.
struct AugmentedLagrangian {
  struct Config {
    double cost_limit = 2.0;     ///< d: cost budget per episode (paper appendix)
    double lambda0 = 1e-6;       ///< λ_0 (SafeDreamer default)
    double mu0 = 5e-9;           ///< μ_0 (SafeDreamer default)
    double growth = 1e-5;        ///< μ ← μ (1 + growth)
    double mu_max = 1.0;
    CostEstimator estimator = CostEstimator::PessimisticSum;
  };

  /// What one update computed; dpsi_dg = λ_k + μ_k g when active (cond > 0), else 0.
  using Step = PenaltyStep;

  Config cfg;
  double lambda = 0;
  double mu = 0;

  AugmentedLagrangian() : AugmentedLagrangian(Config{}) {}
  explicit AugmentedLagrangian(const Config& c) : cfg(c), lambda(c.lambda0), mu(c.mu0) {}

  /// Ĵ_c,n for one start from its H cost λ-returns (float or double; summed in double).
  template <class T>
  double episode_cost(const T* c_ret, int H) const {
    double s = 0;
    for (int k = 0; k < H; ++k) s += double(c_ret[k]);
    return cfg.estimator == CostEstimator::PessimisticSum ? s : s / H;
  }
  /// ∂Ĵ_c,n / ∂C^λ_{k,n} (the same for every k).
  double episode_cost_grad(int H) const { return cfg.estimator == CostEstimator::PessimisticSum ? 1.0 : 1.0 / H; }

  /// Ψ and its slope for the current λ_k, μ_k, without advancing them.
  Step evaluate(double mean_episode_cost) const {
    Step s;
    s.j_c = mean_episode_cost;
    s.g = mean_episode_cost - cfg.cost_limit;
    s.lambda = lambda;
    s.mu = mu;
    const double cond = lambda + mu * s.g;
    s.active = cond > 0;
    if (s.active) {
      s.psi = lambda * s.g + 0.5 * mu * s.g * s.g;
      s.dpsi_dg = lambda + mu * s.g;
    } else {
      s.psi = -lambda * lambda / (2 * mu);
      s.dpsi_dg = 0;
    }
    return s;
  }

  /// Computes Ψ from the mean estimated episode cost and advances λ and μ.
  Step update(double mean_episode_cost) {
    const Step s = evaluate(mean_episode_cost);
    lambda = std::max(0.0, s.lambda + s.mu * s.g);
    mu = std::clamp(mu * (1 + cfg.growth), mu, cfg.mu_max);
    return s;
  }
};

/// PID Lagrangian (Stooke et al.; SafeDreamer `PIDLagrangian.pid_update`), updated
/// once per finished episode with the episode cost:
///
///     δ = J − d;  I = max(0, I + Ki δ);  P = a_p P + (1 − a_p) δ
///     Dc = a_d Dc + (1 − a_d) J;  D = max(0, Dc − Dc_{t−delay})
///     penalty = clip(Kp P + I + Kd D, 0, penalty_max)
///
/// As an alternative to the augmented Lagrangian in the actor loss, the penalty
/// is a constant price on the imagined cost: Ψ = penalty · g with g = Ĵ_c − d, so
/// dΨ/dg = penalty (SafeDreamer uses this multiplier only in its planner, as
/// R − penalty·C; algo.md §4). It is fed the raw cost of each finished training
/// episode; SafeDreamer first smooths it with an EMA of rate 0.01 and waits 5000
/// steps, which the P term's own EMA and the integral's small Ki stand in for here.
struct PidLagrangian {
  struct Config {
    double cost_limit = 2.0;
    double kp = 0.0, ki = 0.1, kd = 0.0;  ///< SafeDreamer defaults
    double alpha_p = 0.95, alpha_d = 0.95;
    double integral0 = 0.001;             ///< I_0 (lagrangian_multiplier_init)
    double penalty_max = 100.0;
  };
  static constexpr int kDelay = 10;  ///< d_delay: the derivative compares with 10 episodes ago

  Config cfg;
  double integral = 0, p = 0, dc = 0, penalty = 0;
  std::array<double, kDelay> history{};  ///< ring of past Dc values, oldest at head
  int head = 0, filled = 0;

  PidLagrangian() : PidLagrangian(Config{}) {}
  explicit PidLagrangian(const Config& c) : cfg(c), integral(c.integral0) {}

  /// Ψ for the actor loss from the mean estimated episode cost; the penalty
  /// itself moves only in update().
  PenaltyStep evaluate(double mean_episode_cost) const {
    PenaltyStep s;
    s.j_c = mean_episode_cost;
    s.g = mean_episode_cost - cfg.cost_limit;
    s.lambda = penalty;
    s.active = penalty > 0;
    s.psi = penalty * s.g;
    s.dpsi_dg = penalty;
    return s;
  }

  /// Advances the controller with the cost of one finished episode; returns the new penalty.
  double update(double episode_cost) {
    const double delta = episode_cost - cfg.cost_limit;
    integral = std::max(0.0, integral + cfg.ki * delta);
    p = cfg.alpha_p * p + (1 - cfg.alpha_p) * delta;
    dc = cfg.alpha_d * dc + (1 - cfg.alpha_d) * episode_cost;
    // The reference's deque starts as [0] and holds at most 10 entries; its
    // front is the oldest kept value.
    const double oldest = filled == 0 ? 0.0 : history[static_cast<std::size_t>(head)];
    const double d = std::max(0.0, dc - oldest);
    penalty = std::clamp(cfg.kp * p + integral + cfg.kd * d, 0.0, cfg.penalty_max);
    push(dc);
    return penalty;
  }

 private:
  void push(double v) {
    // Deque semantics: [0] initially; append; keep the newest kDelay entries.
    if (filled == 0) {
      // First push: the deque was [0]; it becomes [0, v].
      history[0] = 0.0;
      history[1] = v;
      head = 0;
      filled = 2;
      return;
    }
    if (filled < kDelay) {
      history[static_cast<std::size_t>((head + filled) % kDelay)] = v;
      ++filled;
    } else {
      history[static_cast<std::size_t>(head)] = v;
      head = (head + 1) % kDelay;
    }
  }
};

}  // namespace pig::agent
