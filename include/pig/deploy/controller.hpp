// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Controller: the deployed half of a trained agent, on its own. It holds
/// only what runs at deployment (issue "deployed controller", algo.md §7):
/// the observation encoder Enc^-, the naive RSSM (prior step + posterior) and
/// the actor, and maps one camera frame to one action per call, keeping its
/// recurrent state (h, z, a_prev) between calls:
///
///     e = Enc^-(o);  h' = img_step(h, z, a_prev);  z' = mode | sample of post(h', e)
///     a = mode | sample of π(·|[h'; z']);  a_env = clip(a, −1, 1)
///
/// The prior step needs no frame, so prepare() can run it in the time
/// between an action going out and the next frame coming in; step() then
/// runs only the encoder, the posterior and the actor, which shortens the
/// frame-to-action latency by the prior step's share and gives the same
/// actions (the prior step draws nothing from the RNG).
///
/// It needs pig::pig only (Eigen; no Box2D, no libpng): an embedded target
/// links nothing else. Construction allocates (parameters, workspace, GEMM
/// scratch); step() allocates nothing. The parameters are fixed between
/// loads, so the first step after a load packs the encoder's convolution
/// kernels into the workspace (Policy::freeze) and every later step reuses
/// them; the actions are those of the training-time policy.
///
/// Files: `pig export` writes them (tools/export.cpp) in the checked
/// checkpoint format (io/checkpoint.hpp) with one section "controller" holding
/// the tensors enc.*, rssm.*, actor.* and one "controller.info" blob with the
/// sizes. load() validates magic, version, length, checksum and every tensor
/// shape before it touches anything, so a file for another preset, another
/// observation kind or a training checkpoint is refused with a message naming
/// the first difference, and the controller keeps its previous parameters.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pig/agent/policy.hpp"
#include "pig/core/error.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/io/checkpoint.hpp"
#include "pig/model/heads.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/model/world_model.hpp"

namespace pig::deploy {

/// How the controller picks actions. Mode (default) is deterministic; sample
/// draws from the posterior and the actor's Normal with a seeded RNG, as the
/// training-time policy does.
struct ControllerOptions {
  bool sample = false;
  std::uint64_t seed = 0;
};

/// Wt = nn::Weights::Bf16 steps on bf16 copies of the dense layers' weights,
/// made once per load (agent/policy.hpp): the same files, half the bytes per
/// step for those layers, actions within the weights' rounding of the float
/// controller's and bit for bit those of a bf16 Policy. Wt = nn::Weights::Bf16Conv
/// also runs the image encoder's convolutions as bf16 dot products
/// (nn/bf16_encoder.hpp), its bf16 kernels packed at the same time.
template <class Cfg, template <class, int> class CodecT = model::ImageCodec, nn::Weights Wt = nn::Weights::Float>
class Controller {
 public:
  using S = typename Cfg::Scalar;
  using WM = model::WorldModel<Cfg, CodecT>;  // only its naive types: Codec, R, sizes
  using Codec = typename WM::Codec;
  using R = typename WM::R;
  static constexpr int F = WM::F, A = WM::A, Obs = WM::Obs;
  /// The actor of agent/actor_critic.hpp (mean and std pre-activations on f^-).
  using Actor = model::Head<S, F, 2 * A, Cfg::units, Cfg::head_layers>;
  using Pol = agent::Policy<WM, Actor, 1, Wt>;

  struct Params {
    using Scalar = S;
    typename Codec::Enc::Params enc;
    typename R::Params rssm;
    typename Actor::Params actor;
    template <class Fn>
    void each(Fn&& f) {
      f("enc", enc);
      f("rssm", rssm);
      f("actor", actor);
    }
  };

  /// The sizes a file records (a readable check beside the tensor shapes).
  struct Info {
    std::int32_t obs = Obs, action = A, deter = Cfg::deter, stoch = Cfg::stoch, classes = Cfg::classes,
                 units = Cfg::units;
  };

  explicit Controller(ControllerOptions opt = {})
      : opt_(opt), rng_(opt.seed), params_(std::make_unique<Bound<Params>>()), policy_(std::make_unique<Pol>()) {}

  /// Loads `path` (see the file comment); throws pig::Error naming the path
  /// and what is wrong, leaving the controller unchanged.
  explicit Controller(const std::string& path, ControllerOptions opt = {}) : Controller(opt) { load(path); }

