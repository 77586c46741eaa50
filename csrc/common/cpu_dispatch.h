// GLC_CPU_HOT marks a CPU reference's inner loop to be compiled twice, for AVX2 and for the
// baseline x86-64, with the choice made when the library loads (GCC / Clang function
// multi-versioning): a source build need not be tuned for its machine, and a wheel runs on any
// x86-64. Measured on the per-pixel mapping loss: 10x faster with the AVX2 version
// (BENCHMARKS.md). Elsewhere (other architectures, other compilers) it is empty.
#pragma once

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(__CUDACC__) && \
    defined(__linux__)
#define GLC_CPU_HOT __attribute__((target_clones("avx2", "default")))
#else
#define GLC_CPU_HOT
#endif
