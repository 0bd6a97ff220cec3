// SPDX-License-Identifier: MIT
// Zero heap allocations in forward + backward of every dense-family layer
// after warm-up, at batch 1 (GEMV paths) and 64 (blocked GEMM), float, at
// the Small preset's sizes (deter 256, GRU input 256, 256-wide heads).

#include <doctest/doctest.h>

#include <memory>
#include <string>

#include "alloc_counter.hpp"
#include "nn_test_util.hpp"
#include "pig/nn/activations.hpp"
#include "pig/nn/dense.hpp"
#include "pig/nn/gru.hpp"
#include "pig/nn/layer_norm.hpp"
#include "pig/nn/mlp.hpp"

namespace test_layer_alloc {

namespace {

template <class L, int B>
struct LayerRig {
  using S = typename L::Scalar;
  pig::Bound<typename L::Params> p;
  pig::Bound<typename L::Grads> g;
  pig::Bound<typename L::template Cache<B>> c;
  pig::Bound<typename L::template Workspace<B>> ws;
  pig::Bound<pig::test::LayerIO<S, L::in_size, L::out_size, B>> io;
  explicit LayerRig(pig::Rng& rng) {
    L::init(p.set, rng);
    pig::test::fill_uniform(io.set.x, rng);
    pig::test::fill_uniform(io.set.r, rng);
  }
  void step() {
    auto& s = io.set;
    L::forward(p.set, s.x.map(), s.y.map(), c.set);
    L::backward(p.set, c.set, ws.set, s.x.map(), s.y.map(), s.r.map(), s.dx.map(), g.set);
    L::backward(p.set, c.set, ws.set, s.x.map(), s.y.map(), s.r.map(), pig::nn::skip, g.set);
    L::backward(p.set, c.set, ws.set, s.x.map(), s.y.map(), s.r.map(), s.dx.map(), pig::nn::skip);
  }
};

template <int D, int I, int B>
struct GruRig {
  using G = pig::nn::Gru<float, D, I>;
  struct IO {
    using Scalar = float;
    pig::Tensor<float, D, B> h, hn, dhn, dh;
    pig::Tensor<float, I, B> x, dx;
    template <class F>
    void each(F&& f) {
      f("h", h);
      f("hn", hn);
      f("dhn", dhn);
      f("dh", dh);
      f("x", x);
      f("dx", dx);
    }
  };
  pig::Bound<typename G::Params> p;
  pig::Bound<typename G::Grads> g;
  pig::Bound<typename G::template Cache<B>> c;
  pig::Bound<typename G::template Workspace<B>> ws;
  pig::Bound<IO> io;
  explicit GruRig(pig::Rng& rng) {
    G::init(p.set, rng);
    pig::test::fill_set(io.set, rng);
  }
  void step() {
    auto& s = io.set;
    G::forward(p.set, s.h.map(), s.x.map(), s.hn.map(), c.set);
    G::backward(p.set, c.set, ws.set, s.h.map(), s.x.map(), s.dhn.map(), s.dh.map(), s.dx.map(), g.set);
    G::backward(p.set, c.set, ws.set, s.h.map(), s.x.map(), s.dhn.map(), s.dh.map(), pig::nn::skip, pig::nn::skip);
  }
};

template <class Rig>
void check_no_alloc(const char* what) {
  pig::Rng rng(61);
  auto rig = std::make_unique<Rig>(rng);
  rig->step();  // warm-up: the per-thread GEMM scratch is allocated here at the latest
  pig::test::AllocScope scope;
  for (int i = 0; i < 5; ++i) rig->step();
  const auto allocs = scope.count();
  INFO(std::string(what));
  CHECK(allocs == 0);
}

}  // namespace

TEST_CASE("dense, layer norm, GRU: forward + backward allocate nothing after warm-up") {
  // Sanitizer builds count operator new only (alloc_counter.hpp); the plain
  // build counts malloc too.
  if (!pig::test::counts_malloc()) MESSAGE("sanitized build: counting operator new only");
  check_no_alloc<LayerRig<pig::nn::Dense<float, 256, 256, true>, 1>>("dense 256x256 batch 1");
  check_no_alloc<LayerRig<pig::nn::Dense<float, 256, 256, false>, 64>>("dense 256x256 batch 64");
  check_no_alloc<LayerRig<pig::nn::Dense<float, 256, 1, true>, 64>>("dense 256->1 batch 64");
  check_no_alloc<LayerRig<pig::nn::LayerNorm<float, 768>, 64>>("layer norm 768 batch 64");
  check_no_alloc<LayerRig<pig::nn::Silu<float, 256>, 64>>("silu");
  check_no_alloc<LayerRig<pig::nn::Tanh<float, 256>, 1>>("tanh");
  check_no_alloc<LayerRig<pig::nn::Sigmoid<float, 256>, 64>>("sigmoid");
  check_no_alloc<LayerRig<pig::nn::MlpHead<float, 512, 255, 256, 256>, 1>>("mlp head batch 1");
  check_no_alloc<LayerRig<pig::nn::MlpHead<float, 512, 255, 256, 256>, 64>>("mlp head batch 64");
  check_no_alloc<GruRig<256, 256, 1>>("gru 256/256 batch 1");
  check_no_alloc<GruRig<256, 256, 64>>("gru 256/256 batch 64");
}

}  // namespace test_layer_alloc
