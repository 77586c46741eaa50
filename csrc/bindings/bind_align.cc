// Aligner bindings (CPU backend): settings and results as classes; images cross as TensorArgs
// (tensor_arg.h) in the groups of align_args.h, the same for the CUDA backend
// (bind_align_cuda.cc) but for the last arguments. The GIL is released while the core runs.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <tuple>
#include <vector>

#include "align/align.h"
#include "bindings/align_args.h"
#include "bindings/bind.h"
#include "common/check.h"

namespace py = pybind11;

namespace glc::bindings {

namespace {
constexpr auto kCpu = TensorChecker::Backend::kCpu;
}

void BindAlign(py::module_& m) {
  py::class_<align::AlignParams>(m, "AlignParams")
      .def(py::init<>())
      .def_readwrite("photometric_weight", &align::AlignParams::photometric_weight)
      .def_readwrite("intensity_sigma", &align::AlignParams::intensity_sigma)
      .def_readwrite("depth_sigma_base", &align::AlignParams::depth_sigma_base)
      .def_readwrite("depth_sigma_quadratic", &align::AlignParams::depth_sigma_quadratic)
      .def_readwrite("huber_geometric", &align::AlignParams::huber_geometric)
      .def_readwrite("huber_photometric", &align::AlignParams::huber_photometric)
      .def_readwrite("max_distance", &align::AlignParams::max_distance)
      .def_readwrite("min_alpha", &align::AlignParams::min_alpha)
      .def_readwrite("max_depth", &align::AlignParams::max_depth)
      .def_readwrite("depth_jump", &align::AlignParams::depth_jump);

  py::class_<align::SolverSettings>(m, "AlignSolverSettings")
      .def(py::init<>())
      .def_readwrite("damping", &align::SolverSettings::damping)
      .def_readwrite("min_translation_step", &align::SolverSettings::min_translation_step)
      .def_readwrite("min_rotation_step", &align::SolverSettings::min_rotation_step)
      .def_readwrite("max_translation_step", &align::SolverSettings::max_translation_step)
      .def_readwrite("max_rotation_step", &align::SolverSettings::max_rotation_step)
      .def_readwrite("min_residuals", &align::SolverSettings::min_residuals);

  py::class_<align::AlignResult>(m, "AlignResult")
      .def_readonly("cam_from_world", &align::AlignResult::cam_from_world)
      .def_readonly("hessian", &align::AlignResult::hessian)
      .def_readonly("gradient", &align::AlignResult::gradient)
      .def_readonly("cost", &align::AlignResult::cost)
      .def_readonly("geometric_residuals", &align::AlignResult::geometric_residuals)
      .def_readonly("photometric_residuals", &align::AlignResult::photometric_residuals)
      .def_readonly("live_pixels", &align::AlignResult::live_pixels)
      .def_readonly("secondary_pixels", &align::AlignResult::secondary_pixels)
      .def_readonly("geometric_inliers", &align::AlignResult::geometric_inliers)
      .def_readonly("condition", &align::AlignResult::condition)
      .def_readonly("min_eigenvalue", &align::AlignResult::min_eigenvalue)
      .def_readonly("iterations", &align::AlignResult::iterations)
      .def_readonly("converged", &align::AlignResult::converged)
      .def_readonly("failure", &align::AlignResult::failure);

  m.def("align_sum_count", [] { return align::kSumCount; });

  m.def(
      "align_cpu",
      [](const std::vector<AlignLevelSpec>& levels,
         const std::vector<std::array<double, 16>>& references, const std::array<double, 16>& init,
         const align::AlignParams& params, const align::SolverSettings& solver, int num_threads) {
        TensorChecker check(kCpu);
        return align::AlignCpu(AlignProblemFrom(check, levels, references, init, params, solver),
                               num_threads);
      },
      "levels: finest first, each ((width, height, fx, fy, cx, cy), iterations, 15 TensorArgs "
      "or None: live (intensity, depth, alpha, grad_x, grad_y), then the same per reference); "
      "references: cam_from_world (row-major 16) per reference; init: the live "
      "cam_from_world.",
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "align_evaluate_cpu",
      [](const std::vector<AlignLevelSpec>& levels,
         const std::vector<std::array<double, 16>>& references, const std::array<double, 16>& x,
         const align::AlignParams& params, int level, int num_threads) {
        TensorChecker check(kCpu);
        const align::AlignProblem problem =
            AlignProblemFrom(check, levels, references, x, params, align::SolverSettings{});
        align::ValidateAlignProblem(problem);
        std::array<double, align::kSumCount> sums{};
        align::EvaluateCpu(problem, level, x, sums.data(), num_threads);
        return sums;
      },
      "The sums of align_impl.h (SumIndex order) on one level at the live cam_from_world x.",
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "align_pyramid_cpu",
      [](const std::vector<PyramidLevelSpec>& levels, const std::array<MaybeTensor, 3>& source,
         bool premultiplied, float depth_jump, int num_threads) {
        GLC_CHECK_ARG(!levels.empty(), "align_pyramid: no levels");
        TensorChecker check(kCpu);
        const auto& [width, height, planes] = levels.front();
        align::BuildPyramidCpu(PyramidSourceFrom(check, source, width, height, premultiplied),
                               PyramidLevelsFrom(check, levels), depth_jump, num_threads);
      },
      "levels: finest first, each (width, height, (intensity, depth, alpha, grad_x, grad_y) "
      "TensorArgs or None); source: (colour (H, W, 3), depth, alpha); see pyramid_impl.h.",
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
