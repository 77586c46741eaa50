// What this build of the core contains, for glc_slam.build_info().
#pragma once

#include <string>

namespace glc {

struct BuildInfo {
  std::string version;
  bool cuda_compiled = false;
  std::string cuda_architectures;    // CMAKE_CUDA_ARCHITECTURES, empty without CUDA
  std::string cuda_runtime_version;  // e.g. "13.0", empty without CUDA
  std::string ceres_version;
  bool ceres_suitesparse = false;  // Ceres can use SuiteSparse (SPARSE_NORMAL_CHOLESKY)
  std::string eigen_version;
};

BuildInfo GetBuildInfo();

// Number of CUDA devices the runtime sees; 0 in a build without CUDA or without a driver.
int CudaDeviceCount();

}  // namespace glc
