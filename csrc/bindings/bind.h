#pragma once

#include <pybind11/pybind11.h>

namespace glc::bindings {

void BindBuildInfo(pybind11::module_& m);
void BindRaster(pybind11::module_& m);

}  // namespace glc::bindings
