// Pose-step bindings (CPU backend), with the argument groups of pose_args.h, the same for the
// CUDA backend (bind_pose_cuda.cc) but for the stream there; and the state's layout.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>

#include "bindings/bind.h"
#include "bindings/pose_args.h"

namespace py = pybind11;

namespace glc::bindings {

void BindPose(py::module_& m) {
  py::dict layout;
  layout["twist"] = pose::kTwist;
  layout["first_moment"] = pose::kFirstMoment;
  layout["second_moment"] = pose::kSecondMoment;
  layout["steps"] = pose::kSteps;
  layout["stopped"] = pose::kStopped;
  layout["init"] = pose::kInit;
  layout["size"] = pose::kStateSize;
  m.attr("POSE_ADAM_STATE") = layout;

  m.def(
      "pose_adam_step_cpu",
      [](const PoseStepArgs& arrays, int step, const std::array<double, 6>& learning_rates,
         const std::array<double, 3>& adam) {
        TensorChecker check(TensorChecker::Backend::kCpu);
        const PoseStepArrays a = PoseStepArraysFrom(check, arrays);
        pose::PoseAdamStepCpu(a.state, a.grad_pose, step,
                              PoseAdamSettingsFrom(learning_rates, adam), a.next_pose,
                              a.next_twist);
      },
      "arrays: (state, grad_pose, next_pose, next_twist); adam: (beta1, beta2, eps).",
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
