// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// SimdKernel: the instruction sets pig's hand-written kernels come in (the
/// float GEMM of kernels/sgemm.hpp, the bf16 matrix-vector product of
/// kernels/bf16_matrix.hpp), and which of them this CPU runs. Each family gives the
/// same bits in every form, so the choice, made at run time, changes speed
/// only, and the library imposes no compiler flags.

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define PIG_SIMD_X86 1
#else
#define PIG_SIMD_X86 0
#endif

#include <cstddef>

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

#if PIG_SIMD_X86
/// The lanes of a 16-float vector that hold data when n values are left from
/// its first (all for n >= 16, none for n <= 0): the mask of the masked loads
/// and stores at the end of a row range.
inline __mmask16 simd_lanes16(std::ptrdiff_t n) {
  return n >= 16 ? __mmask16(0xFFFF) : n <= 0 ? __mmask16(0) : __mmask16((1u << n) - 1u);
}
#endif

}  // namespace pig
