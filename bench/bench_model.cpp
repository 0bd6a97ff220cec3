// SPDX-License-Identifier: MIT
// Model-level benchmarks (issue 4) at the Small preset on one thread:
//
//   BM_WorldModelTrain/Small[Lidar]  one world-model update: zero grads, loss,
//                                    backward, Adam step over a B16 x T64 batch
//                                    loaded once before the loop.
//   BM_ActorCriticTrain/Small        one ActorCritic::update (H = 15 imagination
//                                    from 256 starts, actor, both critics) after
//                                    one pixel world-model forward for the starts.
//   BM_PolicyStep/Small[Lidar]       one batch-1 control step as the agents run
//                                    it between two updates (Policy::act_frozen:
//                                    encoder with its kernels packed once per
//                                    update, RSSM posterior, actor, sampled action).
//   BM_PolicyFreeze/Small            that packing (Policy::freeze_encoder), once
//                                    per update: 0.5 updates per env step at the
//                                    default train ratio.
//   BM_Policy{Step,Freeze}/Small/bf16  the same two for a Policy with
//                                    nn::Weights::Bf16 (dense layers on bf16
//                                    copies, made by freeze with the packing).
//   BM_Policy{Step,Freeze}/Small/bf16conv  the same with nn::Weights::Bf16Conv
//                                    (also the encoder's convolutions as bf16
//                                    dot products; freeze packs their kernels).
//   BM_*/Paper                       the same three at the Paper preset (pixels;
//                                    imagination from all B·T = 1024 starts).
//
// Targets (issue 4; libtorch on 2 cores: 4.0 s per WM update, 950 us per policy
// step): <= 0.8 s per pixel world-model update, <= 120 us per policy step.
//
// FLOPS counts only the GEMM work, analytically from the preset: a matmul of
// (M x K)(K x N) is 2·M·N·K; a convolution (transposed or not) is its im2col
// GEMM, 2·out_pixels·cout·k²·cin (the direct form's work: the layers that run in
// Winograd form do 9/16 of it, conv2d.hpp, so FLOPS there is an effective rate). A layer's backward is one GEMM for the weight
// gradient and one for the input gradient, each the size of the forward, so
// 2x forward, minus whichever of the two is skipped (the encoder's first
// layer has no input gradient; imagination needs activation gradients only
// for the world-model heads and dynamics; the actor and critics skip their
// input gradient). Elementwise work (LayerNorm, SiLU, softmax, KL, the two-hot
// 255-bin heads' softmax, Adam) is not counted, so FLOPS is a lower bound on
// the useful rate; compare with BM_GemmPeak.
//
// Every Work set is built once per process (static, heap): the pixel Work is
// several hundred MB. allocs must read 0.

#include <benchmark/benchmark.h>

#include <memory>

#include "bench_util.hpp"
#include "model_flops.hpp"
#include "pig/agent/actor_critic.hpp"
#include "pig/agent/policy.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/model/config.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/model/world_model.hpp"
#include "pig/optim/adam.hpp"
#include "pig/train/replay.hpp"

namespace {

using namespace pig::bench::flops;
using Cfg = pig::model::Small;
using Paper = pig::model::Paper;
template <class C, int Feat>
using LidarCodec = pig::model::VectorCodec<C, kLidar, Feat>;
template <class P>
using PixelWMOf = pig::model::WorldModel<P, pig::model::ImageCodec>;
template <class P>
using PixelSpecOf = pig::train::ReplaySpec<P::image * P::image * P::channels, 0, 0, P::action>;
using PixelWM = PixelWMOf<Cfg>;
using LidarWM = pig::model::WorldModel<Cfg, LidarCodec>;
using PixelSpec = PixelSpecOf<Cfg>;
using LidarSpec = pig::train::ReplaySpec<0, kLidar, 0, Cfg::action>;

// ---- Rigs, built once per process. ----

template <class WM, class Spec>
struct WmRig {
  using S = typename WM::S;
  pig::Bound<typename WM::Params> p;
  pig::Bound<typename WM::Grads> g;
  std::unique_ptr<pig::Bound<typename WM::Work>> w = WM::make_work();
  typename WM::LossConfig cfg;
  pig::AdamGroup<typename WM::Params> adam{"world_model", pig::AdamConfig{}};
  pig::Rng rng{4};
  bool warm = false;

