// CUDA backend of the pose step: the step of pose_adam_impl.h in one thread. It is six numbers
// of work; what it saves is the host's wait for the gradient and the upload of the next pose
// in every iteration of the render-loss tracker.
#include "common/cuda_helpers.cuh"
#include "pose/pose_adam.h"

namespace glc::pose::cuda {
namespace {

__global__ void PoseAdamStepKernel(double* state, const float* grad_pose, int step,
                                   PoseAdamSettings settings, float* next_pose,
                                   double* next_twist) {
  PoseAdamStep(state, grad_pose, step, settings, next_pose, next_twist);
}

}  // namespace

void PoseAdamStepCuda(double* state, const float* grad_pose, int step,
                      const PoseAdamSettings& settings, float* next_pose, double* next_twist,
                      uintptr_t stream) {
  ValidatePoseAdamStep(settings, step);
  PoseAdamStepKernel<<<1, 1, 0, reinterpret_cast<cudaStream_t>(stream)>>>(
      state, grad_pose, step, settings, next_pose, next_twist);
  glc::cuda::CheckCuda(cudaGetLastError(), "pose Adam step");
}

}  // namespace glc::pose::cuda
