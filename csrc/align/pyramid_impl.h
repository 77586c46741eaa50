// The aligner's image pyramid, one output pixel at a time, written once for the CPU reference
// and the CUDA kernels (pyramid.h runs it).
//
// Level 0 comes from the view itself: intensity I = 0.299 R + 0.587 G + 0.114 B (ITU-R BT.601
// luma), depth as given. A rendered view ("premultiplied") holds the alpha-weighted sums
// C = sum_i w_i c_i, D = sum_i w_i z_i and alpha = sum_i w_i of the rasterizer; what a surface
// there looks like is C / alpha and D / alpha, taken only where alpha > kCoveredAlpha (below,
// the division amplifies noise of almost nothing: intensity and depth 0 = no data). Colour is
// clamped to [0, 1] before the luma.
//
// Level l + 1 halves level l (floor of the size; an odd last row / column is dropped). Over
// the 2x2 block (x0, y0) = (2x, 2y) ... (2x + 1, 2y + 1):
//   intensity, alpha: the mean of the four;
//   depth: the mean over the measurements (> 0) within depth_jump of the block's nearest
//          measurement, 0 if the block has none. Averaging across a depth discontinuity would
//          invent a surface between foreground and background; this keeps the nearer one.
// A block's centre ((2x + 0.5), (2y + 0.5)) in level-l pixels is the coarse pixel (x, y), so
// the intrinsics halve as f' = f / 2, c' = (c + 0.5) / 2 - 0.5 (glc_slam/align.py).
//
// Gradients per level: Sobel / 8 with replicated borders (index clamped),
//   dI/dx = ([1 2 1] (I(x + 1) - I(x - 1)) over rows y - 1, y, y + 1) / 8,
//   dI/dy likewise with rows and columns exchanged,
// which is the central difference (I(x + 1) - I(x - 1)) / 2 smoothed across by [1 2 1] / 4:
// an intensity ramp of slope s per pixel gives exactly s.
#pragma once

#include <cstdint>

#include "common/host_device.h"

namespace glc::align {

inline constexpr float kCoveredAlpha = 1e-3f;  // rendered alpha above: the pixel has data

// The view a pyramid is built from (row-major, on the backend's device).
struct PyramidSource {
  const float* color = nullptr;  // (H, W, 3) in [0, 1], or alpha-weighted (premultiplied)
  const float* depth = nullptr;  // (H, W) metres, 0 = none, or alpha-weighted (premultiplied)
  const float* alpha = nullptr;  // (H, W) rendered alpha, or null (= fully covered)
  bool premultiplied = false;    // colour and depth are a render's alpha-weighted sums
};

// One level's planes, each (height, width) float32; alpha and the gradients may be null.
// Level 0's alpha is the source's alpha itself (read, never written).
struct PyramidPlanes {
  int width = 0;
  int height = 0;
  float* intensity = nullptr;
  float* depth = nullptr;
  float* alpha = nullptr;
  float* grad_x = nullptr;
  float* grad_y = nullptr;
};

GLC_HOST_DEVICE float Luma(float r, float g, float b) {
  return 0.299f * r + 0.587f * g + 0.114f * b;
}

GLC_HOST_DEVICE float Clamp01(float v) { return v < 0.0f ? 0.0f : (v > 1.0f ? 1.0f : v); }

// Level 0, pixel p = y W + x.
GLC_HOST_DEVICE void FinestPixel(const PyramidSource& src, const PyramidPlanes& out, int64_t p) {
  float r = src.color[3 * p], g = src.color[3 * p + 1], b = src.color[3 * p + 2];
  float depth = src.depth[p];
  if (src.premultiplied) {
    const float alpha = src.alpha != nullptr ? src.alpha[p] : 1.0f;
    if (alpha > kCoveredAlpha) {
      r = Clamp01(r / alpha), g = Clamp01(g / alpha), b = Clamp01(b / alpha);
      depth = depth / alpha;
    } else {
      r = g = b = 0.0f;
      depth = 0.0f;
    }
  }
  out.intensity[p] = Luma(r, g, b);
  out.depth[p] = depth;
}

// Level l + 1 from level l at the coarse pixel (x, y).
GLC_HOST_DEVICE void HalvePixel(const PyramidPlanes& fine, const PyramidPlanes& coarse,
                                float depth_jump, int x, int y) {
  const int64_t top = static_cast<int64_t>(2 * y) * fine.width + 2 * x;
  const int64_t block[4] = {top, top + 1, top + fine.width, top + fine.width + 1};
  const int64_t p = static_cast<int64_t>(y) * coarse.width + x;
  float intensity = 0.0f, alpha = 0.0f, nearest = 0.0f;
  bool any = false;
  for (int k = 0; k < 4; ++k) {
    intensity += fine.intensity[block[k]];
    if (fine.alpha != nullptr) alpha += fine.alpha[block[k]];
    const float d = fine.depth[block[k]];
    if (d > 0.0f && (!any || d < nearest)) nearest = d, any = true;
  }
  float total = 0.0f;
  int count = 0;
  for (int k = 0; k < 4; ++k) {
    const float d = fine.depth[block[k]];
    if (d > 0.0f && d - nearest < depth_jump) total += d, ++count;
  }
  coarse.intensity[p] = intensity / 4.0f;
  if (coarse.alpha != nullptr) coarse.alpha[p] = alpha / 4.0f;
  coarse.depth[p] = count > 0 ? total / static_cast<float>(count) : 0.0f;
}

GLC_HOST_DEVICE int ClampIndex(int i, int n) { return i < 0 ? 0 : (i >= n ? n - 1 : i); }

// Sobel / 8 at (x, y) of one level.
GLC_HOST_DEVICE void GradientPixel(const PyramidPlanes& level, int x, int y) {
  const int w = level.width, h = level.height;
  const int xs[3] = {ClampIndex(x - 1, w), x, ClampIndex(x + 1, w)};
  const int ys[3] = {ClampIndex(y - 1, h), y, ClampIndex(y + 1, h)};
  const float* I = level.intensity;
  auto at = [&](int j, int i) { return I[static_cast<int64_t>(ys[j]) * w + xs[i]]; };
  const float gx = (at(0, 2) - at(0, 0)) + 2.0f * (at(1, 2) - at(1, 0)) + (at(2, 2) - at(2, 0));
  const float gy = (at(2, 0) - at(0, 0)) + 2.0f * (at(2, 1) - at(0, 1)) + (at(2, 2) - at(0, 2));
  const int64_t p = static_cast<int64_t>(y) * w + x;
  level.grad_x[p] = gx / 8.0f;
  level.grad_y[p] = gy / 8.0f;
}

}  // namespace glc::align
