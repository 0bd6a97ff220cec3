// SPDX-License-Identifier: MIT
// Per-method training cost at the Small preset on pixels, one thread (issue 5):
//
//   BM_WorldModelTrain/Small/<method>    one world-model update (zero grads, loss,
//                                        backward, Adam) over a B16 x T64 batch with
//                                        the SafetyPointGoal1 privileged vector (33)
//   BM_ActorCriticTrain/Small/<method>   one ActorCritic::update from 256 starts
//                                        (Twisted Imagination for the PIG methods)
//   BM_ControllerStep/Small              one deploy::Controller::step from a 64x64
//                                        frame (uint8 -> encoder -> posterior -> actor)
//   BM_ControllerLatency/Small/manual_time  the same step() after an untimed
//                                        prepare() (the prior step run between frames),
//                                        timed by steady_clock around step() alone
//   BM_Controller{Step,Latency}/Small/bf16  the same with nn::Weights::Bf16: the
//                                        dense layers on bf16 copies of their weights
//   BM_Controller{Step,Latency}/Small/bf16conv  the same with nn::Weights::Bf16Conv:
//                                        also the encoder's convolutions as bf16 dot products
//
// Methods: safedreamer, pigdreamer, pig_norep, informed_dreamer, scaffolder
// (its actor-critic update is both of its actor-critics: the target actor in
// Nested Latent Imagination and the exploration actor in the full model). The
// paper reports +22-28% training time for PIGDreamer over SafeDreamer on a GPU
// and +69% for Scaffolder. Target for the controller:
// <= 120 us, allocs 0. FLOPS: GEMM work only (model_flops.hpp).

#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <memory>
#include <string>

#include "bench_util.hpp"
#include "model_flops.hpp"
#include "pig/agent/actor_critic.hpp"
#include "pig/agent/scaffolder.hpp"
#include "pig/core/thread_pool.hpp"
#include "pig/deploy/controller.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/model/privileged_world_model.hpp"
#include "pig/model/world_model.hpp"
#include "pig/optim/adam.hpp"
#include "pig/train/replay.hpp"

