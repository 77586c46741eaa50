// The pose step's arguments as both backends' bindings receive them (tensor_arg.h): arrays
// (state (36,) float64, grad_pose (4, 4) float32, next_pose (4, 4) float32, next_twist (6,)
// float64), the six learning rates and (beta1, beta2, eps).
#pragma once

#include <array>

#include "bindings/tensor_arg.h"
#include "pose/pose_adam.h"

namespace glc::bindings {

using PoseStepArgs = std::array<MaybeTensor, 4>;

struct PoseStepArrays {
  double* state = nullptr;
  const float* grad_pose = nullptr;
  float* next_pose = nullptr;
  double* next_twist = nullptr;
};

PoseStepArrays PoseStepArraysFrom(TensorChecker& check, const PoseStepArgs& args);
pose::PoseAdamSettings PoseAdamSettingsFrom(const std::array<double, 6>& learning_rates,
                                            const std::array<double, 3>& adam);

}  // namespace glc::bindings
