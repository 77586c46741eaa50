// Marks small math functions that both the CPU reference and the CUDA kernels call, so that
// the model is written once (raster_impl.h) and compiled by both compilers.
#pragma once

#if defined(__CUDACC__)
#define GLC_HOST_DEVICE __host__ __device__ __forceinline__
#else
#define GLC_HOST_DEVICE inline
#endif
