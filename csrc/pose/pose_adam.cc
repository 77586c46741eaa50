#include "pose/pose_adam.h"

#include <cmath>

#include "common/check.h"

namespace glc::pose {

void ValidatePoseAdamStep(const PoseAdamSettings& settings, int step) {
  for (int k = 0; k < 6; ++k)
    GLC_CHECK_ARG(std::isfinite(settings.learning_rates[k]) && settings.learning_rates[k] >= 0,
                  "pose Adam: learning rate ", k, " must be finite and >= 0, got ",
                  settings.learning_rates[k]);
  GLC_CHECK_ARG(settings.beta1 >= 0 && settings.beta1 < 1,
                "pose Adam: beta1 must be in [0, 1), got ", settings.beta1);
  GLC_CHECK_ARG(settings.beta2 >= 0 && settings.beta2 < 1,
                "pose Adam: beta2 must be in [0, 1), got ", settings.beta2);
  GLC_CHECK_ARG(settings.eps > 0 && std::isfinite(settings.eps),
                "pose Adam: eps must be finite and > 0, got ", settings.eps);
  GLC_CHECK_ARG(step >= 0, "pose Adam: step must be >= 0, got ", step);
}

void PoseAdamStepCpu(double* state, const float* grad_pose, int step,
                     const PoseAdamSettings& settings, float* next_pose, double* next_twist) {
  ValidatePoseAdamStep(settings, step);
  PoseAdamStep(state, grad_pose, step, settings, next_pose, next_twist);
}

}  // namespace glc::pose
