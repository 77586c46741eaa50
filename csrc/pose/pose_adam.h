// Public API of the device-side pose step (the math: pose_adam_impl.h): one call per
// optimiser iteration, no host read-back on either backend.
#pragma once

#include <cstdint>

#include "pose/pose_adam_impl.h"

namespace glc::pose {

// Throws std::invalid_argument naming the setting (or the step) when one is out of range.
void ValidatePoseAdamStep(const PoseAdamSettings& settings, int step);

// Arrays: state (kStateSize) float64, grad_pose (16) float32, next_pose (16) float32,
// next_twist (6) float64, all in host memory for the CPU and on one GPU for CUDA.
void PoseAdamStepCpu(double* state, const float* grad_pose, int step,
                     const PoseAdamSettings& settings, float* next_pose, double* next_twist);

namespace cuda {

// Queued on `stream` (one single-thread kernel); returns without waiting for it.
void PoseAdamStepCuda(double* state, const float* grad_pose, int step,
                      const PoseAdamSettings& settings, float* next_pose, double* next_twist,
                      uintptr_t stream);

}  // namespace cuda
}  // namespace glc::pose
