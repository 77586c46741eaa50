// The private extension module glc_slam._core: one Bind<Module> per core module, no logic.
#include <pybind11/pybind11.h>

#include "bindings/bind.h"

PYBIND11_MODULE(_core, m) {
  m.doc() = "glc_slam C++/CUDA core (private; use the glc_slam package)";
  glc::bindings::BindBuildInfo(m);
  glc::bindings::BindTensorArg(m);
  glc::bindings::BindRaster(m);
  glc::bindings::BindPoseGraph(m);
  glc::bindings::BindLoss(m);
  glc::bindings::BindAlign(m);
  glc::bindings::BindPose(m);
  glc::bindings::BindMesh(m);
#if GLC_WITH_CUDA
  glc::bindings::BindRasterCuda(m);
  glc::bindings::BindLossCuda(m);
  glc::bindings::BindAlignCuda(m);
  glc::bindings::BindPoseCuda(m);
#endif
}
