// Aligner bindings: settings and results as classes; images cross as raw data pointers that
// glc_slam/align.py has checked for shape, dtype, device and contiguity. The GIL is released
// while the core runs.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>
#include <tuple>
#include <vector>

#include "align/align.h"
#include "bindings/bind.h"

namespace py = pybind11;

namespace glc::bindings {

namespace {

align::AlignImage Image(const uintptr_t* p) {
  align::AlignImage image;
  image.intensity = reinterpret_cast<const float*>(p[0]);
  image.depth = reinterpret_cast<const float*>(p[1]);
  image.alpha = reinterpret_cast<const float*>(p[2]);
  image.grad_x = reinterpret_cast<const float*>(p[3]);
  image.grad_y = reinterpret_cast<const float*>(p[4]);
  return image;
}

}  // namespace

align::AlignProblem AlignProblemFrom(const std::vector<AlignLevelSpec>& levels,
                                     const std::vector<std::array<double, 16>>& references,
                                     const std::array<double, 16>& init,
                                     const align::AlignParams& params,
                                     const align::SolverSettings& solver) {
  align::AlignProblem problem;
  problem.num_references = static_cast<int>(references.size());
  for (size_t r = 0; r < references.size() && r < align::kMaxReferences; ++r)
    problem.reference_cam_from_world[r] = references[r];
  problem.init_cam_from_world = init;
  problem.params = params;
  problem.solver = solver;
  for (const auto& [camera, iterations, ptrs] : levels) {
    align::AlignLevel level;
    level.camera.width = static_cast<int>(camera[0]);
    level.camera.height = static_cast<int>(camera[1]);
    level.camera.fx = static_cast<float>(camera[2]);
    level.camera.fy = static_cast<float>(camera[3]);
    level.camera.cx = static_cast<float>(camera[4]);
    level.camera.cy = static_cast<float>(camera[5]);
    level.iterations = iterations;
    level.live = Image(ptrs.data());
    for (int r = 0; r < align::kMaxReferences; ++r)
      level.references[r] = Image(ptrs.data() + 5 * (r + 1));
    problem.levels.push_back(level);
  }
  return problem;
}

std::vector<align::PyramidPlanes> PyramidLevelsFrom(const std::vector<PyramidLevelSpec>& levels) {
  std::vector<align::PyramidPlanes> out;
  for (const auto& [width, height, p] : levels) {
    align::PyramidPlanes planes;
    planes.width = width;
    planes.height = height;
    planes.intensity = reinterpret_cast<float*>(p[0]);
    planes.depth = reinterpret_cast<float*>(p[1]);
    planes.alpha = reinterpret_cast<float*>(p[2]);
    planes.grad_x = reinterpret_cast<float*>(p[3]);
    planes.grad_y = reinterpret_cast<float*>(p[4]);
    out.push_back(planes);
  }
  return out;
}

align::PyramidSource PyramidSourceFrom(const std::array<uintptr_t, 3>& source, bool premultiplied) {
  align::PyramidSource out;
  out.color = reinterpret_cast<const float*>(source[0]);
  out.depth = reinterpret_cast<const float*>(source[1]);
  out.alpha = reinterpret_cast<const float*>(source[2]);
  out.premultiplied = premultiplied;
  return out;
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
        return align::AlignCpu(AlignProblemFrom(levels, references, init, params, solver),
                               num_threads);
      },
      "levels: finest first, each ((width, height, fx, fy, cx, cy), iterations, 15 pointers: "
      "live (intensity, depth, alpha, grad_x, grad_y), then the same per reference); "
      "references: cam_from_world (row-major 16) per reference; init: the live "
      "cam_from_world.",
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "align_evaluate_cpu",
      [](const std::vector<AlignLevelSpec>& levels,
         const std::vector<std::array<double, 16>>& references, const std::array<double, 16>& x,
         const align::AlignParams& params, int level, int num_threads) {
        const align::AlignProblem problem =
            AlignProblemFrom(levels, references, x, params, align::SolverSettings{});
        align::ValidateAlignProblem(problem);
        std::array<double, align::kSumCount> sums{};
        align::EvaluateCpu(problem, level, x, sums.data(), num_threads);
        return sums;
      },
      "The sums of align_impl.h (SumIndex order) on one level at the live cam_from_world x.",
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "align_pyramid_cpu",
      [](const std::vector<PyramidLevelSpec>& levels, const std::array<uintptr_t, 3>& source,
         bool premultiplied, float depth_jump, int num_threads) {
        align::BuildPyramidCpu(PyramidSourceFrom(source, premultiplied), PyramidLevelsFrom(levels),
                               depth_jump, num_threads);
      },
      "levels: finest first, each (width, height, (intensity, depth, alpha, grad_x, grad_y) "
      "pointers); source: (colour (H, W, 3), depth, alpha) pointers; see pyramid_impl.h.",
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
