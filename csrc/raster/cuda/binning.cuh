// Projection and tile binning on the GPU (used by the forward and statistics passes).
#pragma once

#include "raster/cuda/raster_cuda.h"

namespace glc::raster::cuda {

struct Binning {
  Projected<float>* projected = nullptr;  // (N,)
  int2* tile_ranges = nullptr;            // (tiles,)
  int32_t* tile_gaussians = nullptr;      // (instances,)
  int64_t instances = 0;                  // sorted slots: the count, or the bound's capacity
};

// Projects every Gaussian, sorts the (tile, depth) instances with cub and computes the
// per-tile ranges. Without a bound (capacity 0) it reads the instance count back to the host
// once (the only synchronisation); with one it does not synchronise (InstanceBound).
Binning ProjectAndBinCuda(const GaussianParams<float>& gaussians, const Camera<float>& camera,
                          const float* cam_from_world, const InstanceBound& bound,
                          const DeviceAllocator& allocate, cudaStream_t stream);

}  // namespace glc::raster::cuda
