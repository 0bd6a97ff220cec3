// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Global-norm gradient clipping over one module group (algo.md §5: optax
/// `clip_by_global_norm` ahead of Adam; WM 1000, actor and critics 100).
///
///     norm = sqrt(sum_i g_i^2)  over every tensor of the group
///     g   <- g * max_norm / norm   when norm >= max_norm
///
/// The norm is accumulated in double, so a large group's sum keeps its
/// precision and huge finite gradients do not overflow. Buffer padding is zero and does not change the norm.
/// Nothing here allocates unless it throws.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>

#include "pig/core/error.hpp"
#include "pig/core/tensor_set.hpp"

namespace pig {

/// Euclidean norm of every value in the buffer. NaN/Inf entries give a non-finite result.
template <class S>
double global_norm(const TensorBuffer<S>& g) {
  constexpr std::size_t chunk = 4096;
  double acc = 0;
  const S* p = g.data();
  for (std::size_t i = 0; i < g.size(); i += chunk) {
    const std::size_t n = std::min(chunk, g.size() - i);
    // Squares in double, so large finite gradients cannot overflow float to Inf;
    // a reduction over a Dynamic map allocates nothing.
    acc += Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, 1>>(p + i, static_cast<Eigen::Index>(n))
               .template cast<double>()
               .squaredNorm();
  }
  return std::sqrt(acc);
}

/// Dotted name of the first tensor holding a NaN or Inf, or "" when all are finite.
template <class S>
std::string first_nonfinite_tensor(const TensorBuffer<S>& g) {
  for (const TensorInfo& t : g.tensors()) {
    const S* p = g.data() + t.offset;
    const std::size_t n = static_cast<std::size_t>(t.rows) * static_cast<std::size_t>(t.cols);
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(p[i])) return t.name;
  }
  return {};
}

/// Factor that brings a gradient of norm `norm` to at most `max_norm`
/// (1 when below, or when max_norm <= 0 disables clipping).
inline double clip_scale(double norm, double max_norm) {
  if (max_norm <= 0 || norm < max_norm) return 1.0;
  return max_norm / norm;
}

/// Scales the whole group in place so its global norm is at most max_norm and
/// returns the norm before clipping. Throws pig::Error naming the first
/// non-finite tensor, leaving the buffer untouched, if any gradient is NaN/Inf.
template <class S>
double clip_by_global_norm(TensorBuffer<S>& g, double max_norm) {
  const double norm = global_norm(g);
  PIG_CHECK(std::isfinite(norm), "clip_by_global_norm: non-finite gradient (norm ", norm, ") in tensor '",
            first_nonfinite_tensor(g), "'");
  const double s = clip_scale(norm, max_norm);
  if (s != 1.0) g.flat() *= static_cast<S>(s);
  return norm;
}

}  // namespace pig
