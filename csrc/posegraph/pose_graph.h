// SE(3) pose graph optimisation on Ceres (the paper's Eq. 14): nodes are keyframe poses
// world_from_node, edges relative-pose measurements i_from_j with 6x6 information matrices,
// solved with Levenberg-Marquardt and sparse normal Cholesky (SuiteSparse).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace glc::posegraph {

// A rigid transform b_from_a: x_b = q * x_a + p.
struct Rigid3 {
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
};

// Information in the g2o order: translation (x, y, z) first, then rotation (rx, ry, rz).
using Information = Eigen::Matrix<double, 6, 6>;

struct Edge {
  int64_t i = 0, j = 0;
  Rigid3 i_from_j;
  Information information = Information::Identity();
  bool robust = false;  // apply Options::robust_loss (meant for loop edges)
};

struct Options {
  enum class RobustLoss { kHuber, kCauchy };
  int max_iterations = 100;
  RobustLoss robust_loss = RobustLoss::kCauchy;
  double robust_scale = 1.0;  // in units of the whitened residual (sigmas)
  double function_tolerance = 1e-6;
  double gradient_tolerance = 1e-10;
  double parameter_tolerance = 1e-8;
  int num_threads = 1;
};

struct Summary {
  int iterations = 0;
  double initial_cost = 0;  // Ceres' cost: 1/2 sum of squared whitened residuals (robustified)
  double final_cost = 0;
  std::string termination;  // CONVERGENCE, NO_CONVERGENCE, FAILURE, ...
  double time_s = 0;
  bool usable = false;
  std::string report;  // Ceres' one-line summary
};

class PoseGraph {
 public:
  // Throws std::invalid_argument for a duplicate id or a non-finite pose.
  void AddNode(int64_t id, const Rigid3& world_from_node);
  // Throws std::invalid_argument for an unknown node, i == j, a non-finite measurement, or
  // an information matrix that is not symmetric positive semi-definite.
  void AddEdge(const Edge& edge);
  // Fixed nodes do not move (the gauge). With none set, the lowest id is fixed.
  void SetFixed(int64_t id, bool fixed = true);

  Summary Optimize(const Options& options);

  // 1/2 sum of squared whitened residuals of every edge, without robust losses: one and the
  // same function for comparing solutions (ours, GTSAM's) on a graph.
  double Cost() const;

  const Rigid3& Pose(int64_t id) const;
  void SetPose(int64_t id, const Rigid3& world_from_node);
  const std::map<int64_t, Rigid3>& Poses() const { return nodes_; }
  const std::vector<Edge>& Edges() const { return edges_; }
  std::vector<int64_t> FixedNodes() const;

 private:
  std::map<int64_t, Rigid3> nodes_;
  std::vector<Edge> edges_;
  std::set<int64_t> fixed_;
};

}  // namespace glc::posegraph
