// Splitting independent work over threads so that the result cannot depend on how many there are: every item is
// computed exactly as one thread computes it, each into its own output, and only the assignment of items to threads
// changes. What needs a reduction reduces per block and then combines the blocks in block order.
#pragma once
#include <algorithm>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "core/interrupt.h"

namespace ve {

// The thread count a `--threads N` option asks for: N itself, or all cores for 0 (at least 1).
inline int resolve_threads(int requested) {
  if (requested > 0) return requested;
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// Calls f(begin, end) on contiguous blocks that cover [0, n) once, on up to `threads` threads (the caller's among
// them). Blocks are fixed by n and `block` alone, never by the thread count. The first exception thrown by f (an
// interruption, a bad value) is rethrown here once every thread has stopped.
template <class F>
void parallel_blocks(int64_t n, int64_t block, int threads, F&& f) {
  if (n <= 0) return;
  block = std::max<int64_t>(1, block);
  const int64_t blocks = (n + block - 1) / block;
  const int workers = static_cast<int>(std::clamp<int64_t>(threads, 1, blocks));
  if (workers == 1) {
    for (int64_t b = 0; b < blocks; ++b) f(b * block, std::min(n, (b + 1) * block));
    return;
  }
  std::mutex m;
  int64_t next = 0;
  std::exception_ptr error;
  auto work = [&] {
    for (;;) {
      int64_t b;
      {
        std::lock_guard<std::mutex> lock(m);
        if (error || next >= blocks) return;
        b = next++;
      }
      try {
        f(b * block, std::min(n, (b + 1) * block));
      } catch (...) {
        std::lock_guard<std::mutex> lock(m);
        if (!error) error = std::current_exception();
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(workers - 1));
  for (int t = 1; t < workers; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace ve
