// The projection and its backward (raster_impl.h) against central differences in double.
#include <gtest/gtest.h>

#include <random>

#include "raster/raster_impl.h"
#include "test_scene.h"

namespace glc::raster {
namespace {

using testing::TestCamera;

struct Inputs {
  double mean[3], quat[4], log_scale[3], logit;
  Camera<double> camera;
};

// The scalar L = G . projection(inputs) whose gradient ProjectGaussianBackward returns.
double Loss(const Inputs& in, const ProjectedGrad<double>& G) {
  const Projected<double> p = ProjectGaussian(in.mean, in.quat, in.log_scale, in.logit, in.camera);
  return G.u * p.u + G.v * p.v + G.a * p.a + G.b * p.b + G.c * p.c + G.depth * p.depth +
         G.opacity * p.opacity;
}

class ProjectionGradient : public ::testing::TestWithParam<unsigned> {};

TEST_P(ProjectionGradient, MatchesCentralDifferences) {
  std::mt19937 rng(GetParam());
  std::uniform_real_distribution<double> u(-1, 1);
  Inputs in;
  in.camera = TestCamera<double>(64, 48);
  for (double& m : in.mean) m = 0.4 * u(rng);
  in.mean[2] = 2.0 + 0.5 * u(rng);
  for (double& q : in.quat) q = u(rng);
  for (double& s : in.log_scale) s = -1.5 + 0.5 * u(rng);
  in.logit = u(rng);
  ProjectedGrad<double> G;
  G.u = u(rng);
  G.v = u(rng);
  G.a = 10 * u(rng);
  G.b = 10 * u(rng);
  G.c = 10 * u(rng);
  G.depth = u(rng);
  G.opacity = u(rng);

  const Projected<double> proj =
      ProjectGaussian(in.mean, in.quat, in.log_scale, in.logit, in.camera);
  ASSERT_TRUE(proj.Visible());
  double d_mean[3], d_quat[4], d_log_scale[3], d_logit;
  double d_W[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}}, d_t[3] = {0, 0, 0};
  ProjectGaussianBackward(in.mean, in.quat, in.log_scale, in.camera, proj, G, d_mean, d_quat,
                          d_log_scale, &d_logit, d_W, d_t);

  const double h = 1e-6;
  auto numeric = [&](double* value) {
    const double saved = *value;
    *value = saved + h;
    const double plus = Loss(in, G);
    *value = saved - h;
    const double minus = Loss(in, G);
    *value = saved;
    return (plus - minus) / (2 * h);
  };
  auto expect_close = [](double analytic, double numerical, const char* what) {
    EXPECT_NEAR(analytic, numerical, 1e-6 * (1 + std::abs(numerical))) << what;
  };
  for (int k = 0; k < 3; ++k) expect_close(d_mean[k], numeric(&in.mean[k]), "mean");
  for (int k = 0; k < 4; ++k) expect_close(d_quat[k], numeric(&in.quat[k]), "quat_wxyz");
  for (int k = 0; k < 3; ++k) expect_close(d_log_scale[k], numeric(&in.log_scale[k]), "scale");
  expect_close(d_logit, numeric(&in.logit), "opacity_logit");
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c)
      expect_close(d_W[r][c], numeric(&in.camera.cam_from_world[4 * r + c]), "W");
    expect_close(d_t[r], numeric(&in.camera.cam_from_world[4 * r + 3]), "t");
  }
}

INSTANTIATE_TEST_SUITE_P(Seeds, ProjectionGradient, ::testing::Range(0u, 8u));

TEST(Projection, ConicIsInverseOfLowPassedCovariance) {
  // An axis-aligned Gaussian straight ahead: Sigma_2d = diag((fx s_x / Z)^2, (fy s_y / Z)^2)
  // + 0.3 I exactly, since X = Y = 0 makes J diagonal.
  const double pose[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  const Camera<double> cam = MakeCamera<double>(pose, 100, 120, 31.5, 23.5, 64, 48);
  const double mean[3] = {0, 0, 2}, quat[4] = {2, 0, 0, 0};
  const double log_scale[3] = {std::log(0.05), std::log(0.02), std::log(0.3)};
  const Projected<double> p = ProjectGaussian(mean, quat, log_scale, 0.0, cam);
  const double sxx = std::pow(100 * 0.05 / 2, 2) + 0.3, syy = std::pow(120 * 0.02 / 2, 2) + 0.3;
  EXPECT_NEAR(p.a, 1 / sxx, 1e-12);
  EXPECT_NEAR(p.b, 0, 1e-12);
  EXPECT_NEAR(p.c, 1 / syy, 1e-12);
  EXPECT_NEAR(p.u, 31.5, 1e-12);
  EXPECT_NEAR(p.v, 23.5, 1e-12);
  EXPECT_NEAR(p.opacity, 0.5, 1e-12);
  EXPECT_NEAR(p.depth, 2, 1e-12);
}

TEST(Projection, CullsNearPlaneAndDegenerateQuaternions) {
  const Camera<double> cam = TestCamera<double>(64, 48);
  const double quat[4] = {1, 0, 0, 0}, zero_quat[4] = {0, 0, 0, 0}, log_scale[3] = {-2, -2, -2};
  const double behind[3] = {0, 0, -1}, ok[3] = {0, 0, 2};
  EXPECT_FALSE(ProjectGaussian(behind, quat, log_scale, 0.0, cam).Visible());
  EXPECT_FALSE(ProjectGaussian(ok, zero_quat, log_scale, 0.0, cam).Visible());
  const double nan_mean[3] = {std::nan(""), 0, 2};
  EXPECT_FALSE(ProjectGaussian(nan_mean, quat, log_scale, 0.0, cam).Visible());
  EXPECT_TRUE(ProjectGaussian(ok, quat, log_scale, 0.0, cam).Visible());
}

}  // namespace
}  // namespace glc::raster
