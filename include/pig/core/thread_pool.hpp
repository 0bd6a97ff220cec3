// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// ThreadPool: a fixed set of worker threads made once, and ParallelScope,
/// which lends a pool to the products that one thread runs.
///
/// Why a scope rather than a pool argument: the products of an update sit deep
/// inside the layers (Dense, GRU, the convolutions all call pig::gemm), and
/// threading a pool through every forward and backward would change every
/// signature for one piece of state. A trainer opens a ParallelScope around its
/// update; pig::gemm then splits each large float product over the pool, and
/// everything else (the deployed controller, a user's own loop) runs on its own
/// thread, exactly as before. Workers never see a scope, so a product inside a
/// task never splits again.
///
/// Determinism: run(n, f, ctx) runs task i on thread i % size() (the calling
/// thread is thread 0), a fixed partition. Callers give the tasks disjoint
/// outputs whose floats do not depend on the partition (sgemm splits C by
/// columns: each entry is still summed in the one documented order,
/// kernels/sgemm.hpp), so a run gives the same floats for any thread count.
///
/// No allocation after construction: the task is a function pointer and a
/// context pointer. Waiting threads spin briefly, then sleep on a condition
/// variable: waking a sleeping thread costs about as much as a mid-sized
/// product's share.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "pig/core/error.hpp"

namespace pig {

class ThreadPool {
 public:
  using Task = void (*)(void* ctx, int i);

  /// Products of fewer multiply-adds than this run on one thread by default:
  /// below it, waking the workers costs more than the split saves.
  static constexpr std::int64_t kDefaultMinSplitMacs = std::int64_t(1) << 22;

  /// A pool of `threads` threads in all: the caller of run() and threads - 1
  /// workers. Products of at least `min_split_macs` multiply-adds split over
  /// it (a speed knob only; tests pass 0 so that every product splits).
  explicit ThreadPool(int threads, std::int64_t min_split_macs = kDefaultMinSplitMacs)
      : size_(threads), min_split_macs_(min_split_macs) {
    PIG_CHECK(threads >= 1, "ThreadPool: threads must be >= 1, got ", threads);
    workers_.reserve(static_cast<std::size_t>(threads - 1));
    for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { work(t); });
  }
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_.store(true, std::memory_order_release);
    }
    start_.notify_all();
    for (std::thread& w : workers_) w.join();
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const { return size_; }
  std::int64_t min_split_macs() const { return min_split_macs_; }

  /// Runs f(ctx, i) for i in [0, n), task i on thread i % size(), and returns
  /// when all have finished. The first exception a task throws is rethrown
  /// here (the other tasks still run to the end). Not reentrant: call it from
  /// one thread at a time, never from inside a task.
  void run(int n, Task f, void* ctx) {
    if (n <= 0) return;
    if (size_ == 1 || n == 1) {
      for (int i = 0; i < n; ++i) f(ctx, i);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      task_ = f;
      ctx_ = ctx;
      n_ = n;
      error_ = nullptr;
      pending_.store(size_ - 1, std::memory_order_relaxed);
      generation_.fetch_add(1, std::memory_order_release);
    }
    start_.notify_all();
    run_share(0);
    // The workers' shares of one product take microseconds to milliseconds:
    // spin for them a while before sleeping, as they spin for the next run.
    for (int i = 0; i < kSpin && pending_.load(std::memory_order_acquire) != 0; ++i) relax();
    if (pending_.load(std::memory_order_acquire) != 0) {
      std::unique_lock<std::mutex> lock(mutex_);
      done_.wait(lock, [this] { return pending_.load(std::memory_order_acquire) == 0; });
    }
    if (error_) std::rethrow_exception(error_);
  }

  /// run() over a callable: f(i) for i in [0, n).
  template <class F>
  void parallel_for(int n, F& f) {
    run(n, [](void* c, int i) { (*static_cast<F*>(c))(i); }, &f);
  }

 private:
  void run_share(int t) {
    for (int i = t; i < n_; i += size_) {
      try {
        task_(ctx_, i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
      }
    }
  }
  void work(int t) {
    std::uint64_t seen = 0;
    for (;;) {
      std::uint64_t g = generation_.load(std::memory_order_acquire);
      for (int i = 0; i < kSpin && g == seen && !quit_.load(std::memory_order_acquire); ++i) {
        relax();
        g = generation_.load(std::memory_order_acquire);
      }
      if (g == seen) {
        std::unique_lock<std::mutex> lock(mutex_);
        start_.wait(lock, [&] {
          return quit_.load(std::memory_order_acquire) || generation_.load(std::memory_order_acquire) != seen;
        });
        g = generation_.load(std::memory_order_acquire);
      }
      if (quit_.load(std::memory_order_acquire)) return;
      seen = g;
      run_share(t);
      if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
        std::lock_guard<std::mutex> lock(mutex_);  // the caller may be about to wait
        done_.notify_one();
      }
    }
  }
  /// A pause in a spin loop (x86 PAUSE; elsewhere a plain re-read).
  static void relax() {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
  }
  /// Spins of a waiting thread before it sleeps: tens of microseconds.
  static constexpr int kSpin = 1 << 12;

  const int size_;
  const std::int64_t min_split_macs_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  Task task_ = nullptr;
  void* ctx_ = nullptr;
  int n_ = 0;
  std::atomic<int> pending_{0};
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<bool> quit_{false};
  std::exception_ptr error_;
};

namespace detail {
/// The pool lent to this thread's products by the innermost ParallelScope, or null.
inline ThreadPool*& current_pool() {
  thread_local ThreadPool* pool = nullptr;
  return pool;
}
}  // namespace detail

/// Lends `pool` to the products this thread runs until the scope ends (scopes nest).
class ParallelScope {
 public:
  explicit ParallelScope(ThreadPool* pool) : saved_(detail::current_pool()) { detail::current_pool() = pool; }
  ~ParallelScope() { detail::current_pool() = saved_; }
  ParallelScope(const ParallelScope&) = delete;
  ParallelScope& operator=(const ParallelScope&) = delete;

 private:
  ThreadPool* saved_;
};

}  // namespace pig
