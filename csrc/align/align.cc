// The Gauss-Newton loop of the dense RGB-D aligner, shared by the CPU and CUDA backends.
//
// Per level, coarse to fine: evaluate the sums at X, solve (H + mu diag(H)) delta = -g in
// double (LDLT), clamp the step to the trust lengths, X <- exp(delta^) X; stop when the step
// is below the convergence lengths or the level's iterations are spent. One more evaluation
// at the final X on the finest level gives the returned H, the residual counts and the cost,
// so that the quality signal describes the pose that is returned, not the one before it.
#include "align/align.h"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

#include "common/check.h"
#include "common/se3_impl.h"

namespace glc::align {
namespace {

using Matrix4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Vector6 = Eigen::Matrix<double, 6, 1>;

Matrix4 ToMatrix(const std::array<double, 16>& a) { return Eigen::Map<const Matrix4>(a.data()); }

std::array<double, 16> FromMatrix(const Matrix4& m) {
  std::array<double, 16> a;
  Eigen::Map<Matrix4>(a.data()) = m;
  return a;
}

Matrix6 HessianFromSums(const double* sums) {
  Matrix6 h;
  int k = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = i; j < 6; ++j) {
      h(i, j) = sums[k];
      h(j, i) = sums[k];
      ++k;
    }
  return h;
}

bool IsRigid(const std::array<double, 16>& a) {
  const Matrix4 m = ToMatrix(a);
  if (!m.allFinite()) return false;
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  return (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 1e-3 &&
         std::abs(r.determinant() - 1.0) < 1e-3 && std::abs(m(3, 3) - 1.0) < 1e-9 &&
         m.row(3).head<3>().norm() < 1e-9;
}

void CheckImage(const AlignImage& image, const char* what, int level, bool reference) {
  GLC_CHECK_ARG(image.intensity != nullptr && image.depth != nullptr, "align: level ", level, " ",
                what, " needs intensity and depth");
  if (reference)
    GLC_CHECK_ARG(image.grad_x != nullptr && image.grad_y != nullptr, "align: level ", level, " ",
                  what, " needs grad_x and grad_y");
}

}  // namespace

void ValidateAlignProblem(const AlignProblem& problem) {
  GLC_CHECK_ARG(!problem.levels.empty(), "align: levels is empty");
  GLC_CHECK_ARG(problem.num_references >= 1 && problem.num_references <= kMaxReferences,
                "align: num_references must be 1 or 2, got ", problem.num_references);
  for (size_t l = 0; l < problem.levels.size(); ++l) {
    const AlignLevel& level = problem.levels[l];
    const LevelCamera& c = level.camera;
    GLC_CHECK_ARG(c.width >= 3 && c.height >= 3, "align: level ", l, " is ", c.width, "x", c.height,
                  "; at least 3x3 is needed");
    GLC_CHECK_ARG(std::isfinite(c.fx) && std::isfinite(c.fy) && c.fx > 0 && c.fy > 0 &&
                      std::isfinite(c.cx) && std::isfinite(c.cy),
                  "align: level ", l, " intrinsics must be finite with fx, fy > 0");
    GLC_CHECK_ARG(level.iterations >= 0, "align: level ", l, " iterations must be >= 0");
    CheckImage(level.live, "live", static_cast<int>(l), false);
    for (int r = 0; r < problem.num_references; ++r)
      CheckImage(level.references[r], r == 0 ? "reference 0" : "reference 1", static_cast<int>(l),
                 true);
  }
  GLC_CHECK_ARG(IsRigid(problem.init_cam_from_world),
                "align: init_cam_from_world is not a rigid transform");
  for (int r = 0; r < problem.num_references; ++r)
    GLC_CHECK_ARG(IsRigid(problem.reference_cam_from_world[r]), "align: reference ", r,
                  " cam_from_world is not a rigid transform");
  const AlignParams& p = problem.params;
  GLC_CHECK_ARG(p.photometric_weight >= 0 && std::isfinite(p.photometric_weight),
                "align: photometric_weight must be finite and >= 0");
  GLC_CHECK_ARG(p.intensity_sigma > 0 && p.depth_sigma_base > 0 && p.depth_sigma_quadratic >= 0,
                "align: intensity_sigma and depth_sigma_base must be > 0, "
                "depth_sigma_quadratic >= 0");
  GLC_CHECK_ARG(p.huber_geometric > 0 && p.huber_photometric > 0,
                "align: Huber thresholds must be > 0");
  GLC_CHECK_ARG(p.max_distance > 0 && p.max_depth > 0 && p.depth_jump > 0,
                "align: max_distance, max_depth and depth_jump must be > 0");
  const SolverSettings& s = problem.solver;
  GLC_CHECK_ARG(s.damping >= 0 && s.max_translation_step > 0 && s.max_rotation_step > 0,
                "align: damping must be >= 0 and the maximum steps > 0");
}

std::array<double, 16> Se3Exp(const std::array<double, 6>& twist) {
  std::array<double, 16> out;
  pose::Se3Exp(twist.data(), out.data());
  return out;
}

std::array<RigidTransform<float>, kMaxReferences> RefFromLive(const AlignProblem& problem,
                                                              const std::array<double, 16>& x) {
  std::array<RigidTransform<float>, kMaxReferences> out{};
  const Matrix4 live_from_world_inv = ToMatrix(x).inverse();
  for (int r = 0; r < problem.num_references; ++r) {
    const Matrix4 m = ToMatrix(problem.reference_cam_from_world[r]) * live_from_world_inv;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) out[r].r[3 * i + j] = static_cast<float>(m(i, j));
      out[r].t[i] = static_cast<float>(m(i, 3));
    }
  }
  return out;
}

