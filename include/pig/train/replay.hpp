// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Replay: a fixed-capacity ring of transitions with uniform sampling of
/// length-T windows (algo.md §5, DreamerV3 `replay/generic.py`).
///
/// One record per policy step t holds what the agent saw on arriving at t and
/// what it did there: the image o_t (uint8, HWC) and/or a vector observation
/// (lidar, IMU) for vector-observation agents, the privileged vector i_t, the
/// reward r_t and cost c_t received on arriving, is_first/is_last/is_terminal,
/// and the action a_t chosen at o_t. The world model's obs_step at t uses
/// a_{t−1}, which is the previous record's action inside a window.
///
/// Windows may cross episode boundaries (is_first inside a window resets the
/// RSSM); the first step of every sampled window is marked is_first, as the
/// reference does, so each sequence starts from the initial state. Windows are
/// drawn only over written slots, contiguous in time: never across the write
/// head of a full ring, never into slots not yet written.
///
/// All memory is allocated in the constructor (memory_bytes() says how much);
/// add() and sample() allocate nothing.

#include <cmath>
#include <cstdint>
#include <cstring>
#include <istream>
#include <ostream>
#include <vector>

#include "pig/core/error.hpp"
#include "pig/core/rng.hpp"

namespace pig::train {

/// Sizes of one record, at compile time.
template <int ImageBytes, int VecSize, int PrivSize, int ActionSize>
struct ReplaySpec {
  static_assert(ImageBytes >= 0 && VecSize >= 0 && PrivSize >= 0 && ActionSize > 0,
                "ReplaySpec: sizes must be non-negative and the action non-empty.");
  static constexpr int image_bytes = ImageBytes;
  static constexpr int vec_size = VecSize;
  static constexpr int priv_size = PrivSize;
  static constexpr int action_size = ActionSize;
};

/// One sampled batch of B windows of T steps, time-major: entry (t, b) of a
/// per-step field sits at index t * B + b, so step t of the whole batch is
/// contiguous (a batch in columns for the models).
template <class Spec, int B, int T>
struct ReplayBatch {
  using spec = Spec;
  static constexpr int batch = B, length = T;
  std::vector<std::uint8_t> image;  ///< (T, B, image_bytes)
  std::vector<float> vec;           ///< (T, B, vec_size)
  std::vector<float> priv;          ///< (T, B, priv_size)
  std::vector<float> action;        ///< (T, B, action_size): a_t chosen at o_t
  std::vector<float> reward, cost;  ///< (T, B)
  std::vector<std::uint8_t> is_first, is_last, is_terminal;  ///< (T, B)
  ReplayBatch()
      : image(static_cast<std::size_t>(T) * B * Spec::image_bytes),
        vec(static_cast<std::size_t>(T) * B * Spec::vec_size),
        priv(static_cast<std::size_t>(T) * B * Spec::priv_size),
        action(static_cast<std::size_t>(T) * B * Spec::action_size),
        reward(static_cast<std::size_t>(T) * B),
        cost(static_cast<std::size_t>(T) * B),
        is_first(static_cast<std::size_t>(T) * B),
        is_last(static_cast<std::size_t>(T) * B),
        is_terminal(static_cast<std::size_t>(T) * B) {}
};

template <class Spec>
class Replay {
 public:
  static constexpr int kImage = Spec::image_bytes, kVec = Spec::vec_size, kPriv = Spec::priv_size, kAction = Spec::action_size;

  /// One transition as the driver hands it over (pointers into caller buffers).
  struct Step {
    const std::uint8_t* image = nullptr;  ///< kImage bytes
    const float* vec = nullptr;           ///< kVec values
    const float* priv = nullptr;          ///< kPriv values
    const float* action = nullptr;        ///< kAction values
    float reward = 0, cost = 0;
    bool is_first = false, is_last = false, is_terminal = false;
  };

