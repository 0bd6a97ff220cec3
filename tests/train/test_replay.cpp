// SPDX-License-Identifier: MIT
// Replay ring: windows stay inside written, time-contiguous slots before and
// after wrap-around; is_first handling; FIFO; bad input; save/restore; no
// allocation in add/sample.

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <sstream>

#include "alloc_counter.hpp"
#include "pig/train/replay.hpp"

namespace test_replay {

namespace {
using Spec = pig::train::ReplaySpec<6, 1, 2, 2>;
using Replay = pig::train::Replay<Spec>;

// Record k carries k in every field, so a window's contents name its slots.
void add_step(Replay& r, int k, bool first = false) {
  std::uint8_t img[6];
  for (auto& x : img) x = static_cast<std::uint8_t>(k % 251);
  const float vec[1] = {3.0f * float(k)};
  const float priv[2] = {float(k), -float(k)};
  const float act[2] = {0.5f * float(k), 0.0f};
  Replay::Step s;
  s.image = img;
  s.vec = vec;
  s.priv = priv;
  s.action = act;
  s.reward = float(k);
  s.cost = float(k % 3);
  s.is_first = first;
  s.is_last = (k % 10) == 9;
  r.add(s);
}

template <int B, int T>
void check_windows(const Replay& r, pig::Rng& rng, int lo, int hi) {
  pig::train::ReplayBatch<Spec, B, T> batch;
  for (int rep = 0; rep < 50; ++rep) {
    r.sample(rng, batch);
    for (int b = 0; b < B; ++b) {
      const int first = int(batch.reward[b]);
      CHECK(first >= lo);
      CHECK(first + T - 1 <= hi);
      CHECK(batch.is_first[b] == 1);
      for (int t = 0; t < T; ++t) {
        const std::size_t i = std::size_t(t) * B + b;
        CHECK(int(batch.reward[i]) == first + t);  // contiguous in time
        CHECK(batch.priv[i * 2 + 1] == -float(first + t));
        CHECK(batch.vec[i] == 3.0f * float(first + t));
        CHECK(batch.action[i * 2] == 0.5f * float(first + t));
        CHECK(int(batch.image[i * 6 + 5]) == (first + t) % 251);
        CHECK(batch.is_last[i] == (((first + t) % 10) == 9 ? 1 : 0));
      }
    }
  }
}
}  // namespace

TEST_CASE("replay: windows only over written slots, before and after wrap") {
  Replay r(37);
  pig::Rng rng(3);
  pig::train::ReplayBatch<Spec, 4, 8> b;
  for (int k = 0; k < 7; ++k) add_step(r, k);
  CHECK(r.windows(8) == 0);
  CHECK_THROWS_WITH_AS(r.sample(rng, b), doctest::Contains("cannot fill a window"), pig::Error);
  add_step(r, 7);
  CHECK(r.windows(8) == 1);
  check_windows<4, 8>(r, rng, 0, 7);
  for (int k = 8; k < 30; ++k) add_step(r, k);
  check_windows<4, 8>(r, rng, 0, 29);
  // Wrap twice: only the newest 37 records remain (FIFO), windows never cross the head.
  for (int k = 30; k < 100; ++k) add_step(r, k);
  CHECK(r.size() == 37);
  CHECK(r.total() == 100);
  check_windows<4, 8>(r, rng, 63, 99);
  check_windows<2, 37>(r, rng, 63, 99);
}

TEST_CASE("replay: is_first inside a window is kept, every window starts with is_first") {
  Replay r(50);
  for (int k = 0; k < 50; ++k) add_step(r, k, k == 20);
  pig::Rng rng(1);
  pig::train::ReplayBatch<Spec, 8, 10> b;
  int seen_inner = 0;
  for (int rep = 0; rep < 200; ++rep) {
    r.sample(rng, b);
    for (int j = 0; j < 8; ++j)
      for (int t = 0; t < 10; ++t) {
        const std::size_t i = std::size_t(t) * 8 + j;
        const int k = int(b.reward[i]);
        const bool expect = t == 0 || k == 20;
        CHECK(b.is_first[i] == (expect ? 1 : 0));
        if (t > 0 && k == 20) ++seen_inner;
      }
  }
  CHECK(seen_inner > 0);
}

TEST_CASE("replay: uniform over windows") {
  Replay r(20);
  for (int k = 0; k < 20; ++k) add_step(r, k);
  pig::Rng rng(9);
  pig::train::ReplayBatch<Spec, 1, 5> b;
  int hist[16] = {};
  const int n = 32000;
  for (int i = 0; i < n; ++i) {
    r.sample(rng, b);
    ++hist[int(b.reward[0])];
  }
  for (int s = 0; s < 16; ++s) CHECK(std::abs(hist[s] / double(n) - 1.0 / 16) < 0.008);
}

TEST_CASE("replay: rejects non-finite input by name") {
  Replay r(4);
  std::uint8_t img[6] = {};
  float vec[1] = {0}, priv[2] = {0, 0}, act[2] = {0, 0};
  Replay::Step s;
  s.image = img;
  s.vec = vec;
  s.priv = priv;
  s.action = act;
  s.reward = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_WITH_AS(r.add(s), doctest::Contains("reward is not finite"), pig::Error);
  s.reward = 0;
  act[1] = std::numeric_limits<float>::infinity();
  CHECK_THROWS_WITH_AS(r.add(s), doctest::Contains("action[1] is not finite"), pig::Error);
  CHECK(r.size() == 0);
}

TEST_CASE("replay: write/read round trip, mismatch and truncation leave it untouched") {
  Replay a(16);
  for (int k = 0; k < 21; ++k) add_step(a, k);
  std::stringstream ss;
  a.write(ss);
  const std::string bytes = ss.str();
  Replay b(16);
  std::istringstream in(bytes);
  b.read(in);
  CHECK(b.size() == 16);
  CHECK(b.total() == 21);
  pig::Rng r1(5), r2(5);
  pig::train::ReplayBatch<Spec, 3, 6> ba, bb;
  a.sample(r1, ba);
  b.sample(r2, bb);
  CHECK(ba.reward == bb.reward);
  CHECK(ba.image == bb.image);
  CHECK(ba.priv == bb.priv);
  CHECK(ba.vec == bb.vec);

  Replay c(8);
  add_step(c, 1000);
  std::istringstream in2(bytes);
  CHECK_THROWS_WITH_AS(c.read(in2), doctest::Contains("capacity differs"), pig::Error);
  std::istringstream in3(bytes.substr(0, bytes.size() - 10));
  Replay d(16);
  add_step(d, 500);
  CHECK_THROWS_WITH_AS(d.read(in3), doctest::Contains("truncated data"), pig::Error);
  CHECK(d.size() == 1);
  CHECK(d.total() == 1);
  std::string bad = bytes;
  bad[0] ^= 0x5a;
  std::istringstream in4(bad);
  CHECK_THROWS_WITH_AS(d.read(in4), doctest::Contains("bad magic"), pig::Error);
}

TEST_CASE("replay: add and sample allocate nothing") {
  Replay r(64);
  pig::Rng rng(2);
  pig::train::ReplayBatch<Spec, 4, 16> b;
  for (int k = 0; k < 20; ++k) add_step(r, k);
  pig::test::AllocScope scope;
  for (int k = 20; k < 200; ++k) {
    add_step(r, k);
    r.sample(rng, b);
  }
  CHECK(scope.count() == 0);
}

}  // namespace test_replay
