// A deterministic parallel-for over [0, count) with std::thread: worker w handles the items
// w, w + workers, w + 2 * workers, ... so that what each worker accumulates (and therefore the
// floating-point summation order) depends only on the worker count, never on scheduling.
#pragma once

#include <algorithm>
#include <cstdint>
#include <thread>
#include <vector>

namespace glc {

inline int ResolveThreadCount(int requested) {
  if (requested > 0) return requested;
  const unsigned hardware = std::thread::hardware_concurrency();
  return hardware == 0 ? 1 : static_cast<int>(hardware);
}

// fn(worker_index, item_index) is called once per item.
template <typename Fn>
void ParallelForStrided(int64_t count, int workers, Fn&& fn) {
  workers = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(workers, count)));
  if (workers == 1) {
    for (int64_t item = 0; item < count; ++item) fn(0, item);
    return;
  }
  std::vector<std::thread> threads;
  threads.reserve(workers);
  for (int worker = 0; worker < workers; ++worker) {
    threads.emplace_back([worker, workers, count, &fn] {
      for (int64_t item = worker; item < count; item += workers) fn(worker, item);
    });
  }
  for (auto& thread : threads) thread.join();
}

}  // namespace glc
