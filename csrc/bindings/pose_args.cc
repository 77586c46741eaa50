#include "bindings/pose_args.h"

namespace glc::bindings {

PoseStepArrays PoseStepArraysFrom(TensorChecker& check, const PoseStepArgs& args) {
  PoseStepArrays out;
  out.state = check.Required<double>(args[0], "state", {pose::kStateSize});
  out.grad_pose = check.Required<const float>(args[1], "grad_pose", {4, 4});
  out.next_pose = check.Required<float>(args[2], "next_pose", {4, 4});
  out.next_twist = check.Required<double>(args[3], "next_twist", {6});
  return out;
}

pose::PoseAdamSettings PoseAdamSettingsFrom(const std::array<double, 6>& learning_rates,
                                            const std::array<double, 3>& adam) {
  pose::PoseAdamSettings settings;
  for (int k = 0; k < 6; ++k) settings.learning_rates[k] = learning_rates[k];
  settings.beta1 = adam[0];
  settings.beta2 = adam[1];
  settings.eps = adam[2];
  return settings;
}

}  // namespace glc::bindings
