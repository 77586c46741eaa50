// CUDA aligner bindings (built only with the CUDA backend): device pointers checked by
// glc_slam/align.py; the workspace comes from torch's caching allocator.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>
#include <vector>

#include "align/align.h"
#include "bindings/bind.h"

namespace py = pybind11;

namespace glc::bindings {

void BindAlignCuda(py::module_& m) {
  m.def("align_workspace_bytes", &align::cuda::AlignWorkspaceBytes,
        "Device scratch bytes align_cuda needs.");

  m.def(
      "align_cuda",
      [](const std::vector<AlignLevelSpec>& levels,
         const std::vector<std::array<double, 16>>& references, const std::array<double, 16>& init,
         const align::AlignParams& params, const align::SolverSettings& solver, uintptr_t workspace,
         uintptr_t stream) {
        return align::cuda::AlignCuda(AlignProblemFrom(levels, references, init, params, solver),
                                      reinterpret_cast<void*>(workspace), stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "align_evaluate_cuda",
      [](const std::vector<AlignLevelSpec>& levels,
         const std::vector<std::array<double, 16>>& references, const std::array<double, 16>& x,
         const align::AlignParams& params, int level, uintptr_t workspace, uintptr_t stream) {
        const align::AlignProblem problem =
            AlignProblemFrom(levels, references, x, params, align::SolverSettings{});
        align::ValidateAlignProblem(problem);
        std::array<double, align::kSumCount> sums{};
        align::cuda::EvaluateCuda(problem, level, x, sums.data(),
                                  reinterpret_cast<void*>(workspace), stream);
        return sums;
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "align_pyramid_cuda",
      [](const std::vector<PyramidLevelSpec>& levels, const std::array<uintptr_t, 3>& source,
         bool premultiplied, float depth_jump, uintptr_t stream) {
        align::cuda::BuildPyramidCuda(PyramidSourceFrom(source, premultiplied),
                                      PyramidLevelsFrom(levels), depth_jump, stream);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
