// Public API of the Gaussian rasterizer: inputs, outputs, and the backend entry points.
// The model is stated in raster_impl.h. All arrays are dense, row-major, and live on the
// device of the backend that is called (host memory for the CPU backend).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "raster/raster_impl.h"

namespace glc::raster {

// Gaussian parameters, N = count.
template <typename T>
struct GaussianParams {
  const T* means = nullptr;           // (N, 3) world frame, metres
  const T* quats_wxyz = nullptr;      // (N, 4) any non-zero norm
  const T* log_scales = nullptr;      // (N, 3)
  const T* opacity_logits = nullptr;  // (N, 1)
  const T* colors = nullptr;          // (N, 3) RGB
  int64_t count = 0;
};

// Rendered images, H = camera.height, W = camera.width.
template <typename T>
struct Images {
  T* color = nullptr;     // (H, W, 3)
  T* depth = nullptr;     // (H, W)   sum w Z
  T* depth_sq = nullptr;  // (H, W)   sum w Z^2
  T* alpha = nullptr;     // (H, W)   sum w
};

// dL/d(rendered images), same shapes as Images; a null pointer means that image's gradient is
// zero (the loss does not use it), so callers need not allocate and clear it.
template <typename T>
struct ImageGrads {
  const T* color = nullptr;
  const T* depth = nullptr;
  const T* depth_sq = nullptr;
  const T* alpha = nullptr;
};

// dL/d(inputs). Per-Gaussian pointers may all be null (pose-only mode: tracking needs only
// dL/dcam_from_world); cam_from_world and background may be null when not wanted.
template <typename T>
struct Grads {
  T* means = nullptr;           // (N, 3)
  T* quats_wxyz = nullptr;      // (N, 4)
  T* log_scales = nullptr;      // (N, 3)
  T* opacity_logits = nullptr;  // (N, 1)
  T* colors = nullptr;          // (N, 3)
  T* cam_from_world = nullptr;  // (4, 4) row-major; the last row is always 0
  T* background = nullptr;      // (3,)

  bool WantsGaussianGrads() const {
    return means || quats_wxyz || log_scales || opacity_logits || colors;
  }
};

// Per-Gaussian statistics of one view (no gradients).
template <typename T>
struct Stats {
  T* total_weight = nullptr;            // (N,)  sum over pixels of w_i
  int32_t* dominated_pixels = nullptr;  // (N,)  pixels where w_i is the largest weight
  T* depth_error_sum = nullptr;         // (N,)  sum over dominated pixels with D > 0 of
                                        //       w_i (D - Z_i)^2  (numerator of Eq. 5)
  int32_t* dominated_valid = nullptr;   // (N,)  dominated pixels with D > 0
};

struct Options {
  int num_threads = 0;  // CPU backend: 0 = all hardware threads
};

// Everything the forward pass computed that the backward pass reuses: the projection of
// every Gaussian, the depth-sorted per-tile lists, and per pixel the final transmittance and
// how many list entries it walked.
template <typename T>
struct ForwardState {
  Camera<T> camera;
  std::vector<Projected<T>> projected;  // (N,)
  std::vector<int64_t> tile_offsets;    // (tiles + 1,) start of each tile's list
  std::vector<int32_t> tile_gaussians;  // (instances,) Gaussian ids, tile-major, Z order
  std::vector<T> final_transmittance;   // (H, W)
  std::vector<int32_t> list_end;        // (H, W) entries of the tile list walked (exclusive)

  int64_t Instances() const { return static_cast<int64_t>(tile_gaussians.size()); }
};

// A camera from a row-major 4x4 cam_from_world (its last row is ignored) and pinhole K.
template <typename T>
Camera<T> MakeCamera(const T* cam_from_world_4x4, T fx, T fy, T cx, T cy, int width, int height) {
  Camera<T> camera;
  for (int k = 0; k < 12; ++k) camera.cam_from_world[k] = cam_from_world_4x4[k];
  camera.fx = fx;
  camera.fy = fy;
  camera.cx = cx;
  camera.cy = cy;
  camera.width = width;
  camera.height = height;
  return camera;
}

// Throws std::invalid_argument naming the argument when the camera is unusable.
template <typename T>
void ValidateCamera(const Camera<T>& camera);

// CPU reference backend.
template <typename T>
std::unique_ptr<ForwardState<T>> ForwardCpu(const GaussianParams<T>& gaussians,
                                            const Camera<T>& camera, const T background[3],
                                            const Images<T>& out, const Options& options);

template <typename T>
void BackwardCpu(const ForwardState<T>& state, const GaussianParams<T>& gaussians,
                 const T background[3], const ImageGrads<T>& grad_images, const Grads<T>& grads,
                 const Options& options);

// observed_depth (H, W) may be null; depth_error_sum and dominated_valid are then zero.
template <typename T>
void StatsCpu(const GaussianParams<T>& gaussians, const Camera<T>& camera, const T* observed_depth,
              const Stats<T>& out, const Options& options);

}  // namespace glc::raster
