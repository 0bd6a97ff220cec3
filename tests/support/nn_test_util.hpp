// SPDX-License-Identifier: MIT
#pragma once
// Helpers shared by the nn tests: random fills, the IO tensor set of a
// single-input layer, and a finite-difference check of a whole layer
// (input and parameter gradients of L = sum(R * y) for a random R).

#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "gradcheck.hpp"
#include "pig/pig.hpp"
#include "pig/nn/layer.hpp"

namespace pig::test {

template <class S>
void fill_uniform(S* p, std::size_t n, pig::Rng& rng, double lo = -1, double hi = 1) {
  for (std::size_t i = 0; i < n; ++i) p[i] = static_cast<S>(rng.uniform(lo, hi));
}
template <class S, int R, int C>
void fill_uniform(pig::Tensor<S, R, C>& t, pig::Rng& rng, double lo = -1, double hi = 1) {
  fill_uniform(t.data, static_cast<std::size_t>(t.size), rng, lo, hi);
}
/// Every tensor of a bound set, uniform in [lo, hi) (padding stays 0).
template <class Set>
void fill_set(Set& set, pig::Rng& rng, double lo = -1, double hi = 1) {
  pig::for_each_tensor(set, [&](const std::string&, auto& t) { fill_uniform(t, rng, lo, hi); });
}

/// Copies every tensor of `src` into the same-named tensor of `dst`, casting
/// the scalar (float and double buffers pad differently, so their flat
/// buffers do not line up).
template <class Src, class Dst>
void copy_cast(Src& src, Dst& dst) {
  std::vector<std::pair<const void*, int>> from;
  pig::for_each_tensor(src, [&](const std::string&, auto& t) { from.emplace_back(t.data, t.size); });
  std::size_t k = 0;
  pig::for_each_tensor(dst, [&](const std::string&, auto& t) {
    REQUIRE(k < from.size());
    REQUIRE(from[k].second == t.size);
    using SrcScalar = typename Src::Scalar;
    const auto* p = static_cast<const SrcScalar*>(from[k].first);
    for (int i = 0; i < t.size; ++i) t.data[i] = static_cast<std::remove_reference_t<decltype(t.data[0])>>(p[i]);
    ++k;
  });
  REQUIRE(k == from.size());
}

/// Input, output, loss weights and input gradient of one layer call.
template <class S, int In, int Out, int B>
struct LayerIO {
  using Scalar = S;
  pig::Tensor<S, In, B> x, dx;
  pig::Tensor<S, Out, B> y, r;
  template <class F>
  void each(F&& f) {
    f("x", x);
    f("dx", dx);
    f("y", y);
    f("r", r);
  }
};

template <class S, int R, int C>
double dot(const pig::Tensor<S, R, C>& a, const pig::Tensor<S, R, C>& b) {
  double s = 0;
  for (int i = 0; i < a.size; ++i) s += static_cast<double>(a.data[i]) * static_cast<double>(b.data[i]);
  return s;
}

struct LayerCheck {
  GradCheckResult input, params;
};

/// Central differences on L = sum(R * L(x)) for layer L at batch B (double).
/// `setup` may overwrite the freshly initialised parameters. Also checks that
/// a second backward call doubles dx and the gradients (the += contract).
template <class L, int B, class Setup>
LayerCheck check_layer(std::uint64_t seed, Setup&& setup) {
  using S = typename L::Scalar;
  pig::Rng rng(seed);
  auto p = std::make_unique<pig::Bound<typename L::Params>>();
  auto g = std::make_unique<pig::Bound<typename L::Grads>>();
  auto io = std::make_unique<pig::Bound<LayerIO<S, L::in_size, L::out_size, B>>>();
  auto c = std::make_unique<pig::Bound<typename L::template Cache<B>>>();
  auto ws = std::make_unique<pig::Bound<typename L::template Workspace<B>>>();
  L::init(p->set, rng);
  setup(p->set, rng);
  fill_uniform(io->set.x, rng, -2, 2);
  fill_uniform(io->set.r, rng);
  auto& s = io->set;
  L::forward(p->set, s.x.map(), s.y.map(), c->set);
  L::backward(p->set, c->set, ws->set, s.x.map(), s.y.map(), s.r.map(), s.dx.map(), g->set);
  auto loss = [&] {
    L::forward(p->set, s.x.map(), s.y.map(), c->set);
    return dot(s.r, s.y);
  };
  LayerCheck out;
  out.input = check_gradient(s.x.data, s.dx.data, static_cast<std::size_t>(s.x.size), loss);
  out.params = check_gradient(p->buffer.data(), g->buffer.data(), p->buffer.size(), loss);
  // Accumulation: a second identical backward adds the same amounts again.
  L::forward(p->set, s.x.map(), s.y.map(), c->set);
  std::unique_ptr<S[]> dx1(new S[s.dx.size]);
  std::unique_ptr<S[]> g1(new S[g->buffer.size() + 1]);
  for (int i = 0; i < s.dx.size; ++i) dx1[i] = s.dx.data[i];
  for (std::size_t i = 0; i < g->buffer.size(); ++i) g1[i] = g->buffer.data()[i];
  L::backward(p->set, c->set, ws->set, s.x.map(), s.y.map(), s.r.map(), s.dx.map(), g->set);
  double worst = 0;
  for (int i = 0; i < s.dx.size; ++i) worst = std::max(worst, std::abs(double(s.dx.data[i]) - 2.0 * double(dx1[i])));
  for (std::size_t i = 0; i < g->buffer.size(); ++i)
    worst = std::max(worst, std::abs(double(g->buffer.data()[i]) - 2.0 * double(g1[i])));
  CHECK(worst < 1e-10);
  return out;
}

template <class L, int B>
LayerCheck check_layer(std::uint64_t seed) {
  return check_layer<L, B>(seed, [](auto&, pig::Rng&) {});
}

}  // namespace pig::test
