// CUDA aligner bindings (built only with the CUDA backend): the arguments of bind_align.cc,
// checked the same way, then the workspace (torch's caching allocator) and the stream.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>
#include <vector>

#include "align/align.h"
#include "bindings/align_args.h"
#include "bindings/bind.h"
#include "common/check.h"

namespace py = pybind11;

namespace glc::bindings {

namespace {
constexpr auto kCuda = TensorChecker::Backend::kCuda;
}

void BindAlignCuda(py::module_& m) {
  m.def("align_workspace_bytes", &align::cuda::AlignWorkspaceBytes,
        "Device scratch bytes align_cuda needs.");

  m.def(
      "align_cuda",
      [](const std::vector<AlignLevelSpec>& levels,
         const std::vector<std::array<double, 16>>& references, const std::array<double, 16>& init,
         const align::AlignParams& params, const align::SolverSettings& solver,
         const MaybeTensor& workspace, uintptr_t stream) {
        TensorChecker check(kCuda);
        const align::AlignProblem problem =
            AlignProblemFrom(check, levels, references, init, params, solver);
        void* scratch = check.Workspace(workspace, "workspace", align::cuda::AlignWorkspaceBytes());
        return align::cuda::AlignCuda(problem, scratch, stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "align_evaluate_cuda",
      [](const std::vector<AlignLevelSpec>& levels,
         const std::vector<std::array<double, 16>>& references, const std::array<double, 16>& x,
         const align::AlignParams& params, int level, const MaybeTensor& workspace,
         uintptr_t stream) {
        TensorChecker check(kCuda);
        const align::AlignProblem problem =
            AlignProblemFrom(check, levels, references, x, params, align::SolverSettings{});
        align::ValidateAlignProblem(problem);
        void* scratch = check.Workspace(workspace, "workspace", align::cuda::AlignWorkspaceBytes());
        std::array<double, align::kSumCount> sums{};
        align::cuda::EvaluateCuda(problem, level, x, sums.data(), scratch, stream);
        return sums;
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "align_pyramid_cuda",
      [](const std::vector<PyramidLevelSpec>& levels, const std::array<MaybeTensor, 3>& source,
         bool premultiplied, float depth_jump, uintptr_t stream) {
        GLC_CHECK_ARG(!levels.empty(), "align_pyramid: no levels");
        TensorChecker check(kCuda);
        const auto& [width, height, planes] = levels.front();
        align::cuda::BuildPyramidCuda(
            PyramidSourceFrom(check, source, width, height, premultiplied),
            PyramidLevelsFrom(check, levels), depth_jump, stream);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