AlignResult SolveAlignment(const AlignProblem& problem, const Evaluator& evaluate) {
  ValidateAlignProblem(problem);
  const SolverSettings& s = problem.solver;
  AlignResult result;
  std::array<double, 16> x = problem.init_cam_from_world;
  double sums[kSumCount];
  const int levels = static_cast<int>(problem.levels.size());
  for (int level = levels - 1; level >= 0; --level) {
    const int iterations = problem.levels[level].iterations;
    bool converged = false;
    for (int it = 0; it < iterations; ++it) {
      evaluate(level, x, sums);
      const double residuals = sums[kGeometricCount] + sums[kPhotometricCount];
      if (residuals < s.min_residuals) {
        result.failure = "level " + std::to_string(level) + ": only " +
                         std::to_string(static_cast<int64_t>(residuals)) + " residuals";
        break;
      }
      Matrix6 h = HessianFromSums(sums);
      const Vector6 g = Eigen::Map<const Vector6>(sums + kGradient);
      Matrix6 damped = h;
      damped.diagonal() *= 1.0 + s.damping;
      const Eigen::LDLT<Matrix6> ldlt(damped);
      Vector6 delta = -ldlt.solve(g);
      if (ldlt.info() != Eigen::Success || !delta.allFinite()) {
        result.failure = "level " + std::to_string(level) + ": singular normal equations";
        break;
      }
      const double t_norm = delta.head<3>().norm(), r_norm = delta.tail<3>().norm();
      const double shrink = std::min({1.0, s.max_translation_step / std::max(t_norm, 1e-300),
                                      s.max_rotation_step / std::max(r_norm, 1e-300)});
      delta *= shrink;
      std::array<double, 6> twist;
      for (int k = 0; k < 6; ++k) twist[k] = delta[k];
      x = FromMatrix(ToMatrix(Se3Exp(twist)) * ToMatrix(x));
      ++result.iterations;
      if (t_norm * shrink < s.min_translation_step && r_norm * shrink < s.min_rotation_step) {
        converged = true;
        break;
      }
    }
    if (level == 0) result.converged = converged;
    if (!result.failure.empty() && level > 0) result.failure.clear();  // finer levels may hold
  }
  // The quality of the returned pose, on the finest level.
  evaluate(0, x, sums);
  result.cam_from_world = x;
  const Matrix6 h = HessianFromSums(sums);
  Eigen::Map<Eigen::Matrix<double, 6, 6, Eigen::RowMajor>>(result.hessian.data()) = h;
  for (int k = 0; k < 6; ++k) result.gradient[k] = sums[kGradient + k];
  result.cost = sums[kCost];
  result.geometric_residuals = static_cast<int64_t>(sums[kGeometricCount]);
  result.photometric_residuals = static_cast<int64_t>(sums[kPhotometricCount]);
  result.live_pixels = static_cast<int64_t>(sums[kLivePixels]);
  result.secondary_pixels = static_cast<int64_t>(sums[kSecondaryPixels]);
  result.geometric_inliers = static_cast<int64_t>(sums[kGeometricInliers]);
  const Eigen::SelfAdjointEigenSolver<Matrix6> eigen(h, Eigen::EigenvaluesOnly);
  const double lo = eigen.eigenvalues()(0), hi = eigen.eigenvalues()(5);
  result.min_eigenvalue = lo;
  result.condition = lo > 0 ? hi / lo : std::numeric_limits<double>::infinity();
  return result;
}

}  // namespace glc::align