  explicit Replay(std::size_t capacity)
      : cap_(capacity),
        image_(capacity * kImage),
        vec_(capacity * kVec),
        priv_(capacity * kPriv),
        action_(capacity * kAction),
        reward_(capacity),
        cost_(capacity),
        flags_(capacity) {
    PIG_CHECK(capacity >= 1, "Replay: capacity must be at least 1");
  }

  std::size_t capacity() const { return cap_; }
  /// Records held (at most capacity).
  std::size_t size() const { return size_; }
  /// Records ever added.
  std::uint64_t total() const { return total_; }
  std::size_t memory_bytes() const {
    return image_.size() + (vec_.size() + priv_.size() + action_.size() + reward_.size() + cost_.size()) * sizeof(float) +
           flags_.size();
  }

  /// Appends a record, overwriting the oldest when full (FIFO). Rejects
  /// non-finite rewards, costs, actions or privileged values by name.
  void add(const Step& s) {
    PIG_CHECK(std::isfinite(s.reward), "Replay::add: reward is not finite (", s.reward, ")");
    PIG_CHECK(std::isfinite(s.cost), "Replay::add: cost is not finite (", s.cost, ")");
    for (int i = 0; i < kAction; ++i)
      PIG_CHECK(std::isfinite(s.action[i]), "Replay::add: action[", i, "] is not finite");
    for (int i = 0; i < kVec; ++i) PIG_CHECK(std::isfinite(s.vec[i]), "Replay::add: vec[", i, "] is not finite");
    for (int i = 0; i < kPriv; ++i)
      PIG_CHECK(std::isfinite(s.priv[i]), "Replay::add: privileged[", i, "] is not finite");
    const std::size_t i = head_;
    if (kImage > 0) std::memcpy(&image_[i * kImage], s.image, kImage);
    if (kVec > 0) std::memcpy(&vec_[i * kVec], s.vec, kVec * sizeof(float));
    if (kPriv > 0) std::memcpy(&priv_[i * kPriv], s.priv, kPriv * sizeof(float));
    std::memcpy(&action_[i * kAction], s.action, kAction * sizeof(float));
    reward_[i] = s.reward;
    cost_[i] = s.cost;
    flags_[i] = static_cast<std::uint8_t>((s.is_first ? 1 : 0) | (s.is_last ? 2 : 0) | (s.is_terminal ? 4 : 0));
    head_ = (head_ + 1) % cap_;
    if (size_ < cap_) ++size_;
    ++total_;
  }

  /// Number of distinct length-T windows that can be sampled now.
  std::size_t windows(int T) const {
    return size_ >= static_cast<std::size_t>(T) ? size_ - static_cast<std::size_t>(T) + 1 : 0;
  }

  /// Fills `out` with B windows drawn uniformly with replacement.
  template <int B, int T>
  void sample(Rng& rng, ReplayBatch<Spec, B, T>& out) const {
    const std::size_t n = windows(T);
    PIG_CHECK(n > 0, "Replay::sample: ", size_, " records cannot fill a window of ", T, " steps");
    // Oldest record's slot: 0 until the ring wraps, then the write head.
    const std::size_t oldest = size_ < cap_ ? 0 : head_;
    for (int b = 0; b < B; ++b) {
      const std::size_t start = oldest + static_cast<std::size_t>(rng.below(n));
      for (int t = 0; t < T; ++t) {
        const std::size_t src = (start + static_cast<std::size_t>(t)) % cap_;
        const std::size_t dst = static_cast<std::size_t>(t) * B + static_cast<std::size_t>(b);
        if (kImage > 0) std::memcpy(&out.image[dst * kImage], &image_[src * kImage], kImage);
        if (kVec > 0) std::memcpy(&out.vec[dst * kVec], &vec_[src * kVec], kVec * sizeof(float));
        if (kPriv > 0) std::memcpy(&out.priv[dst * kPriv], &priv_[src * kPriv], kPriv * sizeof(float));
        std::memcpy(&out.action[dst * kAction], &action_[src * kAction], kAction * sizeof(float));
        out.reward[dst] = reward_[src];
        out.cost[dst] = cost_[src];
        out.is_first[dst] = static_cast<std::uint8_t>(t == 0 || (flags_[src] & 1));
        out.is_last[dst] = static_cast<std::uint8_t>((flags_[src] & 2) != 0);
        out.is_terminal[dst] = static_cast<std::uint8_t>((flags_[src] & 4) != 0);
      }
    }
  }