  void load(const std::string& path) {
    Info info;
    Checkpoint ck;
    ck.add("controller", *params_).add_value("controller.info", info);
    ck.load(path);
    loaded_ = true;
    frozen_ = false;
    reset();
  }

  /// Writes a controller file from the deployed parts of a trained agent
  /// (atomically: a failed write leaves an existing file intact).
  template <class EncP, class RssmP, class ActorP>
  static void save(const std::string& path, EncP& enc, RssmP& rssm, ActorP& actor) {
    auto dst = std::make_unique<Bound<Params>>();
    copy_set(dst->set.enc, enc);
    copy_set(dst->set.rssm, rssm);
    copy_set(dst->set.actor, actor);
    Info info;
    Checkpoint ck;
    ck.add("controller", *dst).add_value("controller.info", info);
    ck.save(path);
  }

  /// Starts a new episode: the next step() begins from the learned initial state.
  void reset() {
    first_ = true;
    prepared_ = false;
    rng_ = Rng(opt_.seed);
  }

  /// Runs the frame-independent part of the next step now (the learned
  /// initial state after reset(), then h' = img_step(h, z, a_prev)). Optional:
  /// step() runs it itself when it has not been called since the last step;
  /// calling it twice does the work once.
  void prepare() {
    PIG_CHECK(loaded_, "Controller::prepare: no controller file loaded");
    // The parameters are fixed between loads, so they are packed once, not per step.
    if (!frozen_) {
      policy_->freeze(params_->set.enc, params_->set.rssm, params_->set.actor);
      frozen_ = true;
    }
    if (prepared_) return;
    const bool first[1] = {first_};
    policy_->prepare(params_->set.rssm, first);
    prepared_ = true;
  }

  /// One control step from a camera frame: Obs bytes, HWC, as the camera
  /// renders it. Returns the A actions in [−1, 1] (valid until the next call).
  const float* step(const std::uint8_t* frame) {
    auto o = policy_->obs();
    const S inv = S(1) / S(255);
    for (int i = 0; i < Obs; ++i) o(i, 0) = S(frame[i]) * inv;
    return act();
  }
  /// One control step from an already preprocessed observation (Obs floats;
  /// a sensor vector for lidar-trained controllers). NaN or Inf is refused.
  const float* step(const float* obs) {
    auto o = policy_->obs();
    for (int i = 0; i < Obs; ++i) o(i, 0) = S(obs[i]);
    return act();
  }

  const Params& params() const { return params_->set; }
  /// Mutable parameters: the next prepare() (or step()) packs them again, so
  /// edits made through this reference before it count; keep no reference
  /// across steps.
  Params& params() {
    frozen_ = false;
    return params_->set;
  }
  const typename Pol::Work& state() const { return policy_->work(); }

 private:
  const float* act() {
    PIG_CHECK(loaded_, "Controller::step: no controller file loaded");
    prepare();
    policy_->act_frozen(params_->set.enc, params_->set.rssm, params_->set.actor, rng_, opt_.sample, action_);
    first_ = false;
    prepared_ = false;
    return action_;
  }

  /// Copies a tensor set into another of the same layout, checking names and shapes.
  template <class Dst, class Src>
  static void copy_set(Dst& dst, Src& src) {
    std::vector<std::pair<std::string, const S*>> from;
    std::vector<int> sizes;
    for_each_tensor(src, [&](const std::string& name, auto& t) {
      from.emplace_back(name, t.data);
      sizes.push_back(std::remove_reference_t<decltype(t)>::size);
    });
    std::size_t i = 0;
    for_each_tensor(dst, [&](const std::string& name, auto& t) {
      constexpr int n = std::remove_reference_t<decltype(t)>::size;
      PIG_CHECK(i < from.size() && from[i].first == name && sizes[i] == n, "Controller::save: tensor ", name,
                " does not match the agent's layout");
      for (int k = 0; k < n; ++k) t.data[k] = from[i].second[k];
      ++i;
    });
    PIG_CHECK(i == from.size(), "Controller::save: the agent's set has more tensors than the controller's");
  }

  ControllerOptions opt_;
  Rng rng_;
  std::unique_ptr<Bound<Params>> params_;
  std::unique_ptr<Pol> policy_;
  bool first_ = true;
  bool prepared_ = false;  // policy_ holds h' for the state after the last step
  bool loaded_ = false;
  bool frozen_ = false;  // policy_ holds what freeze() packs of params_
  float action_[A] = {};
};

}  // namespace pig::deploy
