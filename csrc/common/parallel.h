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

// Per-pixel loops (the CPU losses): the image in chunks of kChunkPixels, summed per chunk and
// then in chunk order; one worker per kPixelsPerWorker pixels at most (below that a thread
// costs more to start than its share of the work).
inline constexpr int64_t kChunkPixels = 4096;
inline constexpr int64_t kPixelsPerWorker = 65536;

inline int64_t PixelChunks(int64_t pixels) { return (pixels + kChunkPixels - 1) / kChunkPixels; }

inline int PixelWorkers(int64_t pixels, int num_threads) {
  const int64_t useful = std::max<int64_t>(1, pixels / kPixelsPerWorker);
  return static_cast<int>(std::min<int64_t>(ResolveThreadCount(num_threads), useful));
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
