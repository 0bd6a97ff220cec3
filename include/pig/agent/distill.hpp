// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Distill(Lag): a privileged teacher policy distilled into the camera-only
/// student (algo.md §6; the paper names the baseline and gives no details, so
/// the scheme is ours and stated here in full).
///
/// Models (model::DistillVariant): one world-model loss, one Adam group, over
///   - the student's model: SafeDreamer's naive RSSM^- on e^- = Enc^-(o) with
///     Dec^-(f^-) → o (no heads: the student is not trained on returns);
///   - the teacher's model: the privileged RSSM^+ on e^+ = Enc^+(i) with
///     Dec^+(f^+) → i and the reward, cost and continue heads on f^+.
///
/// Per update, on a replay batch (B·T posterior states):
///   1. the world-model step;
///   2. the teacher π^T(a|sg f^+): SafeDreamer's safe actor-critic in the
///      privileged model alone (imagination on RSSM^+'s prior, critics v(f^+),
///      v_c(f^+), its return normaliser and augmented Lagrangian), i.e. the
///      ActorCritic of agent/scaffolder.hpp's ExploreView;
///   3. the student π^S(a|sg f^-): behaviour cloning of the teacher's mode on
///      the same states, both sides stop-gradient:
///          L_distill = −mean_{b,t} ln π^S(sg μ^T(f^+_{b,t}) | sg f^-_{b,t})
///      (Normal log-likelihood: trains the student's mean and its std).
///
/// Data collection alternates episodes between teacher and student (as
/// Scaffolder's two actors): the teacher's episodes show the student good
/// behaviour, the student's own episodes put its states into replay where the
/// teacher labels them (a DAgger-style correction of covariate shift; the
/// labels come from the teacher's posterior of the same record, which reads i).
/// Evaluation, export and the deployed controller use the student only; the
/// privileged vector never reaches it.

#include <Eigen/Core>
#include <cstdint>
#include <memory>

#include "pig/agent/actor_critic.hpp"
#include "pig/agent/policy.hpp"
#include "pig/agent/safe_dreamer.hpp"
#include "pig/agent/scaffolder.hpp"
#include "pig/agent/world_model_learner.hpp"
#include "pig/dist/normal_head.hpp"
#include "pig/io/checkpoint.hpp"
#include "pig/model/privileged_world_model.hpp"
#include "pig/optim/adam.hpp"

namespace pig::agent {

/// Runtime knobs of the student's distillation (the rest is SafeDreamerConfig).
struct DistillConfig {
  AdamConfig student_opt{1e-4, 0.9, 0.999, 1e-5, 100.0};  ///< the actor optimiser's constants, lr as the critics'
};

/// The behaviour-cloning step of the student on B·T states (step 3 above).
template <class Cfg, class WM>
struct StudentDistill {
  using S = typename Cfg::Scalar;
  using Scalar = S;
  static constexpr int F = WM::F, A = WM::A, BT = WM::BT;
  using Actor = model::Head<S, F, 2 * A, Cfg::units, Cfg::head_layers>;
  using Normal = NormalHead<S, A, BT>;

  struct Work {
    using Scalar = S;
    Tensor<S, F, BT> in_s, in_t;  // sg f^-, sg f^+
    typename Actor::template Cache<BT> sc, tc;
    typename Actor::template Workspace<BT> ws;
    Tensor<S, 2 * A, BT> out_s, out_t, dout;
    typename Normal::Cache ns;
    Tensor<S, A, BT> target;  // μ^T
    Tensor<S, 1, BT> lp, dlp;
    template <class Fn>
    void each(Fn&& f) {
      f("in_s", in_s);
      f("in_t", in_t);
      f("sc", sc);
      f("tc", tc);
      f("ws", ws);
      f("out_s", out_s);
      f("out_t", out_t);
      f("dout", dout);
      f("ns", ns);
      f("target", target);
      f("lp", lp);
      f("dlp", dlp);
    }
  };

  /// Reads the teacher's labels and the student's inputs from the world model's
  /// last forward (constants of the step).
  static void load(const typename WM::Work& wm, const typename Actor::Params& teacher, Work& w) {
    w.in_s.map() = wm.seq.feat.map();
    w.in_t.map() = wm.pw.seq.feat.map();
    Actor::forward(teacher, w.in_t.map(), w.out_t.map(), w.tc);
    Normal::mode(w.out_t.map(), w.target.map());
  }
  /// L_distill for the student's parameters (no gradients).
  static double loss(const typename Actor::Params& student, Work& w) {
    Actor::forward(student, w.in_s.map(), w.out_s.map(), w.sc);
    Normal::params(w.out_s.map(), w.ns);
    Normal::log_prob(w.ns, w.target.map(), w.lp.map());
    return -w.lp.map().template cast<double>().mean();
  }
  /// Gradients of the last loss() into g (+=).
  template <class G>
  static void backward(const typename Actor::Params& student, Work& w, G& g) {
    w.dlp.map().setConstant(S(-1) / S(BT));
    w.dout.map().setZero();
    Normal::log_prob_backward(w.ns, w.target.map(), w.dlp.map(), w.dout.map());
    Actor::backward(student, w.sc, w.ws, w.in_s.map(), w.out_s.map(), w.dout.map(), nn::skip, g);
  }
};

template <class Cfg, template <class, int> class CodecT, int PrivN>
class Distill {
 public:
  using S = typename Cfg::Scalar;
  using WM = model::PrivilegedWorldModel<Cfg, CodecT, PrivN, model::DistillVariant>;
  using LossConfig = typename WM::LossConfig;
  using Teacher = ActorCritic<Cfg, ExploreView<WM>>;
  using Student = StudentDistill<Cfg, WM>;
  using Actor = typename Student::Actor;
  static_assert(std::is_same_v<Actor, typename Teacher::Actor>, "teacher and student share the actor's shape");
  using Pol = Policy<WM, Actor, 1>;
  using TeacherPol = ExplorePolicy<WM, Actor>;

