// CPU forward and backward of a few Gaussians against central differences in double.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "raster/raster.h"
#include "test_scene.h"

namespace glc::raster {
namespace {

using testing::RandomScene;
using testing::Scene;

struct Rendered {
  std::vector<double> color, depth, depth_sq, alpha;
  std::unique_ptr<ForwardState<double>> state;
};

Rendered Render(const Scene<double>& scene) {
  const int pixels = scene.camera.width * scene.camera.height;
  Rendered r;
  r.color.assign(3 * pixels, 0);
  r.depth.assign(pixels, 0);
  r.depth_sq.assign(pixels, 0);
  r.alpha.assign(pixels, 0);
  Images<double> out{r.color.data(), r.depth.data(), r.depth_sq.data(), r.alpha.data()};
  Options options;
  options.num_threads = 2;
  r.state = ForwardCpu(scene.Params(), scene.camera, scene.background, out, options);
  return r;
}

// Random per-pixel weights of the four outputs define the scalar loss.
struct LossWeights {
  std::vector<double> color, depth, depth_sq, alpha;
  LossWeights(int pixels, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int i = 0; i < 3 * pixels; ++i) color.push_back(u(rng));
    for (int i = 0; i < pixels; ++i) {
      depth.push_back(u(rng));
      depth_sq.push_back(0.3 * u(rng));
      alpha.push_back(u(rng));
    }
  }
  double Loss(const Rendered& r) const {
    double sum = 0;
    for (size_t i = 0; i < color.size(); ++i) sum += color[i] * r.color[i];
    for (size_t i = 0; i < depth.size(); ++i)
      sum += depth[i] * r.depth[i] + depth_sq[i] * r.depth_sq[i] + alpha[i] * r.alpha[i];
    return sum;
  }
};

class CpuGradient : public ::testing::TestWithParam<unsigned> {};

TEST_P(CpuGradient, AllInputsMatchCentralDifferences) {
  Scene<double> scene = RandomScene<double>(6, GetParam());
  const int pixels = scene.camera.width * scene.camera.height;
  const LossWeights weights(pixels, 100 + GetParam());
  const Rendered base = Render(scene);
  ASSERT_GT(base.state->Instances(), 0);

  const int n = 6;
  std::vector<double> g_means(3 * n), g_quats(4 * n), g_scales(3 * n), g_logits(n), g_colors(3 * n),
      g_pose(16), g_background(3);
  Grads<double> grads{g_means.data(),  g_quats.data(), g_scales.data(),    g_logits.data(),
                      g_colors.data(), g_pose.data(),  g_background.data()};
  ImageGrads<double> upstream{weights.color.data(), weights.depth.data(), weights.depth_sq.data(),
                              weights.alpha.data()};
  Options options;
  options.num_threads = 2;
  BackwardCpu(*base.state, scene.Params(), scene.background, upstream, grads, options);

  const double h = 1e-6;
  auto numeric = [&](double* value) {
    const double saved = *value;
    *value = saved + h;
    const double plus = weights.Loss(Render(scene));
    *value = saved - h;
    const double minus = weights.Loss(Render(scene));
    *value = saved;
    return (plus - minus) / (2 * h);
  };
  auto check = [&](std::vector<double>& params, const std::vector<double>& analytic,
                   const char* name) {
    for (size_t k = 0; k < params.size(); ++k) {
      const double expected = numeric(&params[k]);
      EXPECT_NEAR(analytic[k], expected, 1e-5 * (1 + std::abs(expected)))
          << name << "[" << k << "]";
    }
  };
  check(scene.means, g_means, "means");
  check(scene.quats, g_quats, "quats_wxyz");
  check(scene.log_scales, g_scales, "log_scales");
  check(scene.logits, g_logits, "opacity_logits");
  check(scene.colors, g_colors, "colors");
  for (int k = 0; k < 12; ++k) {
    const double expected = numeric(&scene.camera.cam_from_world[k]);
    EXPECT_NEAR(g_pose[k], expected, 1e-5 * (1 + std::abs(expected))) << "cam_from_world " << k;
  }
  for (int k = 12; k < 16; ++k) EXPECT_EQ(g_pose[k], 0.0);
  for (int ch = 0; ch < 3; ++ch) {
    const double expected = numeric(&scene.background[ch]);
    EXPECT_NEAR(g_background[ch], expected, 1e-6 * (1 + std::abs(expected))) << "background";
  }
}

INSTANTIATE_TEST_SUITE_P(Seeds, CpuGradient, ::testing::Range(0u, 5u));

TEST(CpuForward, PoseOnlyModeGivesTheSamePoseGradient) {
  const Scene<double> scene = RandomScene<double>(20, 7);
  const int pixels = scene.camera.width * scene.camera.height;
  const LossWeights weights(pixels, 9);
  const Rendered base = Render(scene);
  ImageGrads<double> upstream{weights.color.data(), weights.depth.data(), weights.depth_sq.data(),
                              weights.alpha.data()};
  std::vector<double> full_pose(16), pose_only(16), g_means(60);
  Grads<double> full;
  full.means = g_means.data();
  full.cam_from_world = full_pose.data();
  Grads<double> only;
  only.cam_from_world = pose_only.data();
  BackwardCpu(*base.state, scene.Params(), scene.background, upstream, full, Options{});
  BackwardCpu(*base.state, scene.Params(), scene.background, upstream, only, Options{});
  for (int k = 0; k < 16; ++k) EXPECT_DOUBLE_EQ(full_pose[k], pose_only[k]);
}

TEST(CpuForward, EmptySceneRendersBackground) {
  Scene<double> scene = RandomScene<double>(0, 1);
  const Rendered r = Render(scene);
  for (int i = 0; i < scene.camera.width * scene.camera.height; ++i) {
    for (int ch = 0; ch < 3; ++ch) EXPECT_EQ(r.color[3 * i + ch], scene.background[ch]);
    EXPECT_EQ(r.alpha[i], 0.0);
    EXPECT_EQ(r.depth[i], 0.0);
  }
}

TEST(CpuForward, AlphaAndTransmittanceSumToOne) {
  const Scene<double> scene = RandomScene<double>(200, 3);
  const Rendered r = Render(scene);
  double max_alpha = 0;
  for (size_t i = 0; i < r.alpha.size(); ++i) {
    EXPECT_NEAR(r.alpha[i] + r.state->final_transmittance[i], 1.0, 1e-12);
    EXPECT_GE(r.state->final_transmittance[i], kTransmittanceMin);
    max_alpha = std::max(max_alpha, r.alpha[i]);
  }
  EXPECT_GT(max_alpha, 0.9);  // dense enough that early termination is exercised
}

TEST(CpuForward, FloatMatchesDouble) {
  const Scene<double> sd = RandomScene<double>(100, 11);
  const Scene<float> sf = RandomScene<float>(100, 11);
  const Rendered rd = Render(sd);
  const int pixels = sf.camera.width * sf.camera.height;
  std::vector<float> color(3 * pixels), depth(pixels), depth_sq(pixels), alpha(pixels);
  ForwardCpu(sf.Params(), sf.camera, sf.background,
             Images<float>{color.data(), depth.data(), depth_sq.data(), alpha.data()}, Options{});
  for (int i = 0; i < pixels; ++i) {
    EXPECT_NEAR(alpha[i], rd.alpha[i], 1e-4);
    EXPECT_NEAR(depth[i], rd.depth[i], 1e-3);
  }
}

TEST(CpuForward, RejectsBadCamera) {
  Scene<double> scene = RandomScene<double>(1, 1);
  scene.camera.fx = -1;
  EXPECT_THROW(Render(scene), std::invalid_argument);
  scene = RandomScene<double>(1, 1);
  scene.camera.width = 0;
  EXPECT_THROW(Render(scene), std::invalid_argument);
  scene = RandomScene<double>(1, 1);
  scene.camera.cam_from_world[3] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(Render(scene), std::invalid_argument);
}

}  // namespace
}  // namespace glc::raster
