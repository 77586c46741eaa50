// CUDA backend of the rasterizer: the same model as the CPU reference (raster_impl.h).
//
// Pipeline per render: project (one thread per Gaussian) -> tiles touched per Gaussian ->
// inclusive prefix sum -> ONE host read-back of the instance count (or, given an
// InstanceBound, none) -> (tile | depth) keys -> cub radix sort -> per-tile [start, end)
// ranges -> one block per 16x16 tile blending front to back through shared memory, with
// early exit.
//
// Every buffer whose size depends on the data comes from the caller's allocator (torch's
// caching allocator on the Python side), and all work is queued on the caller's stream.
#pragma once

#include <vector_types.h>

#include <cstddef>
#include <cstdint>
#include <functional>

#include "raster/raster.h"

namespace glc::raster::cuda {

// Returns device memory of at least `bytes` bytes that stays valid until the caller frees it
// (the Python side keeps the tensors alive for as long as the ForwardStateCuda is used).
using DeviceAllocator = std::function<void*(size_t bytes)>;

// An upper bound on a render's Gaussian-tile pairs, so that its binning needs no host
// read-back (cub's sort takes its item count on the host): the keys are allocated and sorted
// at `capacity`, the slots past the true count padded with keys that sort after every tile
// and that the range pass skips. When the true count exceeds the capacity, the pairs past it
// are dropped (the render is then incomplete, never out of bounds) and `*overflow` is set to
// 1; the caller reads the flag when it next synchronises anyway and redoes the work that used
// the bound. With the same capacity the sorted real keys, and so the images, are the same as
// an exactly counted render's.
struct InstanceBound {
  int64_t capacity = 0;         // 0: count exactly (one host read-back); else < 2^31
  int32_t* overflow = nullptr;  // (1,) device, required when capacity > 0; only ever set to 1
};

// Device pointers into allocator-owned buffers; a plain view, owns nothing. camera holds the
// intrinsics and image size; the pose stays on the device (cam_from_world below), so that no
// host read-back is needed for it.
struct ForwardStateCuda {
  Camera<float> camera;
  const float* cam_from_world = nullptr;  // (4, 4) device, row-major
  int64_t count = 0;                      // N
  int64_t instances = 0;                  // Gaussian-tile pairs (with a bound: its capacity)
  Projected<float>* projected = nullptr;  // (N,)
  int2* tile_ranges = nullptr;            // (tiles,) [start, end) into tile_gaussians
  int32_t* tile_gaussians = nullptr;      // (instances,) sorted by (tile, depth)
  float* final_transmittance = nullptr;   // (H, W)
  int32_t* list_end = nullptr;            // (H, W) entries walked, relative to the range start
};

// camera.cam_from_world is ignored: the pose is read on the device from cam_from_world.
ForwardStateCuda ForwardCuda(const GaussianParams<float>& gaussians, const Camera<float>& camera,
                             const float* cam_from_world,  // (4, 4) device
                             const float* background,      // (3,) device
                             const Images<float>& out, const InstanceBound& bound,
                             const DeviceAllocator& allocate, uintptr_t stream);

// grads.cam_from_world (16,) and grads.background (3,) are device pointers (or null).
void BackwardCuda(const ForwardStateCuda& state, const GaussianParams<float>& gaussians,
                  const float* background, const ImageGrads<float>& grad_images,
                  const Grads<float>& grads, const DeviceAllocator& allocate, uintptr_t stream);

void StatsCuda(const GaussianParams<float>& gaussians, const Camera<float>& camera,
               const float* cam_from_world,  // (4, 4) device
               const float* observed_depth,  // (H, W) device or null
               const Stats<float>& out, const DeviceAllocator& allocate, uintptr_t stream);

}  // namespace glc::raster::cuda
