// SPDX-License-Identifier: MIT
// World model from pixels on Tiny (16x16x3 images, CNN depth 4): the whole loss
// against central differences in double, and no allocation per update.

#include <doctest/doctest.h>

#include <memory>

#include "alloc_counter.hpp"
#include "gradcheck.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/model/world_model.hpp"
#include "pig/optim/adam.hpp"
#include "pig/train/replay.hpp"

namespace test_world_model_image {

namespace {
template <class S>
using Cfg = pig::model::WithScalar<pig::model::Tiny, S>;
template <class S>
using WM = pig::model::WorldModel<Cfg<S>, pig::model::ImageCodec>;
constexpr int kFrame = 16 * 16 * 3;
using Spec = pig::train::ReplaySpec<kFrame, 0, 0, 2>;

template <class M>
struct Setup {
  using S = typename M::S;
  pig::Bound<typename M::Params> p;
  pig::Bound<typename M::Grads> g;
  std::unique_ptr<pig::Bound<typename M::Work>> w = M::make_work();
  pig::train::ReplayBatch<Spec, M::B, M::T> batch;
  typename M::LossConfig cfg;
  pig::Rng rng{4};
  Setup() {
    M::init(p.set, rng);
    for (std::size_t i = 0; i < p.buffer.size(); ++i) p.buffer.data()[i] += S(0.05 * rng.normal());
    // Smooth-ish frames: a gradient plus noise, so the decoder has structure to learn.
    for (std::size_t i = 0; i < batch.image.size(); ++i)
      batch.image[i] = static_cast<std::uint8_t>((i * 7) % 200 + rng.below(50));
    for (auto& a : batch.action) a = float(rng.uniform(-1, 1));
    for (std::size_t j = 0; j < batch.reward.size(); ++j) {
      batch.reward[j] = float(rng.normal());
      batch.cost[j] = float(rng.below(2));
      batch.is_first[j] = j < std::size_t(M::B);
    }
    M::load(batch, w->set);
  }
};
}  // namespace

TEST_CASE("image world model: loss gradient matches central differences (frozen ST draws)") {
  using M = WM<double>;
  Setup<M> s;
  s.cfg.kl.free = 0.0;  // every KL path carries gradient
  const auto m0 = M::loss(s.p.set, s.cfg, s.rng, s.w->set);
  CHECK(m0.decoder > 0);
  s.w->set.frozen = true;
  s.g.buffer.set_zero();
  M::loss(s.p.set, s.cfg, s.rng, s.w->set);
  M::backward(s.p.set, s.cfg, s.w->set, s.g.set);
  auto loss = [&] { return M::loss(s.p.set, s.cfg, s.rng, s.w->set).loss; };
  std::size_t i = 0;
  for (const auto& t : s.p.buffer.tensors()) {
    const std::size_t n = static_cast<std::size_t>(t.rows * t.cols);
    // The loss is a sum over 768 pixels (tens of units): central differences
    // resolve gradients to about 1e-9 absolute, hence the 1e-5 floor.
    auto r = pig::test::check_gradient(s.p.buffer.data() + t.offset, s.g.buffer.data() + t.offset, n, loss, 1e-5, 4,
                                       300 + i++, 1e-5);
    INFO(t.name, " analytic ", r.worst_analytic, " numeric ", r.worst_numeric);
    CHECK(r.max_rel_error < 1e-4);
  }
}

TEST_CASE("image world model: float updates lower the loss and allocate nothing") {
  using M = WM<float>;
  Setup<M> s;
  pig::AdamConfig ac;
  ac.lr = 1e-3;
  pig::AdamGroup<typename M::Params> adam("world_model", ac);
  auto step = [&] {
    s.g.buffer.set_zero();
    const auto m = M::loss(s.p.set, s.cfg, s.rng, s.w->set);
    M::backward(s.p.set, s.cfg, s.w->set, s.g.set);
    adam.step(s.p.buffer, s.g.buffer);
    return m.loss;
  };
  const double first = step();
  step();
  pig::test::AllocScope scope;
  double last = first;
  for (int k = 0; k < 100; ++k) last = step();
  CHECK(scope.count() == 0);
  CHECK(last < 0.7 * first);
}

}  // namespace test_world_model_image
