// SPDX-License-Identifier: MIT
#pragma once
// Heap-allocation counter for tests and benchmarks.
//
// alloc_counter.cpp replaces every global operator new and, outside sanitizer
// builds, malloc/calloc/realloc/aligned_alloc/posix_memalign (forwarding to
// glibc's __libc_* entry points). Each counts one event. Under ASan the
// sanitizer owns malloc, so only operator new is counted there; the zero-
// allocation tests still run in the plain Release build.

#include <cstdint>

namespace pig::test {

/// Allocation events since program start (all threads).
std::uint64_t alloc_count();
/// True when malloc-family calls are counted too (not only operator new).
bool counts_malloc();

/// Counts the allocations made during its lifetime.
class AllocScope {
 public:
  AllocScope() : start_(alloc_count()) {}
  std::uint64_t count() const { return alloc_count() - start_; }

 private:
  std::uint64_t start_;
};

}  // namespace pig::test
