// SPDX-License-Identifier: MIT
// The privileged world models on Tiny in double: PIGDreamer (align term
// included), PIG −No Rep and Informed-Dreamer, each whole loss against
// central differences on the frozen surrogate (gradients.md §4); every part
// the variant adds receives gradient and the parts it does not have are
// absent; the privileged vector changes the loss only through the parts
// that read it; updates allocate nothing.

#include <doctest/doctest.h>

#include <cmath>
#include <memory>
#include <string>

#include "alloc_counter.hpp"
#include "gradcheck.hpp"
#include "pig/model/privileged_world_model.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/optim/adam.hpp"
#include "pig/train/replay.hpp"

namespace test_pig_world_model {

namespace {

template <class Cfg, int F>
using Vec7 = pig::model::VectorCodec<Cfg, 7, F>;
constexpr int kPriv = 6;
template <class S, class V>
using TinyPWM = pig::model::PrivilegedWorldModel<pig::model::WithScalar<pig::model::Tiny, S>, Vec7, kPriv, V>;
using Spec = pig::train::ReplaySpec<0, 7, kPriv, 2>;

template <class WM>
struct Fixture {
  using S = typename WM::S;
  pig::Bound<typename WM::Params> p;
  pig::Bound<typename WM::Grads> g;
  std::unique_ptr<pig::Bound<typename WM::Work>> w = WM::make_work();
  pig::train::ReplayBatch<Spec, WM::B, WM::T> batch;
  typename WM::LossConfig cfg;
  explicit Fixture(std::uint64_t seed = 11) {
    pig::Rng rng(seed);
    WM::init(p.set, rng);
    for (std::size_t i = 0; i < p.buffer.size(); ++i) p.buffer.data()[i] += S(0.05 * rng.normal());
    for (auto& v : batch.vec) v = float(rng.normal() * 2.0);
    for (auto& v : batch.priv) v = float(rng.normal() * 3.0);
    for (auto& a : batch.action) a = float(rng.uniform(-1, 1));
    for (std::size_t j = 0; j < batch.reward.size(); ++j) {
      batch.reward[j] = float(rng.normal());
      batch.cost[j] = float(rng.below(3));
      batch.is_first[j] = j < std::size_t(WM::B) ? 1 : 0;
      batch.is_terminal[j] = rng.uniform() < 0.2 ? 1 : 0;
    }
    batch.is_first[static_cast<std::size_t>(3 * WM::B + 1)] = 1;
    WM::load(batch, w->set);
  }
};

double abs_sum(const pig::TensorBuffer<double>& b, const std::string& name, bool& found) {
  found = false;
  double s = 0;
  for (const auto& t : b.tensors())
    if (t.name == name) {
      found = true;
      for (int i = 0; i < t.rows * t.cols; ++i) s += std::abs(b.data()[t.offset + i]);
    }
  return s;
}

template <class V>
void check_variant(std::initializer_list<const char*> live, std::initializer_list<const char*> absent) {
  using WM = TinyPWM<double, V>;
  for (double free : {0.0, 1.0}) {
    CAPTURE(free);
    Fixture<WM> fx;
    fx.cfg.kl.free = free;
    fx.cfg.align.free = free;
    fx.cfg.align_scale = 0.7;  // a non-unit scale must reach both the value and the gradient
    pig::Rng rng(5);
    auto& w = fx.w->set;
    const auto m0 = WM::loss(fx.p.set, fx.cfg, rng, w);
    REQUIRE(std::isfinite(m0.loss));
    if constexpr (V::oracle) CHECK(m0.align_kl > 0);
    if constexpr (V::privileged) CHECK(m0.priv_decoder > 0);
    if constexpr (V::decode_priv) CHECK(m0.naive_priv_decoder > 0);
    w.frozen = true;
    const auto m1 = WM::loss(fx.p.set, fx.cfg, rng, w);
    CHECK(m1.loss == doctest::Approx(m0.loss).epsilon(1e-12));  // the surrogate has the real value
    fx.g.buffer.set_zero();
    WM::backward(fx.p.set, fx.cfg, w, fx.g.set);
    auto loss = [&] { return WM::loss(fx.p.set, fx.cfg, rng, w).loss; };
    // eps 1e-5 and an absolute floor of 1e-5 (errors below 1e-9 pass): the loss sums many O(10) terms,
    // so rounding in L(x ± eps) leaves ~1e-9 of noise in each difference quotient.
    std::size_t t_i = 0;
    for (const auto& t : fx.p.buffer.tensors()) {
      const std::size_t n = static_cast<std::size_t>(t.rows * t.cols);
      auto r = pig::test::check_gradient(fx.p.buffer.data() + t.offset, fx.g.buffer.data() + t.offset, n, loss, 1e-5,
                                         5, 100 + t_i++, 1e-5);
      INFO(t.name, " worst ", r.worst_index, " analytic ", r.worst_analytic, " numeric ", r.worst_numeric);
      CHECK(r.max_rel_error < 1e-4);
    }
    for (const char* name : live) {
      bool found = false;
      const double s = abs_sum(fx.g.buffer, name, found);
      INFO(name);
      CHECK(found);
      CHECK(s > 0);
    }
    for (const char* name : absent) {
      bool found = false;
      abs_sum(fx.g.buffer, name, found);
      INFO(name);
      CHECK_FALSE(found);
    }
  }
}

}  // namespace

TEST_CASE("pigdreamer world model: loss gradient matches central differences, align term included") {
  check_variant<pig::model::PigDreamerVariant>(
      {"codec.enc.0.0.w", "codec.dec.1.w", "rssm.obs_stats.w", "rssm.gru.w", "rssm.init", "pcodec.enc.0.0.w",
       "pcodec.dec.1.w", "prssm.obs_stats.w", "prssm.gru.w", "oracle_out.0.w", "oracle_stats.w", "pdec.1.w",
       "reward.1.w", "cost.1.w", "cont.1.w"},
      {});
}

TEST_CASE("pig_norep world model: loss gradient matches central differences, no oracle") {
  check_variant<pig::model::PigNoRepVariant>({"codec.enc.0.0.w", "rssm.obs_stats.w", "prssm.obs_stats.w",
                                              "pcodec.enc.0.0.w", "pdec.1.w", "reward.1.w"},
                                             {"oracle_out.0.w", "oracle_stats.w"});
}

TEST_CASE("informed_dreamer world model: loss gradient matches central differences, decoder reconstructs i") {
  check_variant<pig::model::InformedDreamerVariant>({"codec.enc.0.0.w", "rssm.obs_stats.w", "pdec.1.w", "reward.1.w"},
                                                    {"prssm.gru.w", "pcodec.enc.0.0.w", "oracle_stats.w"});
}

TEST_CASE("pigdreamer world model: the align term pulls the naive posterior toward the oracle") {
  // With the oracle's own gradient removed, only post^- can move: descending
  // the align loss alone must lower KL[oracle‖post^-].
  using WM = TinyPWM<double, pig::model::PigDreamerVariant>;
  Fixture<WM> fx(3);
  fx.cfg.align.free = 0;
  fx.cfg.kl.dyn_scale = fx.cfg.kl.rep_scale = 0;
  fx.cfg.decoder_scale = fx.cfg.reward_scale = fx.cfg.cost_scale = fx.cfg.cont_scale = 0;
  fx.cfg.priv_decoder_scale = 0;
  pig::Rng rng(9);
  auto& w = fx.w->set;
  const double kl0 = WM::loss(fx.p.set, fx.cfg, rng, w).align_kl;
  w.frozen = true;
  double kl = kl0;
  for (int it = 0; it < 30; ++it) {
    WM::loss(fx.p.set, fx.cfg, rng, w);
    fx.g.buffer.set_zero();
    WM::backward(fx.p.set, fx.cfg, w, fx.g.set);
    pig::for_each_tensor(fx.g.set.oracle_out, [](const std::string&, auto& t) { t.map().setZero(); });
    pig::for_each_tensor(fx.g.set.oracle_stats, [](const std::string&, auto& t) { t.map().setZero(); });
    for (std::size_t i = 0; i < fx.p.buffer.size(); ++i) fx.p.buffer.data()[i] -= 0.5 * fx.g.buffer.data()[i];
    kl = WM::loss(fx.p.set, fx.cfg, rng, w).align_kl;
  }
  CHECK(kl < 0.7 * kl0);
}

TEST_CASE("privileged world models: i reaches the loss only through the privileged parts") {
  using WM = TinyPWM<double, pig::model::PigDreamerVariant>;
  Fixture<WM> fx;
  pig::Rng rng(4);
  auto& w = fx.w->set;
  WM::loss(fx.p.set, fx.cfg, rng, w);
  w.frozen = true;
  const auto a = WM::loss(fx.p.set, fx.cfg, rng, w);
  for (int j = 0; j < WM::BT; ++j) w.priv(2, j) += 1.5;
  const auto b = WM::loss(fx.p.set, fx.cfg, rng, w);
  // The naive model's own KL does not read i; the privileged KL, the oracle and the decoders of i do.
  CHECK(b.kl == a.kl);
  CHECK(b.priv_kl != a.priv_kl);
  CHECK(b.align_kl != a.align_kl);
  CHECK(b.priv_decoder != a.priv_decoder);
}

TEST_CASE("pigdreamer world model: overfitting a fixed batch lowers the loss, updates allocate nothing") {
  using WM = TinyPWM<float, pig::model::PigDreamerVariant>;
  Fixture<WM> fx;
  pig::AdamGroup<typename WM::Params> opt("world_model", {1e-3, 0.9, 0.999, 1e-8, 1000.0});
  pig::Rng rng(2);
  auto step = [&] {
    const auto m = WM::loss(fx.p.set, fx.cfg, rng, fx.w->set);
    fx.g.buffer.set_zero();
    WM::backward(fx.p.set, fx.cfg, fx.w->set, fx.g.set);
    opt.step(fx.p.buffer, fx.g.buffer);
    return m;
  };
  const auto first = step();
  pig::test::AllocScope scope;
  pig::model::WorldModelMetrics last;
  for (int i = 0; i < 150; ++i) last = step();
  CHECK(scope.count() == 0);
  CHECK(last.loss < 0.8 * first.loss);
  CHECK(last.priv_decoder < first.priv_decoder);
}

}  // namespace test_pig_world_model
