// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// TensorBuffer: one aligned allocation holding every Tensor of a "tensor set".
///
/// A tensor set is any struct that lists its tensors through a visitor:
///
///     struct Params {
///       Tensor<S, Out, In> w;  // (out, in)
///       Tensor<S, Out> b;      // (out)
///       template <class F> void each(F&& f) { f("w", w); f("b", b); }
///     };
///
/// `f(name, member)` accepts a Tensor, another tensor set (nested by name), or a
/// std::array of either (nested by index). Binding walks the set twice: once to
/// lay out offsets (each padded to kTensorAlignBytes), then, after the single
/// allocation, to point every Tensor at its slice. This is llm.c's
/// malloc-and-point with the shapes in the types. Parameters, gradients and the
/// two Adam moments of a model are four buffers of the same layout, so an
/// optimizer is one loop and a checkpoint one write per buffer.

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "pig/core/config.hpp"
#include "pig/core/error.hpp"
#include "pig/core/tensor.hpp"

namespace pig {

/// Name, shape and position of one tensor inside a TensorBuffer.
struct TensorInfo {
  std::string name;     ///< dotted path, e.g. "gru.w" or "mlp.1.norm.scale"
  int rows = 0;
  int cols = 0;
  std::size_t offset = 0;  ///< in scalars from the buffer start
};

namespace detail {

template <class T>
struct is_std_array : std::false_type {};
template <class T, std::size_t N>
struct is_std_array<std::array<T, N>> : std::true_type {};

inline std::size_t align_up(std::size_t n, std::size_t a) { return (n + a - 1) / a * a; }

/// Walks a tensor set and calls leaf(path, tensor) for every Tensor in order.
template <class Leaf>
struct Walker {
  Leaf& leaf;
  std::string path;

  template <class T>
  void operator()(const char* name, T& member) {
    const std::size_t keep = path.size();
    if (!path.empty()) path += '.';
    path += name;
    visit(member);
    path.resize(keep);
  }

  template <class T>
  void visit(T& member) {
    if constexpr (is_tensor_v<T>) {
      leaf(path, member);
    } else if constexpr (is_std_array<T>::value) {
      for (std::size_t i = 0; i < member.size(); ++i) (*this)(std::to_string(i).c_str(), member[i]);
    } else {
      member.each(*this);
    }
  }
};

struct FreeDeleter {
  void operator()(void* p) const { std::free(p); }
};

}  // namespace detail

/// Calls fn(path, tensor) for every tensor of `set`, in declaration order.
template <class Set, class Fn>
void for_each_tensor(Set& set, Fn&& fn) {
  detail::Walker<Fn> w{fn, {}};
  w.visit(set);
}

/// Owns the storage of one tensor set. Construction allocates once and zeroes;
/// nothing allocates afterwards. Not copyable (the set's views point into it);
/// movable, since moving the heap block does not move it.
template <class S>
class TensorBuffer {
 public:
  TensorBuffer() = default;

  /// Lays out and binds every tensor of `set` into one new allocation.
  template <class Set>
  explicit TensorBuffer(Set& set) {
    bind(set);
  }

  template <class Set>
  void bind(Set& set) {
    constexpr std::size_t align = kTensorAlignBytes / sizeof(S);
    static_assert(kTensorAlignBytes % sizeof(S) == 0, "scalar size must divide the tensor alignment");
    infos_.clear();
    std::size_t total = 0;
    for_each_tensor(set, [&](const std::string& name, auto& t) {
      using T = std::remove_reference_t<decltype(t)>;
      infos_.push_back({name, T::rows, T::cols, total});
      total = detail::align_up(total + static_cast<std::size_t>(T::size), align);
    });
    size_ = total;
    const std::size_t bytes = detail::align_up(std::max<std::size_t>(total, 1) * sizeof(S), kTensorAlignBytes);
    void* p = std::aligned_alloc(kTensorAlignBytes, bytes);
    if (p == nullptr) throw std::bad_alloc();
    storage_.reset(p);
    std::memset(p, 0, bytes);
    std::size_t i = 0;
    for_each_tensor(set, [&](const std::string&, auto& t) { t.data = data() + infos_[i++].offset; });
  }

  S* data() { return static_cast<S*>(storage_.get()); }
  const S* data() const { return static_cast<const S*>(storage_.get()); }
  /// Scalars in the buffer, padding included (padding is always zero).
  std::size_t size() const { return size_; }
  /// Scalars that belong to tensors (padding excluded).
  std::size_t num_values() const {
    std::size_t n = 0;
    for (const auto& t : infos_) n += static_cast<std::size_t>(t.rows) * t.cols;
    return n;
  }
  const std::vector<TensorInfo>& tensors() const { return infos_; }

  void set_zero() { std::memset(data(), 0, size_ * sizeof(S)); }
  /// Copies all values from a buffer of the same layout.
  void copy_from(const TensorBuffer& other) {
    PIG_CHECK(other.size_ == size_, "TensorBuffer::copy_from: layouts differ (", other.size_, " vs ", size_, " scalars)");
    std::memcpy(data(), other.data(), size_ * sizeof(S));
  }
  Eigen::Map<Eigen::Matrix<S, Eigen::Dynamic, 1>, Eigen::AlignedMax> flat() {
    return Eigen::Map<Eigen::Matrix<S, Eigen::Dynamic, 1>, Eigen::AlignedMax>(data(), static_cast<Eigen::Index>(size_));
  }
  Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, 1>, Eigen::AlignedMax> flat() const {
    return Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, 1>, Eigen::AlignedMax>(data(),
                                                                                     static_cast<Eigen::Index>(size_));
  }

 private:
  std::unique_ptr<void, detail::FreeDeleter> storage_;
  std::size_t size_ = 0;
  std::vector<TensorInfo> infos_;
};

/// A tensor set bound to its own buffer: `Bound<Params> p; p.set.w.map()`.
/// The usual way to hold parameters, gradients or a workspace.
template <class Set, class S = typename Set::Scalar>
struct Bound {
  Set set{};
  TensorBuffer<S> buffer;
  Bound() : buffer(set) {}
  Bound(const Bound&) = delete;
  Bound& operator=(const Bound&) = delete;
  /// Moving keeps the views valid: they point into the heap block, which moves with the buffer.
  Bound(Bound&&) noexcept = default;
  Bound& operator=(Bound&&) noexcept = default;
};

}  // namespace pig
