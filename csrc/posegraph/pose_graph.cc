#include "posegraph/pose_graph.h"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <memory>

#include "common/check.h"
#include "posegraph/pose_graph_error.h"

namespace glc::posegraph {
namespace {

bool IsFinite(const Rigid3& pose) {
  return pose.q.coeffs().allFinite() && pose.p.allFinite() && pose.q.norm() > 0;
}

// S with S^T S = information, for a symmetric positive semi-definite information matrix.
Information SqrtInformation(const Information& information) {
  const Eigen::SelfAdjointEigenSolver<Information> eigen(information);
  const Eigen::Matrix<double, 6, 1> root = eigen.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return root.asDiagonal() * eigen.eigenvectors().transpose();
}

}  // namespace

void PoseGraph::AddNode(int64_t id, const Rigid3& world_from_node) {
  GLC_CHECK_ARG(nodes_.count(id) == 0, "node ", id, " already exists");
  GLC_CHECK_ARG(IsFinite(world_from_node), "world_from_node of node ", id, " is not finite");
  Rigid3 pose = world_from_node;
  pose.q.normalize();
  nodes_[id] = pose;
}

void PoseGraph::AddEdge(const Edge& edge) {
  GLC_CHECK_ARG(nodes_.count(edge.i), "edge (", edge.i, ", ", edge.j, "): unknown node ", edge.i);
  GLC_CHECK_ARG(nodes_.count(edge.j), "edge (", edge.i, ", ", edge.j, "): unknown node ", edge.j);
  GLC_CHECK_ARG(edge.i != edge.j, "edge (", edge.i, ", ", edge.j, ") joins a node to itself");
  GLC_CHECK_ARG(IsFinite(edge.i_from_j), "edge (", edge.i, ", ", edge.j,
                "): i_from_j is not finite");
  const Information& info = edge.information;
  GLC_CHECK_ARG(info.allFinite(), "edge (", edge.i, ", ", edge.j, "): information is not finite");
  const double scale = std::max(1.0, info.cwiseAbs().maxCoeff());
  GLC_CHECK_ARG((info - info.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * scale, "edge (", edge.i,
                ", ", edge.j, "): information is not symmetric");
  const double min_eigenvalue =
      Eigen::SelfAdjointEigenSolver<Information>(info, Eigen::EigenvaluesOnly)
          .eigenvalues()
          .minCoeff();
  GLC_CHECK_ARG(min_eigenvalue >= -1e-9 * scale, "edge (", edge.i, ", ", edge.j,
                "): information is not positive semi-definite (eigenvalue ", min_eigenvalue, ")");
  Edge stored = edge;
  stored.i_from_j.q.normalize();
  edges_.push_back(stored);
}

void PoseGraph::SetFixed(int64_t id, bool fixed) {
  GLC_CHECK_ARG(nodes_.count(id), "set_fixed: unknown node ", id);
  if (fixed)
    fixed_.insert(id);
  else
    fixed_.erase(id);
}

std::vector<int64_t> PoseGraph::FixedNodes() const {
  if (!fixed_.empty()) return {fixed_.begin(), fixed_.end()};
  if (nodes_.empty()) return {};
  return {nodes_.begin()->first};
}

const Rigid3& PoseGraph::Pose(int64_t id) const {
  const auto it = nodes_.find(id);
  GLC_CHECK_ARG(it != nodes_.end(), "unknown node ", id);
  return it->second;
}

void PoseGraph::SetPose(int64_t id, const Rigid3& world_from_node) {
  GLC_CHECK_ARG(nodes_.count(id), "unknown node ", id);
  GLC_CHECK_ARG(IsFinite(world_from_node), "world_from_node of node ", id, " is not finite");
  nodes_[id] = world_from_node;
  nodes_[id].q.normalize();
}

double PoseGraph::Cost() const {
  double cost = 0;
  for (const Edge& edge : edges_) {
    const Rigid3& a = nodes_.at(edge.i);
    const Rigid3& b = nodes_.at(edge.j);
    const RelativePoseError error(edge.i_from_j, SqrtInformation(edge.information));
    double residual[6];
    error(a.q.coeffs().data(), a.p.data(), b.q.coeffs().data(), b.p.data(), residual);
    for (double r : residual) cost += 0.5 * r * r;
  }
  return cost;
}

Summary PoseGraph::Optimize(const Options& options) {
  GLC_CHECK_ARG(options.max_iterations > 0, "max_iterations must be > 0");
  GLC_CHECK_ARG(options.robust_scale > 0, "robust_scale must be > 0");
  Summary summary;
  if (edges_.empty()) {
    summary.termination = "NO_EDGES";
    summary.usable = true;
    return summary;
  }
  ceres::Problem problem;
  ceres::Manifold* quaternion_manifold = new ceres::EigenQuaternionManifold;
  for (const Edge& edge : edges_) {
    Rigid3& a = nodes_.at(edge.i);
    Rigid3& b = nodes_.at(edge.j);
    ceres::LossFunction* loss = nullptr;
    if (edge.robust) {
      if (options.robust_loss == Options::RobustLoss::kHuber)
        loss = new ceres::HuberLoss(options.robust_scale);
      else
        loss = new ceres::CauchyLoss(options.robust_scale);
    }
    problem.AddResidualBlock(
        RelativePoseError::Create(edge.i_from_j, SqrtInformation(edge.information)), loss,
        a.q.coeffs().data(), a.p.data(), b.q.coeffs().data(), b.p.data());
  }
  for (auto& [id, pose] : nodes_) {
    if (!problem.HasParameterBlock(pose.q.coeffs().data())) continue;  // isolated node
    problem.SetManifold(pose.q.coeffs().data(), quaternion_manifold);
  }
  for (const int64_t id : FixedNodes()) {
    Rigid3& pose = nodes_.at(id);
    if (!problem.HasParameterBlock(pose.q.coeffs().data())) continue;
    problem.SetParameterBlockConstant(pose.q.coeffs().data());
    problem.SetParameterBlockConstant(pose.p.data());
  }

  ceres::Solver::Options solver;
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  solver.max_num_iterations = options.max_iterations;
  solver.function_tolerance = options.function_tolerance;
  solver.gradient_tolerance = options.gradient_tolerance;
  solver.parameter_tolerance = options.parameter_tolerance;
  solver.num_threads = options.num_threads;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary result;
  const auto start = std::chrono::steady_clock::now();
  ceres::Solve(solver, &problem, &result);
  summary.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  summary.iterations = static_cast<int>(result.iterations.size()) - 1;
  summary.initial_cost = result.initial_cost;
  summary.final_cost = result.final_cost;
  summary.termination = ceres::TerminationTypeToString(result.termination_type);
  summary.usable = result.IsSolutionUsable();
  summary.report = result.BriefReport();
  for (auto& [id, pose] : nodes_) pose.q.normalize();
  return summary;
}

}  // namespace glc::posegraph
