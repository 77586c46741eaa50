// The aligner's arguments as both backends' bindings receive them (tensor_arg.h).
#pragma once

#include <array>
#include <tuple>
#include <vector>

#include "align/align.h"
#include "align/pyramid.h"
#include "bindings/tensor_arg.h"

namespace glc::bindings {

// One pyramid level as Python
// passes it, ((width, height, fx, fy, cx, cy), iterations, 15 tensors (H, W) or None: live,
// reference 0, reference 1, each (intensity, depth, alpha, grad_x, grad_y)).
using AlignLevelSpec = std::tuple<std::array<double, 6>, int, std::array<MaybeTensor, 15>>;
align::AlignProblem AlignProblemFrom(TensorChecker& check,
                                     const std::vector<AlignLevelSpec>& levels,
                                     const std::vector<std::array<double, 16>>& references,
                                     const std::array<double, 16>& init,
                                     const align::AlignParams& params,
                                     const align::SolverSettings& solver);

// One pyramid level as Python passes it,
// (width, height, 5 tensors (H, W) or None: intensity, depth, alpha, grad_x, grad_y), and the
// source (colour (H, W, 3), depth, alpha or None) with its premultiplied flag.
using PyramidLevelSpec = std::tuple<int, int, std::array<MaybeTensor, 5>>;
std::vector<align::PyramidPlanes> PyramidLevelsFrom(TensorChecker& check,
                                                    const std::vector<PyramidLevelSpec>& levels);
align::PyramidSource PyramidSourceFrom(TensorChecker& check,
                                       const std::array<MaybeTensor, 3>& source, int width,
                                       int height, bool premultiplied);

}  // namespace glc::bindings
