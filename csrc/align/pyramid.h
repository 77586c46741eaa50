// Image pyramid of the dense aligner (the math: pyramid_impl.h): level 0 from a view's colour,
// depth and alpha, each further level half the size of the one before, gradients where asked.
// The caller allocates every plane; on the GPU one call is 2 launches per level on its stream.
#pragma once

#include <cstdint>
#include <vector>

#include "align/pyramid_impl.h"

namespace glc::align {

// levels: finest first. Level 0 is source-sized; level l + 1 is (W_l / 2, H_l / 2). Every
// level needs intensity and depth; alpha on all levels exactly when the source has one (level
// 0's is the source's); grad_x and grad_y together or not at all, per level. Throws
// std::invalid_argument naming what is wrong.
void ValidatePyramid(const PyramidSource& source, const std::vector<PyramidPlanes>& levels,
                     float depth_jump);

void BuildPyramidCpu(const PyramidSource& source, const std::vector<PyramidPlanes>& levels,
                     float depth_jump, int num_threads);

namespace cuda {
// Device pointers; runs on `stream`, returns without waiting.
void BuildPyramidCuda(const PyramidSource& source, const std::vector<PyramidPlanes>& levels,
                      float depth_jump, uintptr_t stream);
}  // namespace cuda

}  // namespace glc::align