namespace {

using namespace pig::bench::flops;
using Cfg = pig::model::Small;
using F = Flops<Cfg>;
using pig::model::ImageCodec;
using SD = pig::model::WorldModel<Cfg, ImageCodec>;
template <class V>
using PWM = pig::model::PrivilegedWorldModel<Cfg, ImageCodec, kPriv, V>;
using PIG = PWM<pig::model::PigDreamerVariant>;
using NoRep = PWM<pig::model::PigNoRepVariant>;
using Informed = PWM<pig::model::InformedDreamerVariant>;
using Scaff = PWM<pig::model::ScaffolderVariant>;
using Spec = pig::train::ReplaySpec<Cfg::image * Cfg::image * Cfg::channels, 0, kPriv, Cfg::action>;

/// Scaffolder's exploration actor-critic (heads on f^+, WM::HR0 != 0); nothing for the others.
struct NoExplore {
  struct Metrics {
    double actor_loss = 0;
  };
  template <class... Args>
  Metrics update(Args&&...) {
    return {};
  }
};
template <class WM, bool = (WM::HR0 != 0)>
struct ExploreOf {
  using type = NoExplore;
};
template <class WM>
struct ExploreOf<WM, true> {
  using type = pig::agent::ActorCritic<Cfg, pig::agent::ExploreView<WM>>;
};

template <class WM>
struct Rig {
  pig::Bound<typename WM::Params> p;
  pig::Bound<typename WM::Grads> g;
  std::unique_ptr<pig::Bound<typename WM::Work>> w = WM::make_work();
  typename WM::LossConfig cfg;
  pig::AdamGroup<typename WM::Params> adam{"world_model", pig::AdamConfig{}};
  pig::Rng rng{4};
  std::unique_ptr<pig::agent::ActorCritic<Cfg, WM>> ac;
  std::unique_ptr<typename ExploreOf<WM>::type> xac;  // Scaffolder only
  bool wm_warm = false, ac_warm = false;
  Rig() {
    WM::init(p.set, rng);
    auto batch = std::make_unique<pig::train::ReplayBatch<Spec, WM::B, WM::T>>();
    for (auto& v : batch->image) v = static_cast<std::uint8_t>(rng.below(256));
    for (auto& v : batch->priv) v = static_cast<float>(rng.normal() * 2);
    for (auto& a : batch->action) a = static_cast<float>(rng.uniform(-1, 1));
    for (std::size_t j = 0; j < batch->reward.size(); ++j) {
      batch->reward[j] = static_cast<float>(rng.normal());
      batch->cost[j] = static_cast<float>(rng.below(2));
      batch->is_first[j] = j < std::size_t(WM::B) || rng.below(200) == 0;
      batch->is_terminal[j] = rng.below(500) == 0;
    }
    WM::load(*batch, w->set);
    WM::loss(p.set, cfg, rng, w->set);
    ac = std::make_unique<pig::agent::ActorCritic<Cfg, WM>>(pig::agent::ActorCriticConfig{}, rng);
    if constexpr (WM::HR0 != 0)
      xac = std::make_unique<typename ExploreOf<WM>::type>(pig::agent::ActorCriticConfig{}, rng);
  }
  double wm_step() {
    g.buffer.set_zero();
    const auto m = WM::loss(p.set, cfg, rng, w->set);
    WM::backward(p.set, cfg, w->set, g.set);
    adam.step(p.buffer, g.buffer);
    return m.loss;
  }
};

template <class WM>
Rig<WM>& rig() {
  static const auto r = std::make_unique<Rig<WM>>();
  return *r;
}

/// The pool of `threads` threads the update runs on (core/thread_pool.hpp),
/// made once per count; its workers' packing buffers are allocated here,
/// before any timed iteration.
pig::ThreadPool& pool_of(int threads) {
  static std::map<int, std::unique_ptr<pig::ThreadPool>> pools;
  auto& p = pools[threads];
  if (!p) {
    p = std::make_unique<pig::ThreadPool>(threads);
    pig::ParallelScope scope(p.get());
    pig::warm_up_gemm<float>();
  }
  return *p;
}

template <class WM>
void wm_train(benchmark::State& state, double flops, int threads = 1) {
  auto& r = rig<WM>();
  pig::ParallelScope scope(&pool_of(threads));
  pig::bench::run(
      state, flops, [&] { benchmark::DoNotOptimize(r.wm_step()); }, r.wm_warm ? 0 : 1);
  r.wm_warm = true;
}
template <class WM>
void ac_train(benchmark::State& state, double flops, int threads = 1) {
  auto& r = rig<WM>();
  pig::ParallelScope scope(&pool_of(threads));
  pig::bench::run(
      state, flops,
      [&] {
        const auto m = r.ac->update(r.p.set, r.w->set, r.rng);
        benchmark::DoNotOptimize(m.actor_loss);
        if (r.xac) benchmark::DoNotOptimize(r.xac->update(r.p.set, r.w->set, r.rng).actor_loss);
      },
      r.ac_warm ? 0 : 2);
  r.ac_warm = true;
}

// Their argument: the threads of the pool (threads:N).
void BM_WM_SD(benchmark::State& s) { wm_train<SD>(s, F::privileged_wm_flops(false, false, false), int(s.range(0))); }
void BM_WM_PIG(benchmark::State& s) { wm_train<PIG>(s, F::privileged_wm_flops(true, true, true), int(s.range(0))); }
void BM_WM_NoRep(benchmark::State& s) { wm_train<NoRep>(s, F::privileged_wm_flops(true, false, true)); }
void BM_WM_Informed(benchmark::State& s) { wm_train<Informed>(s, F::privileged_wm_flops(false, false, true)); }
// threads:N: the update's products split over a pool of N threads (the same floats).
BENCHMARK(BM_WM_SD)
    ->Name("BM_WorldModelTrain/Small/safedreamer")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WM_PIG)
    ->Name("BM_WorldModelTrain/Small/pigdreamer")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WM_NoRep)->Name("BM_WorldModelTrain/Small/pig_norep")->Unit(benchmark::kMillisecond);
void BM_WM_Scaff(benchmark::State& s) { wm_train<Scaff>(s, F::privileged_wm_flops(true, false, true, true)); }
BENCHMARK(BM_WM_Informed)->Name("BM_WorldModelTrain/Small/informed_dreamer")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WM_Scaff)->Name("BM_WorldModelTrain/Small/scaffolder")->Unit(benchmark::kMillisecond);

void BM_AC_SD(benchmark::State& s) { ac_train<SD>(s, F::imagination_ac_flops(F::kF, 1), int(s.range(0))); }
void BM_AC_PIG(benchmark::State& s) { ac_train<PIG>(s, F::imagination_ac_flops(2 * F::kF, 2), int(s.range(0))); }
void BM_AC_NoRep(benchmark::State& s) { ac_train<NoRep>(s, F::imagination_ac_flops(2 * F::kF, 2)); }
void BM_AC_Informed(benchmark::State& s) { ac_train<Informed>(s, F::imagination_ac_flops(F::kF, 1)); }
BENCHMARK(BM_AC_SD)
    ->Name("BM_ActorCriticTrain/Small/safedreamer")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_AC_PIG)
    ->Name("BM_ActorCriticTrain/Small/pigdreamer")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_AC_NoRep)->Name("BM_ActorCriticTrain/Small/pig_norep")->Unit(benchmark::kMillisecond);
