// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Rng: the explicit, seeded random source every draw in pig goes through.
///
/// xoshiro256** (Blackman & Vigna) seeded through splitmix64. It is fast, has a
/// 2^256 period, and, unlike std::normal_distribution, its derived draws are
/// defined here, so the same seed gives the same numbers on every standard
/// library. There is no global generator: pass an Rng& to whatever draws.

#include <cmath>
#include <cstdint>

namespace pig {

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 0) { reseed(seed); }

  void reseed(std::uint64_t seed) {
    std::uint64_t x = seed;
    for (auto& s : s_) s = splitmix64(x);
    has_spare_ = false;
  }

  /// A statistically independent generator for a sub-component (for example one
  /// per environment), derived deterministically from this one's next output.
  Rng split() { return Rng(next_u64() ^ 0x9E3779B97F4A7C15ull); }

  std::uint64_t next_u64() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n), n > 0, without modulo bias (Lemire's method).
  std::uint64_t below(std::uint64_t n) {
    std::uint64_t x = next_u64();
    __uint128_t m = static_cast<__uint128_t>(x) * n;
    std::uint64_t l = static_cast<std::uint64_t>(m);
    if (l < n) {
      const std::uint64_t t = (0 - n) % n;
      while (l < t) {
        x = next_u64();
        m = static_cast<__uint128_t>(x) * n;
        l = static_cast<std::uint64_t>(m);
      }
    }
    return static_cast<std::uint64_t>(m >> 64);
  }
  /// Standard normal by the Marsaglia polar method (the spare is kept).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }
  double normal(double mean, double stddev) { return mean + stddev * normal(); }
  /// Index drawn from unnormalised non-negative weights p[0..n) by inverse CDF.
  template <class T>
  int categorical(const T* p, int n) {
    double total = 0;
    for (int i = 0; i < n; ++i) total += static_cast<double>(p[i]);
    double u = uniform() * total;
    for (int i = 0; i < n; ++i) {
      u -= static_cast<double>(p[i]);
      if (u < 0) return i;
    }
    // Rounding can leave u >= 0 after the loop: return the last non-zero entry.
    for (int i = n - 1; i >= 0; --i)
      if (p[i] > 0) return i;
    return n - 1;
  }

  /// Full generator state, for checkpoints (resume continues the same stream).
  struct State {
    std::uint64_t s[4];
    double spare;
    std::uint64_t has_spare;
  };
  State state() const { return {{s_[0], s_[1], s_[2], s_[3]}, spare_, has_spare_ ? 1u : 0u}; }
  void set_state(const State& st) {
    for (int i = 0; i < 4; ++i) s_[i] = st.s[i];
    spare_ = st.spare;
    has_spare_ = st.has_spare != 0;
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static std::uint64_t splitmix64(std::uint64_t& x) {
    std::uint64_t z = (x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }

  std::uint64_t s_[4];
  double spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace pig
