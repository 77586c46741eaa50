#pragma once

#include <pybind11/pybind11.h>

#include <array>
#include <cstdint>
#include <tuple>
#include <vector>

#include "align/align.h"
#include "align/pyramid.h"
#include "loss/tracking_loss.h"

namespace glc::bindings {

void BindBuildInfo(pybind11::module_& m);
void BindRaster(pybind11::module_& m);
void BindPoseGraph(pybind11::module_& m);
void BindLoss(pybind11::module_& m);
void BindAlign(pybind11::module_& m);
void BindRasterCuda(pybind11::module_& m);  // only in builds with the CUDA backend
void BindLossCuda(pybind11::module_& m);    // only in builds with the CUDA backend
void BindAlignCuda(pybind11::module_& m);   // only in builds with the CUDA backend

// Shared by bind_loss.cc and bind_loss_cuda.cc: pointers (rendered colour, depth, alpha,
// observed colour, depth) and (color_weight, alpha_threshold, inlier_factor).
loss::TrackingLossInputs TrackingInputs(const std::array<uintptr_t, 5>& ptrs, int64_t pixels);
loss::TrackingLossParams TrackingParams(const std::array<float, 3>& params);

// Shared by bind_align.cc and bind_align_cuda.cc: one pyramid level as Python passes it,
// ((width, height, fx, fy, cx, cy), iterations, 15 pointers: live, reference 0, reference 1,
// each (intensity, depth, alpha, grad_x, grad_y), 0 = absent).
using AlignLevelSpec = std::tuple<std::array<double, 6>, int, std::array<uintptr_t, 15>>;
align::AlignProblem AlignProblemFrom(const std::vector<AlignLevelSpec>& levels,
                                     const std::vector<std::array<double, 16>>& references,
                                     const std::array<double, 16>& init,
                                     const align::AlignParams& params,
                                     const align::SolverSettings& solver);

// Shared by bind_align.cc and bind_align_cuda.cc: one pyramid level as Python passes it,
// (width, height, 5 pointers: intensity, depth, alpha, grad_x, grad_y; 0 = absent), and the
// source (colour, depth, alpha pointers) with its premultiplied flag.
using PyramidLevelSpec = std::tuple<int, int, std::array<uintptr_t, 5>>;
std::vector<align::PyramidPlanes> PyramidLevelsFrom(const std::vector<PyramidLevelSpec>& levels);
align::PyramidSource PyramidSourceFrom(const std::array<uintptr_t, 3>& source, bool premultiplied);

}  // namespace glc::bindings
