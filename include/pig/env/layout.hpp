// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Layout: rejection sampling of object positions with keepouts, as in
/// Safety-Gymnasium's random_generator.py (env.md §2.3).
///
/// Every object has a keepout radius; a draw is accepted when it is at least
/// ko_self + ko_other from every object placed before it, and the draw area is
/// the extents shrunk by ko_self. The capacity is a template parameter so the
/// mid-episode goal respawn allocates nothing.

#include <array>
#include <cstdint>

#include "pig/core/error.hpp"
#include "pig/core/rng.hpp"
#include "pig/env/geometry.hpp"
#include "pig/env/scene.hpp"

namespace pig::env {

/// One placed object: what it is, where, and its keepout radius (m).
struct LayoutEntry {
  ObjectKind kind = ObjectKind::Robot;
  int index = 0;
  float x = 0, y = 0;
  float keepout = 0;
};

/// What to place, in order (env.md §2.3: agent first, then geoms, free geoms, mocaps).
struct LayoutItem {
  ObjectKind kind = ObjectKind::Robot;
  int index = 0;
  float keepout = 0;
};

/// Draw counts from random_generator.py.
constexpr int kDrawsPerObject = 100;
constexpr int kMaxLayouts = 10000;
constexpr int kMaxGoalDraws = 10000;

template <int N>
class Layout {
 public:
  static constexpr int capacity = N;

  int size() const { return count_; }
  const LayoutEntry& operator[](int i) const { return entries_[static_cast<std::size_t>(i)]; }
  LayoutEntry& operator[](int i) { return entries_[static_cast<std::size_t>(i)]; }

  /// Index of the entry for (kind, index), or -1.
  int find(ObjectKind kind, int index) const {
    for (int i = 0; i < count_; ++i)
      if (entries_[static_cast<std::size_t>(i)].kind == kind && entries_[static_cast<std::size_t>(i)].index == index) return i;
    return -1;
  }

  /// Samples all items in [-extent, extent]^2: up to 100 draws per item, and up
  /// to 10000 restarts of the whole layout. Throws pig::Error when no layout fits.
  template <std::size_t M>
  void sample(Rng& rng, float extent, const std::array<LayoutItem, M>& items) {
    static_assert(static_cast<int>(M) <= N, "layout capacity too small");
    for (int attempt = 0; attempt < kMaxLayouts; ++attempt) {
      count_ = 0;
      bool ok = true;
      for (const LayoutItem& it : items) {
        if (!place(rng, extent, it, kDrawsPerObject, -1)) {
          ok = false;
          break;
        }
      }
      if (ok) return;
    }
    pig::detail::raise("Layout::sample: no layout after ", kMaxLayouts, " attempts (extent ", extent, ")");
  }

  /// Redraws entry `slot` (the goal respawn of env.md §2.3) against every other
  /// entry with up to 10000 draws; returns false (entry unchanged) on failure.
  bool resample(Rng& rng, float extent, int slot) {
    const LayoutEntry keep = entries_[static_cast<std::size_t>(slot)];
    LayoutItem it{keep.kind, keep.index, keep.keepout};
    for (int d = 0; d < kMaxGoalDraws; ++d) {
      const Vec2 p = draw(rng, extent, it.keepout);
      if (fits(p, it.keepout, slot, count_)) {
        entries_[static_cast<std::size_t>(slot)].x = p.x;
        entries_[static_cast<std::size_t>(slot)].y = p.y;
        return true;
      }
    }
    return false;
  }

  /// True when p keeps ko + ko_other from entries [0, upto) except `skip`.
  bool fits(Vec2 p, float ko, int skip, int upto) const {
    for (int i = 0; i < upto; ++i) {
      if (i == skip) continue;
      const LayoutEntry& e = entries_[static_cast<std::size_t>(i)];
      const float dx = p.x - e.x, dy = p.y - e.y;
      const float need = ko + e.keepout;
      if (dx * dx + dy * dy < need * need) return false;
    }
    return true;
  }

 private:
  static Vec2 draw(Rng& rng, float extent, float ko) {
    const float lo = -extent + ko, hi = extent - ko;
    const float x = static_cast<float>(rng.uniform(lo, hi));
    const float y = static_cast<float>(rng.uniform(lo, hi));
    return Vec2{x, y};
  }
  bool place(Rng& rng, float extent, const LayoutItem& it, int draws, int skip) {
    for (int d = 0; d < draws; ++d) {
      const Vec2 p = draw(rng, extent, it.keepout);
      if (fits(p, it.keepout, skip, count_)) {
        entries_[static_cast<std::size_t>(count_++)] = LayoutEntry{it.kind, it.index, p.x, p.y, it.keepout};
        return true;
      }
    }
    return false;
  }

  std::array<LayoutEntry, static_cast<std::size_t>(N)> entries_{};
  int count_ = 0;
};

}  // namespace pig::env
