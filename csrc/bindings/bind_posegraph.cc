// Pose graph bindings: poses cross as (quat_xyzw (4,), translation (3,)) pairs; the 4x4
// conversions and g2o files live in glc_slam/posegraph.py. The GIL is released in Optimize.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/bind.h"
#include "posegraph/pose_graph.h"

namespace py = pybind11;

namespace glc::bindings {
namespace {

using posegraph::Rigid3;

Rigid3 MakeRigid(const Eigen::Vector4d& quat_xyzw, const Eigen::Vector3d& translation) {
  Rigid3 pose;
  pose.q.coeffs() = quat_xyzw;
  pose.p = translation;
  return pose;
}

py::tuple RigidTuple(const Rigid3& pose) {
  return py::make_tuple(Eigen::Vector4d(pose.q.coeffs()), Eigen::Vector3d(pose.p));
}

}  // namespace

void BindPoseGraph(py::module_& m) {
  using posegraph::Options;
  using posegraph::PoseGraph;
  using posegraph::Summary;

  py::enum_<Options::RobustLoss>(m, "RobustLoss")
      .value("HUBER", Options::RobustLoss::kHuber)
      .value("CAUCHY", Options::RobustLoss::kCauchy);

  py::class_<Options>(m, "PoseGraphOptions")
      .def(py::init<>())
      .def_readwrite("max_iterations", &Options::max_iterations)
      .def_readwrite("robust_loss", &Options::robust_loss)
      .def_readwrite("robust_scale", &Options::robust_scale)
      .def_readwrite("function_tolerance", &Options::function_tolerance)
      .def_readwrite("gradient_tolerance", &Options::gradient_tolerance)
      .def_readwrite("parameter_tolerance", &Options::parameter_tolerance)
      .def_readwrite("num_threads", &Options::num_threads);

  py::class_<Summary>(m, "PoseGraphSummary")
      .def_readonly("iterations", &Summary::iterations)
      .def_readonly("initial_cost", &Summary::initial_cost)
      .def_readonly("final_cost", &Summary::final_cost)
      .def_readonly("termination", &Summary::termination)
      .def_readonly("time_s", &Summary::time_s)
      .def_readonly("usable", &Summary::usable)
      .def_readonly("report", &Summary::report)
      .def("__repr__", [](const Summary& s) { return "PoseGraphSummary(" + s.report + ")"; });

  py::class_<PoseGraph>(m, "PoseGraphCore")
      .def(py::init<>())
      .def("add_node",
           [](PoseGraph& g, int64_t id, const Eigen::Vector4d& quat_xyzw,
              const Eigen::Vector3d& translation) {
             g.AddNode(id, MakeRigid(quat_xyzw, translation));
           })
      .def("add_edge",
           [](PoseGraph& g, int64_t i, int64_t j, const Eigen::Vector4d& quat_xyzw,
              const Eigen::Vector3d& translation, const posegraph::Information& information,
              bool robust) {
             g.AddEdge({i, j, MakeRigid(quat_xyzw, translation), information, robust});
           })
      .def("set_fixed", &PoseGraph::SetFixed)
      .def("fixed_nodes", &PoseGraph::FixedNodes)
      .def("set_pose",
           [](PoseGraph& g, int64_t id, const Eigen::Vector4d& quat_xyzw,
              const Eigen::Vector3d& translation) {
             g.SetPose(id, MakeRigid(quat_xyzw, translation));
           })
      .def("pose", [](const PoseGraph& g, int64_t id) { return RigidTuple(g.Pose(id)); })
      .def("node_ids",
           [](const PoseGraph& g) {
             std::vector<int64_t> ids;
             for (const auto& [id, pose] : g.Poses()) ids.push_back(id);
             return ids;
           })
      .def("edges",
           [](const PoseGraph& g) {
             py::list edges;
             for (const auto& e : g.Edges())
               edges.append(
                   py::make_tuple(e.i, e.j, RigidTuple(e.i_from_j), e.information, e.robust));
             return edges;
           })
      .def("cost", &PoseGraph::Cost)
      .def("optimize", &PoseGraph::Optimize, py::arg("options"),
           py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