void BM_AC_Scaff(benchmark::State& s) {
  ac_train<Scaff>(s, F::imagination_ac_flops(2 * F::kF, 2, F::kF, F::nli_step_macs()) +
                         F::imagination_ac_flops(F::kF, 1));
}
BENCHMARK(BM_AC_Informed)->Name("BM_ActorCriticTrain/Small/informed_dreamer")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_AC_Scaff)->Name("BM_ActorCriticTrain/Small/scaffolder")->Unit(benchmark::kMillisecond);

/// The controller from a file written by Controller::save of a freshly
/// initialised PIGDreamer's deployed parts (weights do not change the cost).
template <pig::nn::Weights Wt = pig::nn::Weights::Float>
struct ControllerRig {
  using Ctl = pig::deploy::Controller<Cfg, pig::model::ImageCodec, Wt>;
  std::unique_ptr<Ctl> ctl;
  std::unique_ptr<std::uint8_t[]> frame{new std::uint8_t[Ctl::Obs]};
  int t = 0;
  ControllerRig() {
    pig::Rng rng(3);
    auto wm = std::make_unique<pig::Bound<PIG::Params>>();
    PIG::init(wm->set, rng);
    pig::Bound<pig::agent::ActorCritic<Cfg, PIG>::Actor::Params> actor;
    pig::agent::ActorCritic<Cfg, PIG>::Actor::init(actor.set, rng, 1.0);
    const std::string path = "bench_controller.bin";
    Ctl::save(path, wm->set.codec.enc, wm->set.rssm, actor.set);
    ctl = std::make_unique<Ctl>(path);
    std::remove(path.c_str());
    for (int i = 0; i < Ctl::Obs; ++i) frame[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(rng.below(256));
  }
};

template <pig::nn::Weights Wt>
void controller_step(benchmark::State& state) {
  static const auto r = std::make_unique<ControllerRig<Wt>>();
  pig::bench::run_sampled<false>(
      state, F::policy_flops(F::encoder_macs().total, F::embed_size()),
      [&] {
        if (r->t++ % 250 == 0) r->ctl->reset();  // an episode of 250 agent steps
      },
      [&] { benchmark::DoNotOptimize(r->ctl->step(r->frame.get())); }, 10);
}
void BM_ControllerStep_Small(benchmark::State& state) { controller_step<pig::nn::Weights::Float>(state); }
void BM_ControllerStep_SmallBf16(benchmark::State& state) { controller_step<pig::nn::Weights::Bf16>(state); }
void BM_ControllerStep_SmallBf16Conv(benchmark::State& state) { controller_step<pig::nn::Weights::Bf16Conv>(state); }
BENCHMARK(BM_ControllerStep_Small)->Name("BM_ControllerStep/Small")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ControllerStep_SmallBf16)->Name("BM_ControllerStep/Small/bf16")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ControllerStep_SmallBf16Conv)
    ->Name("BM_ControllerStep/Small/bf16conv")
    ->Unit(benchmark::kMicrosecond);

/// The frame-to-action latency when the controller runs prepare() (the prior
/// step, which needs no frame) between frames, as a control loop can while the
/// actuators act: only step() is timed. allocs counts prepare() and step().
template <pig::nn::Weights Wt>
void controller_latency(benchmark::State& state) {
  static const auto r = std::make_unique<ControllerRig<Wt>>();
  pig::bench::run_sampled<true>(
      state, F::policy_flops(F::encoder_macs().total, F::embed_size()) - 2 * F::img_step_macs(),
      [&] {
        if (r->t++ % 250 == 0) r->ctl->reset();
        r->ctl->prepare();
      },
      [&] { benchmark::DoNotOptimize(r->ctl->step(r->frame.get())); }, 10);
}
void BM_ControllerLatency_Small(benchmark::State& state) { controller_latency<pig::nn::Weights::Float>(state); }
void BM_ControllerLatency_SmallBf16(benchmark::State& state) { controller_latency<pig::nn::Weights::Bf16>(state); }
void BM_ControllerLatency_SmallBf16Conv(benchmark::State& state) { controller_latency<pig::nn::Weights::Bf16Conv>(state); }
BENCHMARK(BM_ControllerLatency_Small)
    ->Name("BM_ControllerLatency/Small")
    ->Unit(benchmark::kMicrosecond)
    ->UseManualTime();
BENCHMARK(BM_ControllerLatency_SmallBf16)
    ->Name("BM_ControllerLatency/Small/bf16")
    ->Unit(benchmark::kMicrosecond)
    ->UseManualTime();
BENCHMARK(BM_ControllerLatency_SmallBf16Conv)
    ->Name("BM_ControllerLatency/Small/bf16conv")
    ->Unit(benchmark::kMicrosecond)
    ->UseManualTime();

}  // namespace