  WmRig() {
    WM::init(p.set, rng);
    auto batch = std::make_unique<pig::train::ReplayBatch<Spec, WM::B, WM::T>>();
    for (auto& v : batch->image) v = static_cast<std::uint8_t>(rng.below(256));
    for (auto& v : batch->vec) v = static_cast<float>(rng.uniform(0, 3));
    for (auto& a : batch->action) a = static_cast<float>(rng.uniform(-1, 1));
    for (std::size_t j = 0; j < batch->reward.size(); ++j) {
      batch->reward[j] = static_cast<float>(rng.normal());
      batch->cost[j] = static_cast<float>(rng.below(2));
      batch->is_first[j] = j < std::size_t(WM::B) || rng.below(200) == 0;
      batch->is_terminal[j] = rng.below(500) == 0;
    }
    WM::load(*batch, w->set);
  }
  double step() {
    g.buffer.set_zero();
    const auto m = WM::loss(p.set, cfg, rng, w->set);
    WM::backward(p.set, cfg, w->set, g.set);
    adam.step(p.buffer, g.buffer);
    return m.loss;
  }
  /// One untimed warm-up update per process, none on google-benchmark's later calls.
  int warmup() {
    const int n = warm ? 0 : 1;
    warm = true;
    return n;
  }
};

template <class WM, class Spec>
WmRig<WM, Spec>& wm_rig() {
  static const auto rig = std::make_unique<WmRig<WM, Spec>>();
  return *rig;
}

template <class WM, class Spec>
void wm_train(benchmark::State& state, double flops) {
  auto& rig = wm_rig<WM, Spec>();
  pig::bench::run(
      state, flops,
      [&] {
        const double loss = rig.step();
        benchmark::DoNotOptimize(loss);
      },
      rig.warmup());
}

void BM_WorldModelTrain_Small(benchmark::State& state) {
  wm_train<PixelWM, PixelSpec>(state, Flops<Cfg>::pixel_wm_flops());
}
BENCHMARK(BM_WorldModelTrain_Small)->Name("BM_WorldModelTrain/Small")->Unit(benchmark::kMillisecond);

void BM_WorldModelTrain_SmallLidar(benchmark::State& state) {
  wm_train<LidarWM, LidarSpec>(state, Flops<Cfg>::lidar_wm_flops());
}
BENCHMARK(BM_WorldModelTrain_SmallLidar)->Name("BM_WorldModelTrain/SmallLidar")->Unit(benchmark::kMillisecond);

// The paper's shape (model/config.hpp Paper, algo.md §8): the proof that it
// builds and runs allocation-free, and what one update costs on one CPU thread.
// Several GB of activations; one iteration is tens of seconds.
void BM_WorldModelTrain_Paper(benchmark::State& state) {
  wm_train<PixelWMOf<Paper>, PixelSpecOf<Paper>>(state, Flops<Paper>::pixel_wm_flops());
}
BENCHMARK(BM_WorldModelTrain_Paper)
    ->Name("BM_WorldModelTrain/Paper")
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

/// Imagination, actor and both critics of preset P on the posteriors of one
/// pixel world-model forward.
template <class P>
struct AcRig {
  using WM = PixelWMOf<P>;
  using AC = pig::agent::ActorCritic<P, WM>;
  WmRig<WM, PixelSpecOf<P>>& wm = wm_rig<WM, PixelSpecOf<P>>();
  pig::Rng rng{9};
  std::unique_ptr<AC> ac;
  bool warm = false;
  AcRig() {
    WM::loss(wm.p.set, wm.cfg, wm.rng, wm.w->set);  // posteriors of the batch: the starts
    ac = std::make_unique<AC>(pig::agent::ActorCriticConfig{}, rng);
  }
};

template <class P>
void ac_train(benchmark::State& state, int warmup) {
  static const auto rig = std::make_unique<AcRig<P>>();
  pig::bench::run(
      state, Flops<P>::ac_flops(),
      [&] {
        const auto m = rig->ac->update(rig->wm.p.set, rig->wm.w->set, rig->rng);
        benchmark::DoNotOptimize(m.actor_loss);
      },
      rig->warm ? 0 : warmup);
  rig->warm = true;
}

void BM_ActorCriticTrain_Small(benchmark::State& state) { ac_train<Cfg>(state, 2); }
BENCHMARK(BM_ActorCriticTrain_Small)->Name("BM_ActorCriticTrain/Small")->Unit(benchmark::kMillisecond);

void BM_ActorCriticTrain_Paper(benchmark::State& state) { ac_train<Paper>(state, 1); }
BENCHMARK(BM_ActorCriticTrain_Paper)
    ->Name("BM_ActorCriticTrain/Paper")
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

template <class P, class WM, pig::nn::Weights Wt = pig::nn::Weights::Float>
struct PolicyRig {
  using S = typename WM::S;
  using Actor = typename pig::agent::ActorCritic<P, WM>::Actor;
  using Pol = pig::agent::Policy<WM, Actor, 1, Wt>;
  pig::Bound<typename WM::Params> wm;
  pig::Bound<typename Actor::Params> actor;
  Pol policy;
  pig::Rng rng{11};
  float action[P::action] = {};
  int t = 0;
  PolicyRig() {
    WM::init(wm.set, rng);
    Actor::init(actor.set, rng, 1.0);
    auto obs = policy.obs();
    for (int i = 0; i < obs.rows(); ++i) obs(i, 0) = static_cast<S>(rng.uniform(0, 1));
    freeze();
  }
  void freeze() { policy.freeze(wm.set.codec.enc, wm.set.rssm, actor.set); }
  void step() {
    const bool first = t++ % 1000 == 0;
    policy.act_frozen(wm.set, actor.set, &first, rng, true, action);
    benchmark::DoNotOptimize(action);
  }
};

template <class P, class WM, pig::nn::Weights Wt = pig::nn::Weights::Float>
PolicyRig<P, WM, Wt>& policy_rig() {
  static const auto rig = std::make_unique<PolicyRig<P, WM, Wt>>();
  return *rig;
}

template <class P, class WM, pig::nn::Weights Wt = pig::nn::Weights::Float>
void policy_step(benchmark::State& state, double flops) {
  auto& rig = policy_rig<P, WM, Wt>();
  pig::bench::run_sampled<false>(state, flops, [] {}, [&] { rig.step(); }, 10);
}

void BM_PolicyStep_Small(benchmark::State& state) {
  using F = Flops<Cfg>;
  policy_step<Cfg, PixelWM>(state, F::policy_flops(F::encoder_macs().total, F::embed_size()));
}
BENCHMARK(BM_PolicyStep_Small)->Name("BM_PolicyStep/Small")->Unit(benchmark::kMicrosecond);
void BM_PolicyStep_SmallBf16(benchmark::State& state) {
  using F = Flops<Cfg>;
  policy_step<Cfg, PixelWM, pig::nn::Weights::Bf16>(state, F::policy_flops(F::encoder_macs().total, F::embed_size()));
}
BENCHMARK(BM_PolicyStep_SmallBf16)->Name("BM_PolicyStep/Small/bf16")->Unit(benchmark::kMicrosecond);
void BM_PolicyStep_SmallBf16Conv(benchmark::State& state) {
  using F = Flops<Cfg>;
  policy_step<Cfg, PixelWM, pig::nn::Weights::Bf16Conv>(state,
                                                        F::policy_flops(F::encoder_macs().total, F::embed_size()));
}
BENCHMARK(BM_PolicyStep_SmallBf16Conv)->Name("BM_PolicyStep/Small/bf16conv")->Unit(benchmark::kMicrosecond);

// BM_PolicyStep/Small's rig: packing its own parameters again changes nothing.
template <pig::nn::Weights Wt>
void policy_freeze(benchmark::State& state) {
  auto& rig = policy_rig<Cfg, PixelWM, Wt>();
  pig::bench::run(
      state, 0, [&] { rig.freeze(); }, 10);
}
void BM_PolicyFreeze_Small(benchmark::State& state) { policy_freeze<pig::nn::Weights::Float>(state); }
void BM_PolicyFreeze_SmallBf16(benchmark::State& state) { policy_freeze<pig::nn::Weights::Bf16>(state); }
void BM_PolicyFreeze_SmallBf16Conv(benchmark::State& state) { policy_freeze<pig::nn::Weights::Bf16Conv>(state); }
BENCHMARK(BM_PolicyFreeze_Small)->Name("BM_PolicyFreeze/Small")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PolicyFreeze_SmallBf16)->Name("BM_PolicyFreeze/Small/bf16")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PolicyFreeze_SmallBf16Conv)->Name("BM_PolicyFreeze/Small/bf16conv")->Unit(benchmark::kMicrosecond);

void BM_PolicyStep_SmallLidar(benchmark::State& state) {
  using F = Flops<Cfg>;
  policy_step<Cfg, LidarWM>(state, F::policy_flops(F::lidar_enc().total, Cfg::vec_units));
}
BENCHMARK(BM_PolicyStep_SmallLidar)->Name("BM_PolicyStep/SmallLidar")->Unit(benchmark::kMicrosecond);

void BM_PolicyStep_Paper(benchmark::State& state) {
  using F = Flops<Paper>;
  policy_step<Paper, PixelWMOf<Paper>>(state, F::policy_flops(F::encoder_macs().total, F::embed_size()));
}
BENCHMARK(BM_PolicyStep_Paper)->Name("BM_PolicyStep/Paper")->Unit(benchmark::kMicrosecond);

}  // namespace
