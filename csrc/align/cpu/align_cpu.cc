// CPU reference of the dense RGB-D aligner: the pixel math of align_impl.h in float, summed in
// double. Workers take rows w, w + workers, ... and their sums are added in worker order, so
// the result depends only on the thread count.
#include <algorithm>
#include <vector>

#include "align/align.h"
#include "common/parallel.h"

namespace glc::align {

void EvaluateCpu(const AlignProblem& problem, int level, const std::array<double, 16>& x,
                 double* sums, int num_threads) {
  const AlignLevel& l = problem.levels[level];
  const auto transforms = RefFromLive(problem, x);
  const int height = l.camera.height, width = l.camera.width;
  const int workers = std::max(1, std::min(ResolveThreadCount(num_threads), height));
  std::vector<double> partial(static_cast<size_t>(workers) * kSumCount, 0.0);
  ParallelForStrided(height, workers, [&](int worker, int64_t row) {
    double* acc = partial.data() + static_cast<size_t>(worker) * kSumCount;
    for (int col = 0; col < width; ++col)
      AccumulatePixel<float, double>(l.camera, l.live, l.references.data(), transforms.data(),
                                     problem.num_references, row * width + col, problem.params,
                                     acc);
  });
  std::fill(sums, sums + kSumCount, 0.0);
  for (int w = 0; w < workers; ++w)
    for (int k = 0; k < kSumCount; ++k) sums[k] += partial[static_cast<size_t>(w) * kSumCount + k];
}

AlignResult AlignCpu(const AlignProblem& problem, int num_threads) {
  return SolveAlignment(problem, [&](int level, const std::array<double, 16>& x, double* sums) {
    EvaluateCpu(problem, level, x, sums, num_threads);
  });
}

}  // namespace glc::align
