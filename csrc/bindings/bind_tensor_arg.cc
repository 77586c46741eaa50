// TensorArg, the one way tensors cross into the core (tensor_arg.h).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/bind.h"
#include "bindings/tensor_arg.h"

namespace py = pybind11;

namespace glc::bindings {

void BindTensorArg(py::module_& m) {
  py::class_<TensorArg>(m, "TensorArg",
                        "A tensor as the core receives it: address, shape, element type "
                        "('float32', 'int32', 'uint8'), device (-1 = host, k = CUDA device k) "
                        "and contiguity; built by glc_slam.ops._tensor_arg.tensor_arg.")
      .def(py::init([](uintptr_t data, std::vector<int64_t> shape, std::string dtype, int device,
                       bool contiguous) {
             return TensorArg{data, std::move(shape), std::move(dtype), device, contiguous};
           }),
           py::arg("data"), py::arg("shape"), py::arg("dtype"), py::arg("device"),
           py::arg("contiguous"))
      .def_readonly("data", &TensorArg::data)
      .def_readonly("shape", &TensorArg::shape)
      .def_readonly("dtype", &TensorArg::dtype)
      .def_readonly("device", &TensorArg::device)
      .def_readonly("contiguous", &TensorArg::contiguous);
}

}  // namespace glc::bindings
