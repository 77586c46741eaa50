// Mesh depth binding (CPU): the arrays as TensorArgs (tensor_arg.h), the view as numbers.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>

#include "bindings/bind.h"
#include "bindings/tensor_arg.h"
#include "mesh/mesh_depth.h"

namespace py = pybind11;

namespace glc::bindings {

void BindMesh(py::module_& m) {
  m.def(
      "render_mesh_depth_cpu",
      [](const MaybeTensor& vertices, const MaybeTensor& faces, const MaybeTensor& cam_from_world,
         const std::array<double, 4>& intrinsics, double near, const MaybeTensor& depth,
         const MaybeTensor& face_ids) {
        TensorChecker check(TensorChecker::Backend::kCpu);
        const double* v =
            check.Required<const double>(vertices, "vertices", {TensorChecker::kAny, 3});
        const int32_t* f = check.Required<const int32_t>(faces, "faces", {TensorChecker::kAny, 3});
        const double* pose = check.Required<const double>(cam_from_world, "cam_from_world", {4, 4});
        float* out =
            check.Required<float>(depth, "depth", {TensorChecker::kAny, TensorChecker::kAny});
        int32_t* ids =
            check.Optional<int32_t>(face_ids, "face_ids", {depth->shape[0], depth->shape[1]});
        mesh::PinholeView view;
        view.fx = intrinsics[0];
        view.fy = intrinsics[1];
        view.cx = intrinsics[2];
        view.cy = intrinsics[3];
        view.height = static_cast<int>(depth->shape[0]);
        view.width = static_cast<int>(depth->shape[1]);
        mesh::RenderMeshDepth(v, vertices->shape[0], f, faces->shape[0], pose, view, near, out,
                              ids);
      },
      "vertices (V, 3) float64, faces (F, 3) int32, cam_from_world (4, 4) float64, intrinsics "
      "(fx, fy, cx, cy), near (m), depth (H, W) float32 written (0 = no surface), face_ids (H, W) "
      "int32 or None written (-1 = no surface).",
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