  Distill(const SafeDreamerConfig& cfg, std::uint64_t seed, LossConfig loss = {}, DistillConfig dcfg = {})
      : cfg_(cfg),
        rng_(seed),
        wm_(cfg.wm_opt, loss, rng_),
        student_opt_("student", dcfg.student_opt),
        swork_(std::make_unique<Bound<typename Student::Work>>()) {
    teacher_ = std::make_unique<Teacher>(cfg.ac, rng_);
    Actor::init(student_.set, rng_, 1.0);
  }

  /// One update: world model, teacher actor-critic, student distillation (see the file comment).
  template <class RB>
  TrainMetrics train(const RB& batch) {
    TrainMetrics m;
    m.wm = wm_.step(batch, rng_, m.wm_grad_norm);
    policy_.parameters_changed();
    m.explore = teacher_->update(wm_.params().set, wm_.work(), rng_);
    auto& sw = swork_->set;
    Student::load(wm_.work(), teacher_->actor.set, sw);
    m.ac.actor_loss = Student::loss(student_.set, sw);
    student_g_.buffer.set_zero();
    Student::backward(student_.set, sw, student_g_.set);
    m.ac.actor_grad_norm = student_opt_.step(student_.buffer, student_g_.buffer).grad_norm;
    // The student's entropy on the batch, for the log (it should fall as it fits the teacher).
    typename Student::Normal::Cache& nc = sw.ns;
    Eigen::Matrix<S, 1, WM::BT> ent;
    Student::Normal::entropy(nc, ent);
    m.ac.entropy = ent.template cast<double>().mean();
    m.ac.lambda = teacher_->multiplier();
    m.ac.mu = teacher_->quadratic_weight();
    return m;
  }

  /// The student (evaluation, deployment). As Dreamer::act, the encoder's
  /// kernels are packed once per change of the parameters, not once per step.
  void act(const S* obs, bool is_first, bool sample, float* action) {
    for (int i = 0; i < Pol::Obs; ++i) policy_.obs()(i, 0) = obs[i];
    const bool first[1] = {is_first};
    policy_.act_packed_once(wm_.params().set, student_.set, first, rng_, sample, action);
  }
  /// Data collection: episodes alternate between teacher (first) and student.
  void act_collect(const S* obs, const float* priv, bool is_first, bool sample, float* action) {
    if (is_first) teacher_turn_ = teacher_turn_ != 0 ? 0 : 1;
    if (teacher_turn_ != 0)
      tpol_.act(wm_.params().set, teacher_->actor.set, obs, priv, is_first, rng_, sample, action);
    else
      act(obs, is_first, sample, action);
  }
  bool exploring() const { return teacher_turn_ != 0; }

  /// The student's policy; a caller may overwrite its packed encoder, so the next act() packs again.
  Pol& policy() {
    policy_.parameters_changed();
    return policy_;
  }

  void add_to(Checkpoint& ck) {
    policy_.parameters_changed();  // a load writes the parameters through these references
    wm_.add_to(ck);
    ck.add("student", student_).add("student_opt", student_opt_);
    teacher_->add_to(ck, "teacher_");
    ck.add_value("teacher_turn", teacher_turn_);
    tpol_.add_to(ck, "teacher_policy");
    ck.add("rng", rng_);
  }
  void sync_to_checkpoint() { teacher_->sync_to_checkpoint(); }
  void sync_from_checkpoint() {
    policy_.parameters_changed();
    teacher_->sync_from_checkpoint();
  }

  /// Writable, so the next act() packs the encoder again.
  Bound<typename WM::Params>& world_model() {
    policy_.parameters_changed();
    return wm_.params();
  }
  const typename WM::Work& world_model_work() const { return wm_.work(); }
  Bound<typename Actor::Params>& deployed_actor() { return student_; }
  /// The teacher's actor-critic (the trainer logs its terms as the exploration actor's).
  Teacher& explore_actor_critic() { return *teacher_; }
  TeacherPol& explore_policy() { return tpol_; }
  typename Student::Work& student_work() { return swork_->set; }
  double lambda() const { return teacher_->multiplier(); }
  /// The cost of a finished training episode (the PID Lagrangian's input;
  /// only the teacher is constrained).
  void end_episode(double episode_cost) { teacher_->end_episode(episode_cost); }
  Rng& rng() { return rng_; }
  const SafeDreamerConfig& config() const { return cfg_; }

 private:
  SafeDreamerConfig cfg_;
  Rng rng_;
  WorldModelLearner<WM> wm_;  // after rng_: it draws its initial parameters from it
  Bound<typename Actor::Params> student_;
  Bound<typename Actor::Grads> student_g_;
  AdamGroup<typename Actor::Params> student_opt_;
  std::unique_ptr<Bound<typename Student::Work>> swork_;
  std::unique_ptr<Teacher> teacher_;
  Pol policy_;
  TeacherPol tpol_;
  std::int32_t teacher_turn_ = 0;
};

}  // namespace pig::agent
