// Public API of the dense RGB-D aligner (the model: align_impl.h): Gauss-Newton over an image
// pyramid, coarse to fine, of the live frame against one or two reference views.
//
// The solver loop (align.cc) is shared by both backends; a backend only evaluates the sums
// of align_impl.h (kSumCount numbers) at a pose. On the GPU that is two kernels and one
// 264-byte read-back per iteration; the 6x6 solve runs on the host in double.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "align/align_impl.h"

namespace glc::align {

inline constexpr int kMaxReferences = 2;

// One pyramid level: the live frame and the references at the same size and intrinsics.
struct AlignLevel {
  LevelCamera camera;
  AlignImage live;                                    // intensity, depth
  std::array<AlignImage, kMaxReferences> references;  // intensity, depth, grad_x, grad_y, alpha?
  int iterations = 0;                                 // Gauss-Newton steps at most
};

struct SolverSettings {
  double damping = 1e-4;               // mu of (H + mu diag(H)) delta = -g
  double min_translation_step = 1e-5;  // metres: below (and rotation below): converged
  double min_rotation_step = 1e-5;     // radians
  double max_translation_step = 0.2;   // metres per step; longer steps are scaled down
  double max_rotation_step = 0.2;      // radians per step
  int min_residuals = 60;              // fewer: the level is not solved (too little data)
};

struct AlignProblem {
  std::vector<AlignLevel> levels;  // finest first (index 0); solved from the last to the first
  int num_references = 1;
  std::array<std::array<double, 16>, kMaxReferences> reference_cam_from_world{};  // row-major
  std::array<double, 16> init_cam_from_world{};                                   // row-major
  AlignParams params;
  SolverSettings solver;
};

struct AlignResult {
  std::array<double, 16> cam_from_world{};  // row-major
  // At the returned pose, on the finest level: H (the pose's information in the left-twist
  // coordinates (v, w) of align_impl.h), g and the other sums.
  std::array<double, 36> hessian{};
  std::array<double, 6> gradient{};
  double cost = 0.0;
  int64_t geometric_residuals = 0;
  int64_t photometric_residuals = 0;
  int64_t live_pixels = 0;
  int64_t secondary_pixels = 0;
  int64_t geometric_inliers = 0;  // ICP residuals within the Huber threshold
  double condition = 0.0;         // largest / smallest eigenvalue of H (inf when singular)
  double min_eigenvalue = 0.0;    // of H
  int iterations = 0;             // steps taken over all levels
  bool converged = false;         // the finest level stopped on a small step
  std::string failure;            // empty, or why a level could not be solved
};

// Argument checks with a sentence naming the argument (std::invalid_argument).
void ValidateAlignProblem(const AlignProblem& problem);

// ref_from_live for every reference, from cam_from_world of the live camera.
std::array<RigidTransform<float>, kMaxReferences> RefFromLive(const AlignProblem& problem,
                                                              const std::array<double, 16>& x);

// exp(delta^) for delta = (v, w), row-major 4x4.
std::array<double, 16> Se3Exp(const std::array<double, 6>& twist);

// The sums of align_impl.h on one level at one live pose (written to sums, kSumCount).
using Evaluator =
    std::function<void(int level, const std::array<double, 16>& cam_from_world, double* sums)>;

// The Gauss-Newton loop over the levels with a backend's evaluator.
AlignResult SolveAlignment(const AlignProblem& problem, const Evaluator& evaluate);

// CPU reference.
void EvaluateCpu(const AlignProblem& problem, int level, const std::array<double, 16>& x,
                 double* sums, int num_threads);
AlignResult AlignCpu(const AlignProblem& problem, int num_threads);

namespace cuda {

// Device scratch AlignCuda needs (the caller allocates it).
size_t AlignWorkspaceBytes();

// Images are device pointers; the result comes back to the host (one read-back per step).
void EvaluateCuda(const AlignProblem& problem, int level, const std::array<double, 16>& x,
                  double* sums, void* workspace, uintptr_t stream);
AlignResult AlignCuda(const AlignProblem& problem, void* workspace, uintptr_t stream);

}  // namespace cuda
}  // namespace glc::align
