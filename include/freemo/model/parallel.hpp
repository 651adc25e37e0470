// A small fork-join loop for the trainer and the gradient reducers: n tasks on up to `threads` threads, run by a
// process-wide pool of worker threads that stay between calls (so a training step's steady state starts no thread
// and allocates nothing, and each worker keeps its own GEMM packing buffers). The workers take the calling thread's
// product precision, fp32 kernel choice and bf16 weight cache.
#pragma once

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "freemo/nn/precision.hpp"
#include "freemo/nn/products.hpp"

namespace freemo::model::train_detail {

/// Worker threads that wait for a job, run it, and wait again; one job at a time.
class WorkerPool {
 public:
  /// The process's pool (its threads start at the first job that needs them and end at exit).
  static WorkerPool& shared() {
    static WorkerPool pool;
    return pool;
  }

  WorkerPool() = default;
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;
  ~WorkerPool() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_all();
    for (auto& t : threads_) t.join();
  }

  /// Runs job(context, k) on `extra` of the pool's threads (k = 1 .. extra) and on the caller (k = 0), and returns
  /// when all have finished; false (nothing run) when the pool is running another job (a job inside a job, or
  /// another thread's).
  bool run(std::size_t extra, void (*job)(void*, std::size_t), void* context) {
    const std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    if (!busy.owns_lock()) return false;
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      while (threads_.size() < extra)
        threads_.emplace_back([this, index = threads_.size(), seen = generation_] { loop(index, seen); });
      job_ = job;
      context_ = context;
      wanted_ = extra;
      running_ = extra;
      ++generation_;
    }
    wake_.notify_all();
    job(context, 0);
    std::unique_lock<std::mutex> lock(mutex_);
    finished_.wait(lock, [&] { return running_ == 0; });
    return true;
  }

 private:
  void loop(std::size_t index, std::uint64_t seen) {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      wake_.wait(lock, [&] { return stopping_ || generation_ != seen; });
      if (stopping_) return;
      seen = generation_;
      if (index >= wanted_) continue;  // this job asked for fewer threads
      void (*job)(void*, std::size_t) = job_;
      void* context = context_;
      lock.unlock();
      job(context, index + 1);
      lock.lock();
      if (--running_ == 0) finished_.notify_all();
    }
  }

  std::mutex busy_;   // held by the caller of the job in flight
  std::mutex mutex_;  // guards everything below
  std::condition_variable wake_, finished_;
  std::vector<std::thread> threads_;
  void (*job_)(void*, std::size_t) = nullptr;
  void* context_ = nullptr;
  std::size_t wanted_ = 0, running_ = 0;
  std::uint64_t generation_ = 0;
  bool stopping_ = false;
};

/// Runs f(i) for i in [0, n) on up to `threads` threads (the caller's included); rethrows the first exception. The
/// workers run in the caller's product precision and with its choice of fp32 kernel.
template <class F>
void parallel_for(std::size_t n, std::size_t threads, F&& f) {
  const std::size_t workers = std::min(threads, n);
  if (workers <= 1) {
    for (std::size_t i = 0; i < n; ++i) f(i);
    return;
  }
  std::exception_ptr failure;
  std::mutex failure_mutex;
  const nn::Precision precision = nn::product_precision();
  const bool eigen_products = nn::EigenFp32Products::active();
  nn::detail::bf16::WeightCache* const weight_cache = nn::detail::bf16::active_weight_cache();  // shared, thread-safe
  // Participant k runs tasks k, k + workers, ...: the same thread runs the same tasks at every call, so what each
  // worker keeps between calls (its GEMM buffers) is sized by the first call.
  auto work = [&](std::size_t k) {
    const nn::ProductPrecision same_precision(precision);
    const nn::EigenFp32Products same_kernel(eigen_products);
    const nn::detail::bf16::UseWeightCache same_cache(weight_cache);
    for (std::size_t i = k; i < n; i += workers) {
      try {
        f(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
      }
    }
  };
  auto call = [](void* w, std::size_t k) { (*static_cast<decltype(work)*>(w))(k); };
  if (WorkerPool::shared().run(workers - 1, call, &work)) {
    if (failure) std::rethrow_exception(failure);
    return;
  }
  // the pool is busy (a parallel_for inside another, or another thread's): threads of this call's own
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  for (std::size_t k = 1; k < workers; ++k) pool.emplace_back(work, k);
  work(0);
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace freemo::model::train_detail
