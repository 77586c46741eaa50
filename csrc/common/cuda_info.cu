// CUDA runtime queries used by build_info; compiled only when the CUDA backend is built.
#include <cuda_runtime.h>

#include <string>

namespace glc {

int CudaDeviceCountImpl() {
  int count = 0;
  if (cudaGetDeviceCount(&count) != cudaSuccess) {
    cudaGetLastError();  // clear the sticky "no driver" error
    return 0;
  }
  return count;
}

std::string CudaRuntimeVersion() {
  int version = 0;
  cudaRuntimeGetVersion(&version);
  return std::to_string(version / 1000) + "." + std::to_string((version % 1000) / 10);
}

}  // namespace glc
