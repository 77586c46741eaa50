// Small random scenes for the C++ rasterizer tests.
#pragma once

#include <random>
#include <vector>

#include "raster/raster.h"

namespace glc::raster::testing {

template <typename T>
struct Scene {
  std::vector<T> means, quats, log_scales, logits, colors;
  Camera<T> camera;
  T background[3] = {T(0.1), T(0.2), T(0.3)};

  GaussianParams<T> Params() const {
    GaussianParams<T> g;
    g.means = means.data();
    g.quats_wxyz = quats.data();
    g.log_scales = log_scales.data();
    g.opacity_logits = logits.data();
    g.colors = colors.data();
    g.count = static_cast<int64_t>(logits.size());
    return g;
  }
};

// A camera at the origin looking down +Z, with a small rotation so that W is not diagonal.
template <typename T>
Camera<T> TestCamera(int width, int height) {
  const T c = std::cos(T(0.1)), s = std::sin(T(0.1));
  const T pose[16] = {c, 0, s, T(0.05), 0, 1, 0, T(-0.02), -s, 0, c, T(0.1), 0, 0, 0, 1};
  return MakeCamera<T>(pose, T(40), T(44), T(width) / 2 - T(0.5), T(height) / 2 - T(0.5), width,
                       height);
}

template <typename T>
Scene<T> RandomScene(int count, unsigned seed, int width = 40, int height = 30) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Scene<T> scene;
  scene.camera = TestCamera<T>(width, height);
  for (int i = 0; i < count; ++i) {
    scene.means.insert(scene.means.end(), {T(0.6 * u(rng)), T(0.4 * u(rng)), T(2.5 + u(rng))});
    scene.quats.insert(scene.quats.end(),
                       {T(1 + 0.5 * u(rng)), T(0.5 * u(rng)), T(0.5 * u(rng)), T(0.5 * u(rng))});
    scene.log_scales.insert(scene.log_scales.end(), {T(-2.3 + 0.4 * u(rng)), T(-2.3 + 0.4 * u(rng)),
                                                     T(-2.3 + 0.4 * u(rng))});
    scene.logits.push_back(T(0.5 * u(rng)));
    scene.colors.insert(scene.colors.end(),
                        {T(0.5 + 0.5 * u(rng)), T(0.5 + 0.5 * u(rng)), T(0.5 + 0.5 * u(rng))});
  }
  return scene;
}

}  // namespace glc::raster::testing
