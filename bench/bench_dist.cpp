// SPDX-License-Identifier: MIT
// Distributions and optimizer: the per-update costs outside the GEMMs.
// FLOPS counters count exp/log/div as one FLOP each (a rough scale for
// comparing sizes, not a roofline figure).

#include <benchmark/benchmark.h>

#include "bench_util.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/dist/onehot_categorical.hpp"
#include "pig/dist/two_hot.hpp"
#include "pig/optim/adam.hpp"

namespace {

template <int G, int K, int B>
struct CatWork {
  using Scalar = float;
  pig::Tensor<float, G * K, B> post, prior, z, dpost, dprior;
  pig::Tensor<float, 1, B> loss, kl, ones;
  template <class F>
  void each(F&& f) {
    f("post", post);
    f("prior", prior);
    f("z", z);
    f("dpost", dpost);
    f("dprior", dprior);
    f("loss", loss);
    f("kl", kl);
    f("ones", ones);
  }
};

// One RSSM time step's distribution work: ST sample of the posterior, its
// backward, and the balanced KL forward and backward.
template <int G, int K, int B>
void BM_CategoricalStep(benchmark::State& state) {
  using C = pig::OneHotCategorical<float, G, K>;
  pig::Bound<CatWork<G, K, B>> w;
  pig::Rng rng(1);
  for (int i = 0; i < G * K * B; ++i) {
    w.set.post.data[i] = static_cast<float>(rng.uniform(-2, 2));
    w.set.prior.data[i] = static_cast<float>(rng.uniform(-2, 2));
  }
  w.set.ones.map().setOnes();
  pig::BalancedKlConfig<float> cfg;
  cfg.free = 0.0f;  // every column active: the expensive path
  // Per group and column: ~4 softmaxes of K (exp, sum, div) for sample + backward,
  // ~8 in the KL pair; ~4 K FLOP each.
  const double flops = 12.0 * 4.0 * K * G * B;
  pig::bench::run(state, flops, [&] {
    C::sample(w.set.post.map(), rng, w.set.z.map());
    C::sample_backward(w.set.post.map(), w.set.z.map(), w.set.dpost.map());
    C::balanced_kl(cfg, w.set.post.map(), w.set.prior.map(), w.set.loss.map(), w.set.kl.map());
    C::balanced_kl_backward(cfg, w.set.post.map(), w.set.prior.map(), w.set.ones.map(), w.set.dpost.map(),
                            w.set.dprior.map());
    benchmark::DoNotOptimize(w.set.dprior.data);
  });
}
BENCHMARK(BM_CategoricalStep<16, 16, 512>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CategoricalStep<48, 48, 64>)->Unit(benchmark::kMicrosecond);

// The same step through prepared caches: one softmax + log per logit, then no
// transcendental functions in sample, KL or any backward.
template <int G, int K, int B>
void BM_CategoricalStepCached(benchmark::State& state) {
  using C = pig::OneHotCategorical<float, G, K>;
  pig::Bound<CatWork<G, K, B>> w;
  pig::Bound<typename C::template Cache<B>> cp, cq;
  pig::Rng rng(1);
  for (int i = 0; i < G * K * B; ++i) {
    w.set.post.data[i] = static_cast<float>(rng.uniform(-2, 2));
    w.set.prior.data[i] = static_cast<float>(rng.uniform(-2, 2));
  }
  w.set.ones.map().setOnes();
  pig::BalancedKlConfig<float> cfg;
  cfg.free = 0.0f;
  const double flops = 12.0 * 4.0 * K * G * B;  // same work as BM_CategoricalStep
  pig::bench::run(state, flops, [&] {
    C::prepare(w.set.post.map(), cp.set);
    C::prepare(w.set.prior.map(), cq.set);
    C::sample(cp.set, rng, w.set.z.map());
    C::sample_backward(cp.set, w.set.z.map(), w.set.dpost.map());
    C::balanced_kl(cfg, cp.set, cq.set, w.set.loss.map(), w.set.kl.map());
    C::balanced_kl_backward(cfg, cp.set, cq.set, w.set.ones.map(), w.set.dpost.map(), w.set.dprior.map());
    benchmark::DoNotOptimize(w.set.dprior.data);
  });
}
BENCHMARK(BM_CategoricalStepCached<16, 16, 512>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CategoricalStepCached<48, 48, 64>)->Unit(benchmark::kMicrosecond);

template <int B>
struct TwoHotWork {
  using Scalar = float;
  pig::Tensor<float, 255, B> logits, dlogits;
  pig::Tensor<float, 1, B> x, loss, mean, ones;
  template <class F>
  void each(F&& f) {
    f("logits", logits);
    f("dlogits", dlogits);
    f("x", x);
    f("loss", loss);
    f("mean", mean);
    f("ones", ones);
  }
};

// A reward/cost/critic head's loss, mean and both backwards over B states.
template <int B>
void BM_TwoHot(benchmark::State& state) {
  using T = pig::TwoHot<float>;
  pig::Bound<TwoHotWork<B>> w;
  pig::Rng rng(2);
  for (int i = 0; i < 255 * B; ++i) w.set.logits.data[i] = static_cast<float>(rng.uniform(-1, 1));
  for (int i = 0; i < B; ++i) w.set.x.data[i] = static_cast<float>(rng.uniform(-10, 10));
  w.set.ones.map().setOnes();
  const double flops = 4.0 * 4.0 * 255 * B;
  pig::bench::run(state, flops, [&] {
    T::loss(w.set.logits.map(), w.set.x.map(), w.set.loss.map());
    T::loss_backward(w.set.logits.map(), w.set.x.map(), w.set.ones.map(), w.set.dlogits.map());
    T::mean(w.set.logits.map(), w.set.mean.map());
    T::mean_backward(w.set.logits.map(), w.set.ones.map(), w.set.dlogits.map());
    benchmark::DoNotOptimize(w.set.dlogits.data);
  });
}
BENCHMARK(BM_TwoHot<512>)->Unit(benchmark::kMicrosecond);

struct Million {
  using Scalar = float;
  std::array<pig::Tensor<float, 1024, 256>, 4> w;  // 4 x 256K = 1M parameters in 4 tensors
  template <class F>
  void each(F&& f) {
    f("w", w);
  }
};

// One clipped Adam step over 1M parameters: norm pass + update pass.
void BM_AdamStep1M(benchmark::State& state) {
  pig::AdamGroup<Million> opt("bench");
  pig::Bound<Million> p, g;
  pig::Rng rng(3);
  for (std::size_t i = 0; i < g.buffer.size(); ++i) g.buffer.data()[i] = static_cast<float>(rng.uniform(-1, 1));
  // ~2 FLOP for the norm, ~10 for the moments and the update (sqrt, div counted as 1).
  const double flops = 12.0 * static_cast<double>(p.buffer.num_values());
  pig::bench::run(state, flops, [&] {
    opt.step(p, g);
    benchmark::DoNotOptimize(p.buffer.data());
  });
}
BENCHMARK(BM_AdamStep1M)->Unit(benchmark::kMicrosecond);

}  // namespace
