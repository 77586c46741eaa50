#include "common/build_info.h"

#include <ceres/ceres.h>
#include <ceres/version.h>

#include <Eigen/Core>

namespace glc {
namespace {

// Constructing and validating solver options runs code from libceres, so a build whose Ceres
// link is broken fails here at load time rather than later inside the pose graph.
bool CeresOptionsValid() {
  ceres::Solver::Options options;
  std::string message;
  return options.IsValid(&message);
}

}  // namespace

#if GLC_WITH_CUDA
int CudaDeviceCountImpl();         // cuda_info.cu
std::string CudaRuntimeVersion();  // cuda_info.cu
#endif

int CudaDeviceCount() {
#if GLC_WITH_CUDA
  return CudaDeviceCountImpl();
#else
  return 0;
#endif
}

BuildInfo GetBuildInfo() {
  BuildInfo info;
  info.version = GLC_VERSION;
#if GLC_WITH_CUDA
  info.cuda_compiled = true;
  info.cuda_architectures = GLC_CUDA_ARCHITECTURES;
  info.cuda_runtime_version = CudaRuntimeVersion();
#endif
  info.ceres_version = CeresOptionsValid() ? CERES_VERSION_STRING : "unusable";
  info.ceres_suitesparse = ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE);
  info.eigen_version = std::to_string(EIGEN_WORLD_VERSION) + "." +
                       std::to_string(EIGEN_MAJOR_VERSION) + "." +
                       std::to_string(EIGEN_MINOR_VERSION);
  return info;
}

}  // namespace glc
