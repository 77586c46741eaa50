// Tile binning edge cases: tile borders, partly off-screen, behind the camera, huge and tiny.
#include <gtest/gtest.h>

#include <cmath>

#include "raster/cpu/binning_cpu.h"
#include "raster/raster.h"
#include "test_scene.h"

namespace glc::raster {
namespace {

constexpr int kWidth = 100, kHeight = 70;  // 7 x 5 tiles, the last ones partial

Camera<double> Identity() {
  const double pose[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  return MakeCamera<double>(pose, 100, 100, 50, 35, kWidth, kHeight);
}

// An isotropic Gaussian of radius `sigma` (metres) whose mean projects to pixel (u, v) at Z.
Projected<double> ProjectAt(double u, double v, double z, double sigma) {
  const Camera<double> cam = Identity();
  const double mean[3] = {(u - 50) * z / 100, (v - 35) * z / 100, z};
  const double quat[4] = {1, 0, 0, 0};
  const double log_scale[3] = {std::log(sigma), std::log(sigma), std::log(sigma)};
  return ProjectGaussian(mean, quat, log_scale, 2.0, cam);
}

TEST(Binning, TinyGaussianInsideOneTile) {
  const Projected<double> p = ProjectAt(24, 24, 2, 1e-4);
  ASSERT_TRUE(p.Visible());
  EXPECT_EQ(p.tile_min_x, 1);
  EXPECT_EQ(p.tile_max_x, 2);
  EXPECT_EQ(p.tile_min_y, 1);
  EXPECT_EQ(p.tile_max_y, 2);
}

TEST(Binning, TinyGaussianOnATileBorderTouchesBothTiles) {
  // Pixel 15 is the last column of tile 0 and pixel 16 the first of tile 1; a splat centred
  // between them (u = 15.5) with a low-pass extent of 3 sqrt(0.3) px reaches both.
  const Projected<double> p = ProjectAt(15.5, 40, 2, 1e-4);
  EXPECT_EQ(p.tile_min_x, 0);
  EXPECT_EQ(p.tile_max_x, 2);
  EXPECT_EQ(p.tile_min_y, 2);
  EXPECT_EQ(p.tile_max_y, 3);
}

TEST(Binning, PartlyOffScreenIsClampedToTheImage) {
  const Projected<double> p = ProjectAt(-3, 69.5, 2, 0.02);  // radius ~3 * 1 px + low-pass
  ASSERT_TRUE(p.Visible());
  EXPECT_EQ(p.tile_min_x, 0);
  EXPECT_EQ(p.tile_max_x, 1);
  EXPECT_EQ(p.tile_max_y, 5);
}

TEST(Binning, FullyOffScreenAndBehindAreCulled) {
  EXPECT_FALSE(ProjectAt(-50, 30, 2, 0.01).Visible());
  EXPECT_FALSE(ProjectAt(30, 200, 2, 0.01).Visible());
  EXPECT_FALSE(ProjectAt(30, 30, 0.005, 0.01).Visible());  // in front of the near plane
  EXPECT_FALSE(ProjectAt(30, 30, -2, 0.01).Visible());
}

TEST(Binning, HugeGaussianCoversEveryTile) {
  const Projected<double> p = ProjectAt(50, 35, 1, 5.0);
  EXPECT_EQ(p.tile_min_x, 0);
  EXPECT_EQ(p.tile_max_x, 7);
  EXPECT_EQ(p.tile_min_y, 0);
  EXPECT_EQ(p.tile_max_y, 5);
}

TEST(Binning, PixelsOutsideTheRectangleAreBeyondThreeSigma) {
  // Everything the tiles drop must lie at Mahalanobis distance >= 3 (power <= -4.5).
  const double pose[16] = {0.8, 0, 0.6, 0.1, 0, 1, 0, 0, -0.6, 0, 0.8, 0, 0, 0, 0, 1};
  const Camera<double> cam = MakeCamera<double>(pose, 90, 80, 50, 35, kWidth, kHeight);
  const double mean[3] = {-0.2, 0.1, 1.5}, quat[4] = {0.9, 0.3, -0.2, 0.1};
  const double log_scale[3] = {std::log(0.15), std::log(0.02), std::log(0.05)};
  const Projected<double> p = ProjectGaussian(mean, quat, log_scale, 1.0, cam);
  ASSERT_TRUE(p.Visible());
  for (int py = 0; py < kHeight; ++py)
    for (int px = 0; px < kWidth; ++px) {
      const int tx = px / kTileSize, ty = py / kTileSize;
      if (tx >= p.tile_min_x && tx < p.tile_max_x && ty >= p.tile_min_y && ty < p.tile_max_y)
        continue;
      const double dx = p.u - px, dy = p.v - py;
      const double power = -0.5 * (p.a * dx * dx + p.c * dy * dy) - p.b * dx * dy;
      EXPECT_LE(power, -4.5 + 1e-9) << px << "," << py;
    }
}

TEST(Binning, TileListsAreDepthSortedAndComplete) {
  testing::Scene<double> scene;
  for (int i = 0; i < 50; ++i) {
    const double z = 1.0 + 0.07 * ((i * 37) % 50);
    scene.means.insert(scene.means.end(), {0.02 * (i % 10) - 0.1, 0.02 * (i / 10) - 0.05, z});
    scene.quats.insert(scene.quats.end(), {1, 0, 0, 0});
    scene.log_scales.insert(scene.log_scales.end(),
                            {std::log(0.03), std::log(0.03), std::log(0.03)});
    scene.logits.push_back(0);
  }
  ForwardState<double> state;
  cpu::ProjectAndBin(scene.Params(), Identity(), 2, &state);
  int64_t expected_instances = 0;
  for (const auto& p : state.projected)
    expected_instances += int64_t(p.tile_max_x - p.tile_min_x) * (p.tile_max_y - p.tile_min_y);
  EXPECT_EQ(state.Instances(), expected_instances);
  for (size_t t = 0; t + 1 < state.tile_offsets.size(); ++t)
    for (int64_t k = state.tile_offsets[t] + 1; k < state.tile_offsets[t + 1]; ++k)
      EXPECT_LE(state.projected[state.tile_gaussians[k - 1]].depth,
                state.projected[state.tile_gaussians[k]].depth);
}

// Depths over several binary exponents (0.011 to 900 m), some one bit apart, with many exact
// ties, some Gaussians culled: every tile's list must be the (depth, index) order, in float (the
// 32-bit keys of the radix sort) and in double (the 64-bit ones).
template <typename T>
void ExpectDepthThenIndexOrder() {
  const T just_above_3 = std::nextafter(T(3), T(4));  // differs from 3 in the lowest bit only
  const T depths[] = {T(3),   T(0.011), T(900),   just_above_3,
                      T(0.5), T(0.004), T(47.25), std::nextafter(just_above_3, T(4)),
                      T(3)};
  const int n = 300;
  testing::Scene<T> scene;  // no colours: binning does not read them
  for (int i = 0; i < n; ++i) {
    const T z = depths[(i * 7) % 9];  // 0.004 m: in front of the near plane, culled
    const T u = T(5 + (i * 13) % 90), v = T(5 + (i * 29) % 60);
    scene.means.insert(scene.means.end(), {(u - 50) * z / 100, (v - 35) * z / 100, z});
    scene.quats.insert(scene.quats.end(), {1, 0, 0, 0});
    const T log_scale = std::log(T(0.05) * z);  // ~5 px wide at any depth
    scene.log_scales.insert(scene.log_scales.end(), {log_scale, log_scale, log_scale});
    scene.logits.push_back(0);
  }
  const T pose[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  ForwardState<T> state;
  cpu::ProjectAndBin(scene.Params(), MakeCamera<T>(pose, 100, 100, 50, 35, kWidth, kHeight), 2,
                     &state);
  int culled = 0, ties = 0;
  for (const auto& p : state.projected) culled += !p.Visible();
  EXPECT_GT(culled, 0);
  for (size_t t = 0; t + 1 < state.tile_offsets.size(); ++t)
    for (int64_t k = state.tile_offsets[t] + 1; k < state.tile_offsets[t + 1]; ++k) {
      const int32_t a = state.tile_gaussians[k - 1], b = state.tile_gaussians[k];
      const T da = state.projected[a].depth, db = state.projected[b].depth;
      ties += da == db;
      EXPECT_TRUE(da < db || (da == db && a < b)) << "tile " << t << ": " << a << ", " << b;
    }
  EXPECT_GT(ties, 100);
}

TEST(Binning, TileListsAreInDepthThenIndexOrderInFloat) { ExpectDepthThenIndexOrder<float>(); }
TEST(Binning, TileListsAreInDepthThenIndexOrderInDouble) { ExpectDepthThenIndexOrder<double>(); }

}  // namespace
}  // namespace glc::raster
