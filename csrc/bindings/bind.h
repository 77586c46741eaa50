#pragma once

#include <pybind11/pybind11.h>

namespace glc::bindings {

void BindBuildInfo(pybind11::module_& m);
void BindTensorArg(pybind11::module_& m);
void BindRaster(pybind11::module_& m);
void BindPoseGraph(pybind11::module_& m);
void BindLoss(pybind11::module_& m);
void BindAlign(pybind11::module_& m);
void BindPose(pybind11::module_& m);
void BindMesh(pybind11::module_& m);
void BindRasterCuda(pybind11::module_& m);  // only in builds with the CUDA backend
void BindLossCuda(pybind11::module_& m);    // only in builds with the CUDA backend
void BindAlignCuda(pybind11::module_& m);   // only in builds with the CUDA backend
void BindPoseCuda(pybind11::module_& m);    // only in builds with the CUDA backend
}  // namespace glc::bindings
