#include "bindings/align_args.h"

#include "common/check.h"

namespace glc::bindings {

namespace {

// Plane names for the checker's messages: level l, image (live / reference r), plane.
constexpr const char* kPlaneNames[3][5] = {
    {"live intensity", "live depth", "live alpha", "live grad_x", "live grad_y"},
    {"reference 0 intensity", "reference 0 depth", "reference 0 alpha", "reference 0 grad_x",
     "reference 0 grad_y"},
    {"reference 1 intensity", "reference 1 depth", "reference 1 alpha", "reference 1 grad_x",
     "reference 1 grad_y"},
};
constexpr const char* kPyramidNames[5] = {"intensity", "depth", "alpha", "grad_x", "grad_y"};

align::AlignImage Image(TensorChecker& check, const MaybeTensor* planes, int image, int width,
                        int height) {
  const auto plane = [&](int k) {
    return check.Optional<const float>(planes[k], kPlaneNames[image][k], {height, width});
  };
  align::AlignImage out;
  out.intensity = plane(0);
  out.depth = plane(1);
  out.alpha = plane(2);
  out.grad_x = plane(3);
  out.grad_y = plane(4);
  return out;
}

}  // namespace

align::AlignProblem AlignProblemFrom(TensorChecker& check,
                                     const std::vector<AlignLevelSpec>& levels,
                                     const std::vector<std::array<double, 16>>& references,
                                     const std::array<double, 16>& init,
                                     const align::AlignParams& params,
                                     const align::SolverSettings& solver) {
  GLC_CHECK_ARG(references.size() <= align::kMaxReferences, "align: at most ",
                align::kMaxReferences, " references, got ", references.size());
  align::AlignProblem problem;
  problem.num_references = static_cast<int>(references.size());
  for (size_t r = 0; r < references.size(); ++r)
    problem.reference_cam_from_world[r] = references[r];
  problem.init_cam_from_world = init;
  problem.params = params;
  problem.solver = solver;
  for (const auto& [camera, iterations, planes] : levels) {
    align::AlignLevel level;
    level.camera.width = static_cast<int>(camera[0]);
    level.camera.height = static_cast<int>(camera[1]);
    level.camera.fx = static_cast<float>(camera[2]);
    level.camera.fy = static_cast<float>(camera[3]);
    level.camera.cx = static_cast<float>(camera[4]);
    level.camera.cy = static_cast<float>(camera[5]);
    level.iterations = iterations;
    const int w = level.camera.width, h = level.camera.height;
    level.live = Image(check, planes.data(), 0, w, h);
    for (int r = 0; r < align::kMaxReferences; ++r)
      level.references[r] = Image(check, planes.data() + 5 * (r + 1), r + 1, w, h);
    problem.levels.push_back(level);
  }
  return problem;
}

std::vector<align::PyramidPlanes> PyramidLevelsFrom(TensorChecker& check,
                                                    const std::vector<PyramidLevelSpec>& levels) {
  std::vector<align::PyramidPlanes> out;
  for (const auto& [width, height, p] : levels) {
    const auto plane = [&](int k) {
      return check.Optional<float>(p[k], kPyramidNames[k], {height, width});
    };
    align::PyramidPlanes planes;
    planes.width = width;
    planes.height = height;
    planes.intensity = plane(0);
    planes.depth = plane(1);
    planes.alpha = plane(2);
    planes.grad_x = plane(3);
    planes.grad_y = plane(4);
    out.push_back(planes);
  }
  return out;
}

align::PyramidSource PyramidSourceFrom(TensorChecker& check,
                                       const std::array<MaybeTensor, 3>& source, int width,
                                       int height, bool premultiplied) {
  align::PyramidSource out;
  out.color = check.Required<const float>(source[0], "source color", {height, width, 3});
  out.depth = check.Required<const float>(source[1], "source depth", {height, width});
  out.alpha = check.Optional<const float>(source[2], "source alpha", {height, width});
  out.premultiplied = premultiplied;
  return out;
}

}  // namespace glc::bindings
