// SPDX-License-Identifier: MIT
// pig::compiled: the hand-written kernels compiled once (kernels/linkage.hpp).
// Its users see only the kernels' declarations (PIG_COMPILED=1), so no other
// translation unit compiles them again.

#if !PIG_COMPILED
#error "src/pig_compiled.cpp is the compiled mode's library: build it with PIG_COMPILED=1 (CMake target pig::compiled)"
#endif

#include "pig/kernels/sgemm.hpp"
#include "pig/kernels/sgemm_impl.hpp"