  /// Serialises the whole ring (for checkpoints, so a resumed run continues
  /// with the same data). Layout: header then raw arrays.
  void write(std::ostream& os) const {
    const std::uint64_t hdr[8] = {kMagic, static_cast<std::uint64_t>(kImage), static_cast<std::uint64_t>(kVec),
                                  static_cast<std::uint64_t>(kPriv), static_cast<std::uint64_t>(kAction),
                                  cap_, size_, head_};
    os.write(reinterpret_cast<const char*>(hdr), sizeof(hdr));
    os.write(reinterpret_cast<const char*>(&total_), sizeof(total_));
    put(os, image_);
    put(os, vec_);
    put(os, priv_);
    put(os, action_);
    put(os, reward_);
    put(os, cost_);
    put(os, flags_);
    PIG_CHECK(os.good(), "Replay::write: stream error");
  }

  /// Restores a ring written by write(). The layout must match this Replay's
  /// record sizes and capacity; on any mismatch or short read this object is
  /// left unchanged and pig::Error names the problem.
  void read(std::istream& is) {
    std::uint64_t hdr[8];
    is.read(reinterpret_cast<char*>(hdr), sizeof(hdr));
    PIG_CHECK(is.good(), "Replay::read: truncated header");
    PIG_CHECK(hdr[0] == kMagic, "Replay::read: not a replay block (bad magic)");
    PIG_CHECK(hdr[1] == kImage && hdr[2] == kVec && hdr[3] == kPriv && hdr[4] == kAction,
              "Replay::read: record sizes differ (image ", hdr[1], " vec ", hdr[2], " priv ", hdr[3], " action ",
              hdr[4], " vs ", kImage, " ", kVec, " ", kPriv, " ", kAction, ")");
    PIG_CHECK(hdr[5] == cap_, "Replay::read: capacity differs (", hdr[5], " vs ", cap_, ")");
    PIG_CHECK(hdr[6] <= cap_ && hdr[7] < cap_, "Replay::read: corrupt size/head");
    std::uint64_t total = 0;
    is.read(reinterpret_cast<char*>(&total), sizeof(total));
    // Read into fresh arrays first so a short read leaves *this untouched.
    std::vector<std::uint8_t> image(image_.size()), flags(flags_.size());
    std::vector<float> vec(vec_.size()), priv(priv_.size()), action(action_.size()), reward(reward_.size()), cost(cost_.size());
    get(is, image);
    get(is, vec);
    get(is, priv);
    get(is, action);
    get(is, reward);
    get(is, cost);
    get(is, flags);
    PIG_CHECK(is.good(), "Replay::read: truncated data");
    image_.swap(image);
    vec_.swap(vec);
    priv_.swap(priv);
    action_.swap(action);
    reward_.swap(reward);
    cost_.swap(cost);
    flags_.swap(flags);
    size_ = hdr[6];
    head_ = hdr[7];
    total_ = total;
  }

 private:
  static constexpr std::uint64_t kMagic = 0x5049475245504C31ull;  // "PIGREPL1"
  template <class V>
  static void put(std::ostream& os, const V& v) {
    os.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(v[0])));
  }
  template <class V>
  static void get(std::istream& is, V& v) {
    is.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(v[0])));
  }

  std::size_t cap_;
  std::size_t size_ = 0, head_ = 0;
  std::uint64_t total_ = 0;
  std::vector<std::uint8_t> image_;
  std::vector<float> vec_, priv_, action_, reward_, cost_;
  std::vector<std::uint8_t> flags_;
};

}  // namespace pig::train
