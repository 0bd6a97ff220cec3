// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Tensor<S, R, C>: a compile-time-shaped view into a flat, aligned buffer.
///
/// Fixed-size Eigen objects over EIGEN_STACK_ALLOCATION_LIMIT (128 KiB) do not
/// compile, even as members of a heap object. So every parameter, gradient,
/// optimizer moment and activation lives in one heap buffer allocated once
/// (see tensor_set.hpp), and code sees it through Tensor, whose map() is a
/// fixed-size Eigen::Map: the shape is part of the type, the storage is not.
///
/// Layout is column-major; for activations the batch is the column index, so a
/// Dense layer over a batch is one GEMM.

#include <Eigen/Core>
#include <type_traits>

#include "pig/core/config.hpp"
#include "pig/core/error.hpp"

/// PIG_CHECKED_TENSORS=1: Tensor's element and column accessors check their
/// indices and throw pig::Error on an index outside the shape. Every tensor of
/// a model lives in one shared buffer (tensor_set.hpp), so an overrun from one
/// tensor into the next stays inside the allocation, where AddressSanitizer
/// cannot see it; this check can. On by default where assertions are (no
/// NDEBUG), as Eigen's own index checks of the fixed-size maps are.
#ifndef PIG_CHECKED_TENSORS
#ifdef NDEBUG
#define PIG_CHECKED_TENSORS 0
#else
#define PIG_CHECKED_TENSORS 1
#endif
#endif

namespace pig {

/// A (R x C) column-major view. `data` is set by a TensorSet binding pass and is
/// always aligned to kTensorAlignBytes. Copying a Tensor copies the view, not
/// the values.
template <class S, int R, int C = 1>
struct Tensor {
  static_assert(R > 0 && C > 0, "Tensor dimensions must be positive.");
  using Scalar = S;
  static constexpr int rows = R;
  static constexpr int cols = C;
  static constexpr int size = R * C;
  using Matrix = Eigen::Matrix<S, R, C, (R == 1 && C != 1) ? Eigen::RowMajor : Eigen::ColMajor>;
  using Map = Eigen::Map<Matrix, Eigen::AlignedMax>;
  using ConstMap = Eigen::Map<const Matrix, Eigen::AlignedMax>;
  /// Flat view of all R*C entries, for elementwise work (optimizers, clipping).
  using FlatMap = Eigen::Map<Eigen::Matrix<S, R * C, 1>, Eigen::AlignedMax>;
  using ConstFlatMap = Eigen::Map<const Eigen::Matrix<S, R * C, 1>, Eigen::AlignedMax>;

  S* data = nullptr;

  Map map() { return Map(data); }
  ConstMap map() const { return ConstMap(data); }
  FlatMap flat() { return FlatMap(data); }
  ConstFlatMap flat() const { return ConstFlatMap(data); }
  /// Column c as an (R x 1) map: one sample of a batch, or one time step.
  Eigen::Map<Eigen::Matrix<S, R, 1>, Eigen::AlignedMax> col(int c) {
    check(0, c);
    return Eigen::Map<Eigen::Matrix<S, R, 1>, Eigen::AlignedMax>(data + static_cast<std::ptrdiff_t>(c) * R);
  }
  S& operator()(int r, int c = 0) {
    check(r, c);
    return data[static_cast<std::ptrdiff_t>(c) * R + r];
  }
  const S& operator()(int r, int c = 0) const {
    check(r, c);
    return data[static_cast<std::ptrdiff_t>(c) * R + r];
  }

 private:
  static void check([[maybe_unused]] int r, [[maybe_unused]] int c) {
#if PIG_CHECKED_TENSORS
    if (r < 0 || r >= R || c < 0 || c >= C)
      detail::raise("Tensor<", R, ", ", C, ">: index (", r, ", ", c, ") out of range");
#endif
  }
};

template <class T>
struct is_tensor : std::false_type {};
template <class S, int R, int C>
struct is_tensor<Tensor<S, R, C>> : std::true_type {};
template <class T>
inline constexpr bool is_tensor_v = is_tensor<std::remove_cv_t<T>>::value;

/// Eigen's documented idiom for writing into an expression passed by const
/// reference (a Map or a block): see "Writing Functions Taking Eigen Types as
/// Parameters". Used by layer forward/backward outputs.
template <class Derived>
Derived& out(const Eigen::MatrixBase<Derived>& m) {
  return const_cast<Derived&>(m.derived());
}

}  // namespace pig
