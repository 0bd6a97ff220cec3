// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Ema: an exponential-moving-average copy of a parameter set, the slow critic
/// (SD `SlowUpdater`, algo.md §3): the first update copies, every later one
///
///     slow <- f * fast + (1 - f) * slow,   f = slow_critic_fraction = 0.02
///
/// is applied after each critic step. One pass over flat memory, no allocation.

#include <cstddef>
#include <cstdint>

#include "pig/core/error.hpp"
#include "pig/core/tensor_set.hpp"

namespace pig {

/// slow <- mix * fast + (1 - mix) * slow over two buffers of the same layout.
template <class S>
void ema_update(TensorBuffer<S>& slow, const TensorBuffer<S>& fast, double mix) {
  PIG_CHECK(slow.size() == fast.size(), "ema_update: layouts differ (", slow.size(), " vs ", fast.size(), " scalars)");
  const S f = static_cast<S>(mix);
  const S keep = static_cast<S>(1.0 - mix);
  S* s = slow.data();
  const S* x = fast.data();
  for (std::size_t i = 0; i < slow.size(); ++i) s[i] = f * x[i] + keep * s[i];
}

/// Slow copy of the tensor set `Set`.
template <class Set, class S = typename Set::Scalar>
class Ema {
 public:
  /// fraction: weight of the fast parameters per update (SD 0.02).
  explicit Ema(double fraction = 0.02) : fraction_(fraction) {
    PIG_CHECK(fraction > 0 && fraction <= 1, "Ema: fraction must be in (0, 1], got ", fraction);
  }

  /// First call: slow = fast. Afterwards: slow = f fast + (1 - f) slow.
  void update(const Bound<Set, S>& fast) { update(fast.buffer); }
  /// Same, from a raw buffer of the set's layout (checked by size).
  void update(const TensorBuffer<S>& fast) {
    if (updates_ == 0)
      slow_.buffer.copy_from(fast);
    else
      ema_update(slow_.buffer, fast, fraction_);
    ++updates_;
  }

  /// The slow parameters (read by the slow-critic regulariser).
  Bound<Set, S>& slow() { return slow_; }
  const Bound<Set, S>& slow() const { return slow_; }
  double fraction() const { return fraction_; }
  /// Updates so far (0 = the next update copies); a reference so checkpoints can restore it.
  std::int64_t& updates() { return updates_; }
  std::int64_t updates() const { return updates_; }

 private:
  double fraction_;
  Bound<Set, S> slow_;
  std::int64_t updates_ = 0;
};

}  // namespace pig
