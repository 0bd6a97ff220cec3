// SPDX-License-Identifier: MIT
#pragma once
#include <cstddef>
/// \file
/// Library-wide constants: version and the default scalar type.

#define PIG_VERSION_MAJOR 0
#define PIG_VERSION_MINOR 1
#define PIG_VERSION_PATCH 0

namespace pig {

/// The scalar every model uses unless a config says otherwise. Gradient checks
/// instantiate the same templates with double.
using DefaultScalar = float;

/// Every tensor offset inside a flat buffer is a multiple of this many bytes, so
/// fixed-size Eigen maps over it may assume maximal (AVX-512) alignment.
inline constexpr std::size_t kTensorAlignBytes = 64;

}  // namespace pig
