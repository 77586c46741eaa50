// CPU reference of the aligner's pyramid: pyramid_impl.h row by row, rows spread over
// workers (every output pixel is written by exactly one worker; no sums, so the result does
// not depend on the thread count).
#include <algorithm>

#include "align/pyramid.h"
#include "common/parallel.h"

namespace glc::align {

void BuildPyramidCpu(const PyramidSource& source, const std::vector<PyramidPlanes>& levels,
                     float depth_jump, int num_threads) {
  ValidatePyramid(source, levels, depth_jump);
  const int threads = ResolveThreadCount(num_threads);
  for (size_t l = 0; l < levels.size(); ++l) {
    const PyramidPlanes& level = levels[l];
    const int workers = std::max(1, std::min(threads, level.height));
    ParallelForStrided(level.height, workers, [&](int, int64_t y) {
      for (int x = 0; x < level.width; ++x) {
        if (l == 0)
          FinestPixel(source, level, y * level.width + x);
        else
          HalvePixel(levels[l - 1], level, depth_jump, x, static_cast<int>(y));
      }
    });
    if (level.grad_x == nullptr) continue;
    ParallelForStrided(level.height, workers, [&](int, int64_t y) {
      for (int x = 0; x < level.width; ++x) GradientPixel(level, x, static_cast<int>(y));
    });
  }
}

}  // namespace glc::align
