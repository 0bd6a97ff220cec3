// SPDX-License-Identifier: MIT
// World model on the Tiny preset (vector observations): the whole loss against
// central differences in double (straight-through draws frozen, gradients.md
// §4), free bits on both sides, is_first resets, the loss falls when
// overfitting a fixed batch, and no allocation per update.

#include <doctest/doctest.h>

#include <memory>

#include "alloc_counter.hpp"
#include "gradcheck.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/model/world_model.hpp"
#include "pig/optim/adam.hpp"
#include "pig/train/replay.hpp"

namespace test_world_model {

namespace {

template <class Cfg, int F>
using Vec7 = pig::model::VectorCodec<Cfg, 7, F>;

template <class S>
using TinyWM = pig::model::WorldModel<pig::model::WithScalar<pig::model::Tiny, S>, Vec7>;
using Spec = pig::train::ReplaySpec<0, 7, 0, 2>;

template <class WM>
using Batch = pig::train::ReplayBatch<Spec, WM::B, WM::T>;

template <class WM>
void fill_batch(Batch<WM>& b, pig::Rng& rng) {
  for (auto& v : b.vec) v = float(rng.normal() * 2.0);
  for (auto& a : b.action) a = float(rng.uniform(-1, 1));
  for (std::size_t j = 0; j < b.reward.size(); ++j) {
    b.reward[j] = float(rng.normal());
    b.cost[j] = float(rng.below(3));  // 0, 1, 2: exercises the ×10 weight
    b.is_first[j] = 0;
    b.is_last[j] = 0;
    b.is_terminal[j] = rng.uniform() < 0.2 ? 1 : 0;
  }
  for (int bb = 0; bb < WM::B; ++bb) b.is_first[static_cast<std::size_t>(bb)] = 1;
  b.is_first[static_cast<std::size_t>(3 * WM::B + 1)] = 1;  // a reset inside a sequence
}

template <class WM>
struct Fixture {
  using S = typename WM::S;
  pig::Bound<typename WM::Params> p;
  pig::Bound<typename WM::Grads> g;
  std::unique_ptr<pig::Bound<typename WM::Work>> w = WM::make_work();
  Batch<WM> batch;
  typename WM::LossConfig cfg;
  Fixture() {
    pig::Rng rng(11);
    WM::init(p.set, rng);
    // Give the zero-initialised reward output weights some value so their
    // gradient paths are exercised away from the symmetric start.
    for (std::size_t i = 0; i < p.buffer.size(); ++i) p.buffer.data()[i] += S(0.05 * rng.normal());
    fill_batch<WM>(batch, rng);
    WM::load(batch, w->set);
  }
};

}  // namespace

TEST_CASE("world model: loss gradient matches central differences (frozen ST draws)") {
  using WM = TinyWM<double>;
  for (double free : {0.0, 1.0}) {
    CAPTURE(free);
    Fixture<WM> fx;
    fx.cfg.kl.free = free;
    pig::Rng rng(5);
    auto& w = fx.w->set;
    const auto m0 = WM::loss(fx.p.set, fx.cfg, rng, w);
    CHECK(std::isfinite(m0.loss));
    if (free == 1.0) CHECK(m0.kl < 1.0);  // Tiny at init: KL below the free bits, no KL gradient
    w.frozen = true;
    fx.g.buffer.set_zero();
    WM::loss(fx.p.set, fx.cfg, rng, w);
    WM::backward(fx.p.set, fx.cfg, w, fx.g.set);
    auto loss = [&] { return WM::loss(fx.p.set, fx.cfg, rng, w).loss; };
    // Check every named tensor group: a random subset of entries in each.
    std::size_t t_i = 0;
    for (const auto& t : fx.p.buffer.tensors()) {
      const std::size_t n = static_cast<std::size_t>(t.rows * t.cols);
      auto r = pig::test::check_gradient(fx.p.buffer.data() + t.offset, fx.g.buffer.data() + t.offset, n, loss, 1e-6,
                                         6, 100 + t_i++, 1e-7);
      INFO(t.name, " worst ", r.worst_index, " analytic ", r.worst_analytic, " numeric ", r.worst_numeric);
      CHECK(r.max_rel_error < 1e-4);
    }
    // The whole gradient is not dead: the posterior, prior, GRU, encoder and every head get signal.
    for (const char* name : {"rssm.obs_stats.w", "rssm.gru.w", "rssm.img_in.0.w", "codec.enc.0.0.w",
                             "reward.1.w", "cost.1.w", "cont.1.w", "codec.dec.1.w", "rssm.init"}) {
      bool found = false;
      for (const auto& t : fx.g.buffer.tensors())
        if (t.name == name) {
          found = true;
          double s = 0;
          for (int i = 0; i < t.rows * t.cols; ++i) s += std::abs(fx.g.buffer.data()[t.offset + i]);
          INFO(name);
          CHECK(s > 0);
        }
      INFO(name);
      CHECK(found);
    }
    if (free == 0.0) {
      // With free bits off the prior (img_stats) learns from the dyn term.
      for (const auto& t : fx.g.buffer.tensors())
        if (t.name == "rssm.img_stats.w") {
          double s = 0;
          for (int i = 0; i < t.rows * t.cols; ++i) s += std::abs(fx.g.buffer.data()[t.offset + i]);
          CHECK(s > 0);
        }
    }
  }
}

TEST_CASE("world model: is_first resets to the learned initial state") {
  using WM = TinyWM<double>;
  Fixture<WM> fx;
  pig::Rng rng(1);
  WM::loss(fx.p.set, fx.cfg, rng, fx.w->set);
  auto& w = fx.w->set;
  // Column 1 resets at t = 3: its h_3 equals h_0 of any sequence (h0, z0, a = 0).
  for (int i = 0; i < WM::D; ++i) {
    CHECK(w.seq.hprev[3](i, 1) == w.seq.init.h0(i, 0));
    CHECK(w.seq.img[3].h(i, 1) == w.seq.img[0].h(i, 0));
  }
  for (int k = 0; k < WM::A; ++k) CHECK(w.act_prev(k, 3 * WM::B + 1) == 0.0);
  // Column 0 does not reset: its h_3 differs.
  CHECK(w.seq.img[3].h.map().col(0) != w.seq.img[0].h.map().col(0));
}

TEST_CASE("world model: overfitting a fixed batch lowers the loss and updates allocate nothing") {
  using WM = TinyWM<float>;
  Fixture<WM> fx;
  pig::AdamConfig ac;
  ac.lr = 3e-3;
  ac.eps = 1e-8;
  ac.clip = 1000;
  pig::AdamGroup<typename WM::Params> adam("world_model", ac);
  pig::Rng rng(3);
  auto step = [&] {
    fx.g.buffer.set_zero();
    const auto m = WM::loss(fx.p.set, fx.cfg, rng, fx.w->set);
    WM::backward(fx.p.set, fx.cfg, fx.w->set, fx.g.set);
    adam.step(fx.p.buffer, fx.g.buffer);
    return m.loss;
  };
  const double first = step();
  double last = first;
  for (int i = 0; i < 5; ++i) last = step();
  pig::test::AllocScope scope;
  for (int i = 0; i < 200; ++i) last = step();
  CHECK(scope.count() == 0);
  CHECK(last < 0.6 * first);
}

}  // namespace test_world_model
