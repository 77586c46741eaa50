// The dense RGB-D aligner's math (align_impl.h): residual Jacobians against central
// differences in double, the exponential map, Huber, the normal of a plane, the solver on a
// case with a closed-form answer, and argument checks.
#include "align/align.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace glc::align {
namespace {

using Matrix4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;

constexpr int kWidth = 64, kHeight = 48;

LevelCamera Camera() {
  LevelCamera c;
  c.width = kWidth;
  c.height = kHeight;
  c.fx = 50.0f;
  c.fy = 52.0f;
  c.cx = 31.5f;
  c.cy = 23.5f;
  return c;
}

// A tilted plane n . X = d seen by the reference camera (at the origin), with intensity
// linear in the pixel coordinates, so that bilinear sampling and its gradient are exact and
// point-to-plane distances do not depend on which pixel a point is associated with.
struct PlaneReference {
  std::vector<float> depth, intensity, grad_x, grad_y;
  Eigen::Vector3d normal = Eigen::Vector3d(0.2, -0.1, -1.0).normalized();
  double offset = -2.0;                              // n . X = offset
  double ix = 1.0 / 256, iy = -1.0 / 512, i0 = 0.5;  // exact in float

  PlaneReference() {
    const LevelCamera c = Camera();
    for (int y = 0; y < kHeight; ++y)
      for (int x = 0; x < kWidth; ++x) {
        const Eigen::Vector3d ray((x - c.cx) / c.fx, (y - c.cy) / c.fy, 1.0);
        depth.push_back(static_cast<float>(offset / normal.dot(ray)));
        intensity.push_back(static_cast<float>(i0 + ix * x + iy * y));
        grad_x.push_back(static_cast<float>(ix));
        grad_y.push_back(static_cast<float>(iy));
      }
  }
  AlignImage Image() const {
    AlignImage image;
    image.intensity = intensity.data();
    image.depth = depth.data();
    image.grad_x = grad_x.data();
    image.grad_y = grad_y.data();
    return image;
  }
};

AlignParams Params() {
  AlignParams p;
  p.max_distance = 0.5f;
  p.depth_jump = 0.5f;
  return p;
}

Matrix4 ToMatrix(const std::array<double, 16>& a) { return Eigen::Map<const Matrix4>(a.data()); }

std::array<double, 16> FromMatrix(const Matrix4& m) {
  std::array<double, 16> a;
  Eigen::Map<Matrix4>(a.data()) = m;
  return a;
}

RigidTransform<double> RefFromLiveDouble(const Matrix4& cam_from_world_live) {
  const Matrix4 m = cam_from_world_live.inverse();  // reference at the world origin
  RigidTransform<double> out;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out.r[3 * i + j] = m(i, j);
    out.t[i] = m(i, 3);
  }
  return out;
}

Matrix4 LivePose() {
  Eigen::Affine3d a = Eigen::Affine3d::Identity();
  a.rotate(Eigen::AngleAxisd(0.03, Eigen::Vector3d(0.3, 1.0, -0.2).normalized()));
  a.pretranslate(Eigen::Vector3d(0.02, -0.01, 0.03));
  return a.matrix();
}

TEST(AlignMath, ResidualJacobiansMatchCentralDifferences) {
  const PlaneReference plane;
  const AlignImage ref = plane.Image();
  const LevelCamera cam = Camera();
  const AlignParams params = Params();
  const Matrix4 x = LivePose();
  const double live_point[3][3] = {{0.1, -0.05, 1.9}, {-0.3, 0.2, 2.2}, {0.25, 0.1, 2.05}};
  for (const auto& pt : live_point) {
    const double p[3] = {pt[0], pt[1], pt[2]};
    const double i_live = 0.45;
    const PixelResiduals<double> at =
        PixelAgainstReference<double>(cam, ref, RefFromLiveDouble(x), p, i_live, params);
    ASSERT_TRUE(at.covered);
    ASSERT_TRUE(at.geometric.valid);
    ASSERT_TRUE(at.photometric.valid);
    const double eps = 1e-6;
    for (int k = 0; k < 6; ++k) {
      std::array<double, 6> step{};
      step[k] = eps;
      const Matrix4 plus = ToMatrix(Se3Exp(step)) * x;
      step[k] = -eps;
      const Matrix4 minus = ToMatrix(Se3Exp(step)) * x;
      const auto rp =
          PixelAgainstReference<double>(cam, ref, RefFromLiveDouble(plus), p, i_live, params);
      const auto rm =
          PixelAgainstReference<double>(cam, ref, RefFromLiveDouble(minus), p, i_live, params);
      const double dg = (rp.geometric.r - rm.geometric.r) / (2 * eps);
      const double dp = (rp.photometric.r - rm.photometric.r) / (2 * eps);
      EXPECT_NEAR(at.geometric.jacobian[k], dg, 1e-6 * (1 + std::abs(dg))) << "twist " << k;
      EXPECT_NEAR(at.photometric.jacobian[k], dp, 1e-6 * (1 + std::abs(dp))) << "twist " << k;
    }
  }
}

