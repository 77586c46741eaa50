#include <pybind11/pybind11.h>

#include "bindings/bind.h"
#include "common/build_info.h"

namespace py = pybind11;

namespace glc::bindings {

void BindBuildInfo(py::module_& m) {
  m.def("build_info", [] {
    const BuildInfo info = GetBuildInfo();
    py::dict d;
    d["version"] = info.version;
    d["cuda_compiled"] = info.cuda_compiled;
    d["cuda_architectures"] = info.cuda_architectures;
    d["cuda_runtime_version"] = info.cuda_runtime_version;
    d["ceres_version"] = info.ceres_version;
    d["ceres_suitesparse"] = info.ceres_suitesparse;
    d["eigen_version"] = info.eigen_version;
    return d;
  });
  m.def("cuda_device_count", &CudaDeviceCount);
}

}  // namespace glc::bindings
