#pragma once

#include <pybind11/pybind11.h>

#include <array>
#include <cstdint>

#include "loss/tracking_loss.h"

namespace glc::bindings {

void BindBuildInfo(pybind11::module_& m);
void BindRaster(pybind11::module_& m);
void BindPoseGraph(pybind11::module_& m);
void BindLoss(pybind11::module_& m);
void BindRasterCuda(pybind11::module_& m);  // only in builds with the CUDA backend
void BindLossCuda(pybind11::module_& m);    // only in builds with the CUDA backend

// Shared by bind_loss.cc and bind_loss_cuda.cc: pointers (rendered colour, depth, alpha,
// observed colour, depth) and (color_weight, alpha_threshold, inlier_factor).
loss::TrackingLossInputs TrackingInputs(const std::array<uintptr_t, 5>& ptrs, int64_t pixels);
loss::TrackingLossParams TrackingParams(const std::array<float, 3>& params);

}  // namespace glc::bindings
