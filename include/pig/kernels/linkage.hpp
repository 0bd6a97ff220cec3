// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// How the hand-written kernels are linked: header-only (the default) or
/// compiled once into a library (PIG_COMPILED=1), as fmt and spdlog offer.
///
/// Header-only, every translation unit that multiplies compiles the kernels'
/// definitions (kernels/*_impl.hpp) as inline functions. That is cheap with
/// optimisation alone, but under AddressSanitizer the instrumented, unrolled
/// AVX-512 register tiles of sgemm take many times the compile of the rest
/// of a unit that only multiplies (docs/perf-log.md). The compiled mode declares the
/// kernels here and defines them once, in src/pig_compiled.cpp, which the
/// CMake target pig::compiled builds and links (its users get PIG_COMPILED=1
/// as a compile definition). Both modes run the same code, so they give the
/// same floats; a program must use one mode in all its translation units.

#ifndef PIG_COMPILED
#define PIG_COMPILED 0
#endif

#if PIG_COMPILED
#define PIG_KERNEL_FN
#else
#define PIG_KERNEL_FN inline
#endif
