// CUDA pose-step binding (built only with the CUDA backend): the arguments of bind_pose.cc,
// checked the same way, then the stream.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>

#include "bindings/bind.h"
#include "bindings/pose_args.h"

namespace py = pybind11;

namespace glc::bindings {

void BindPoseCuda(py::module_& m) {
  m.def(
      "pose_adam_step_cuda",
      [](const PoseStepArgs& arrays, int step, const std::array<double, 6>& learning_rates,
         const std::array<double, 3>& adam, uintptr_t stream) {
        TensorChecker check(TensorChecker::Backend::kCuda);
        const PoseStepArrays a = PoseStepArraysFrom(check, arrays);
        pose::cuda::PoseAdamStepCuda(a.state, a.grad_pose, step,
                                     PoseAdamSettingsFrom(learning_rates, adam), a.next_pose,
                                     a.next_twist, stream);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
