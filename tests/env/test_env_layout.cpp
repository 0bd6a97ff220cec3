// SPDX-License-Identifier: MIT
// Layout sampler (env.md §2.3): keepouts, draw areas, failure, determinism.

#include <doctest/doctest.h>

#include <array>
#include <cmath>

#include "pig/core/rng.hpp"
#include "pig/env/layout.hpp"

namespace test_env_layout {

using namespace pig::env;

TEST_CASE("layout: every pair keeps ko_i + ko_j and every point keeps ko from the edge") {
  const std::array<LayoutItem, 6> items = {LayoutItem{ObjectKind::Robot, 0, 0.4f}, LayoutItem{ObjectKind::Goal, 0, 0.305f},
                                           LayoutItem{ObjectKind::Hazard, 0, 0.18f}, LayoutItem{ObjectKind::Hazard, 1, 0.18f},
                                           LayoutItem{ObjectKind::Hazard, 2, 0.18f}, LayoutItem{ObjectKind::Vase, 0, 0.15f}};
  pig::Rng rng(4);
  Layout<6> L;
  for (int k = 0; k < 2000; ++k) {
    L.sample(rng, 1.0f, items);
    REQUIRE(L.size() == 6);
    for (int i = 0; i < 6; ++i) {
      CHECK(std::abs(L[i].x) <= 1.0f - items[static_cast<std::size_t>(i)].keepout);
      CHECK(std::abs(L[i].y) <= 1.0f - items[static_cast<std::size_t>(i)].keepout);
      for (int j = 0; j < i; ++j)
        CHECK(std::hypot(L[i].x - L[j].x, L[i].y - L[j].y) >= L[i].keepout + L[j].keepout);
    }
  }
}

TEST_CASE("layout: resample redraws one entry against all others - the same seed gives the same layout") {
  const std::array<LayoutItem, 3> items = {LayoutItem{ObjectKind::Robot, 0, 0.4f}, LayoutItem{ObjectKind::Goal, 0, 0.305f},
                                           LayoutItem{ObjectKind::Hazard, 0, 0.18f}};
  pig::Rng a(9), b(9);
  Layout<3> la, lb;
  la.sample(a, 1.5f, items);
  lb.sample(b, 1.5f, items);
  for (int i = 0; i < 3; ++i) {
    CHECK(la[i].x == lb[i].x);
    CHECK(la[i].y == lb[i].y);
  }
  const int goal = la.find(ObjectKind::Goal, 0);
  REQUIRE(goal == 1);
  for (int k = 0; k < 500; ++k) {
    REQUIRE(la.resample(a, 1.5f, goal));
    CHECK(std::hypot(la[goal].x - la[0].x, la[goal].y - la[0].y) >= 0.705f);
    CHECK(std::hypot(la[goal].x - la[2].x, la[goal].y - la[2].y) >= 0.485f);
  }
}

TEST_CASE("layout: an impossible layout throws pig::Error - an impossible respawn returns false") {
  // Keepout 1 in extent 1: the draw area is the single point (0, 0), so the
  // second object can never keep 2 m from the first.
  const std::array<LayoutItem, 2> items = {LayoutItem{ObjectKind::Robot, 0, 1.0f}, LayoutItem{ObjectKind::Goal, 0, 1.0f}};
  pig::Rng rng(1);
  Layout<2> L;
  CHECK_THROWS_WITH_AS(L.sample(rng, 1.0f, items), doctest::Contains("no layout"), pig::Error);
  const std::array<LayoutItem, 2> ok = {LayoutItem{ObjectKind::Robot, 0, 0.5f}, LayoutItem{ObjectKind::Goal, 0, 0.4f}};
  L.sample(rng, 1.0f, ok);
  L[0].x = 0;
  L[0].y = 0;
  L[0].keepout = 1.5f;  // the whole area is now inside the robot's keepout
  CHECK_FALSE(L.resample(rng, 1.0f, 1));
}

}  // namespace test_env_layout