TEST(AlignMath, PlaneNormalIsExactAndFacesTheCamera) {
  const PlaneReference plane;
  double s[3], n[3];
  ASSERT_TRUE(ReferencePointNormal<double>(Camera(), plane.depth.data(), 20, 30, Params(), s, n));
  const Eigen::Vector3d normal(n[0], n[1], n[2]);
  EXPECT_NEAR(std::abs(normal.dot(plane.normal)), 1.0, 1e-6);
  EXPECT_LT(normal.dot(Eigen::Vector3d(s[0], s[1], s[2])), 0.0);
  EXPECT_NEAR(plane.normal.dot(Eigen::Vector3d(s[0], s[1], s[2])), plane.offset, 1e-5);
  EXPECT_FALSE(ReferencePointNormal<double>(Camera(), plane.depth.data(), 0, 30, Params(), s, n));
}

TEST(AlignMath, ExponentialMapOfRotationAndTranslation) {
  const double angle = 0.7;
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, -1).normalized();
  std::array<double, 6> twist{0.0, 0.0, 0.0, angle * axis.x(), angle * axis.y(), angle * axis.z()};
  const Matrix4 r = ToMatrix(Se3Exp(twist));
  const Eigen::Matrix3d expected = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  EXPECT_LT((r.topLeftCorner<3, 3>() - expected).norm(), 1e-12);
  // A pure translation twist translates by v.
  const Matrix4 t = ToMatrix(Se3Exp({0.1, -0.2, 0.3, 0.0, 0.0, 0.0}));
  EXPECT_NEAR(t(0, 3), 0.1, 1e-15);
  EXPECT_NEAR(t(2, 3), 0.3, 1e-15);
  // Small angles use the series: continuous across the switch.
  const Matrix4 a = ToMatrix(Se3Exp({0.1, 0.2, 0.3, 0.0, 0.999999e-2, 0.0}));
  const Matrix4 b = ToMatrix(Se3Exp({0.1, 0.2, 0.3, 0.0, 1.000001e-2, 0.0}));
  EXPECT_LT((a - b).norm(), 1e-7);
}

TEST(AlignMath, HuberValueAndWeight) {
  double w;
  EXPECT_DOUBLE_EQ(Huber(2.0, 3.0, &w), 2.0);
  EXPECT_DOUBLE_EQ(w, 1.0);
  EXPECT_DOUBLE_EQ(Huber(-6.0, 3.0, &w), 3.0 * (6.0 - 1.5));
  EXPECT_DOUBLE_EQ(w, 0.5);
}

// A live frame that sees the reference plane from the reference pose itself: the plane fixes
// three of the six degrees of freedom and the linear intensity two more, so the solver must
// stay at the true pose (zero residuals) and report a singular sixth direction.
TEST(AlignSolver, StaysAtTheTruePoseAndReportsTheMissingDirection) {
  const PlaneReference plane;
  AlignProblem problem;
  AlignLevel level;
  level.camera = Camera();
  level.live.intensity = plane.intensity.data();
  level.live.depth = plane.depth.data();
  level.references[0] = plane.Image();
  level.iterations = 5;
  problem.levels.push_back(level);
  problem.params = Params();
  problem.reference_cam_from_world[0] = FromMatrix(Matrix4::Identity());
  problem.init_cam_from_world = FromMatrix(Matrix4::Identity());
  const AlignResult result = AlignCpu(problem, 2);
  EXPECT_LT((ToMatrix(result.cam_from_world) - Matrix4::Identity()).norm(), 1e-4);
  EXPECT_NEAR(result.cost, 0.0, 1e-6);
  EXPECT_EQ(result.live_pixels, kWidth * kHeight);
  EXPECT_GT(result.geometric_residuals, (kWidth - 2) * (kHeight - 2) * 9 / 10);
  EXPECT_GT(result.condition, 1e6);  // one direction is unobserved
}

TEST(AlignSolver, RejectsBadArguments) {
  const PlaneReference plane;
  AlignProblem problem;
  AlignLevel level;
  level.camera = Camera();
  level.live.intensity = plane.intensity.data();
  level.live.depth = plane.depth.data();
  level.references[0] = plane.Image();
  problem.levels.push_back(level);
  problem.reference_cam_from_world[0] = FromMatrix(Matrix4::Identity());
  problem.init_cam_from_world = FromMatrix(2.0 * Matrix4::Identity());
  EXPECT_THROW(AlignCpu(problem, 1), std::invalid_argument);  // not rigid
  problem.init_cam_from_world = FromMatrix(Matrix4::Identity());
  problem.levels[0].references[0].grad_x = nullptr;
  EXPECT_THROW(AlignCpu(problem, 1), std::invalid_argument);
  problem.levels[0].references[0].grad_x = plane.grad_x.data();
  problem.params.intensity_sigma = 0.0f;
  EXPECT_THROW(AlignCpu(problem, 1), std::invalid_argument);
  problem.params = Params();
  problem.levels.clear();
  EXPECT_THROW(AlignCpu(problem, 1), std::invalid_argument);
}

}  // namespace
}  // namespace glc::align
