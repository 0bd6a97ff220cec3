// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// SimdKernel: the instruction sets pig's hand-written kernels come in (the
/// float GEMM of core/sgemm.hpp, the bf16 matrix-vector product of
/// nn/bf16_matrix.hpp), and which of them this CPU runs. Each family gives the
/// same bits in every form, so the choice, made at run time, changes speed
/// only, and the library imposes no compiler flags.

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define PIG_SIMD_X86 1
#else
#define PIG_SIMD_X86 0
#endif

namespace pig {

/// A kernel form: plain C++ (std::fma), AVX2 with FMA, or AVX-512F.
enum class SimdKernel { Portable, Avx2, Avx512 };

/// Whether this CPU can run kernel form k.
inline bool simd_available(SimdKernel k) {
#if PIG_SIMD_X86
  if (k == SimdKernel::Avx512) return __builtin_cpu_supports("avx512f");
  if (k == SimdKernel::Avx2) return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#endif
  return k == SimdKernel::Portable;
}

/// The fastest form this CPU runs (probed once).
inline SimdKernel simd_best() {
  static const SimdKernel best = simd_available(SimdKernel::Avx512) ? SimdKernel::Avx512
                                 : simd_available(SimdKernel::Avx2) ? SimdKernel::Avx2
                                                                    : SimdKernel::Portable;
  return best;
}

}  // namespace pig
