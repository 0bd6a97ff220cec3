// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Umbrella header: everything in pig::pig (Eigen only). The environment suite,
/// which needs Box2D, is pig/env/env.hpp (target pig::env).

#include "pig/core/config.hpp"
#include "pig/core/error.hpp"
#include "pig/core/gemm.hpp"
#include "pig/core/math.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"
#include "pig/core/tensor_set.hpp"
