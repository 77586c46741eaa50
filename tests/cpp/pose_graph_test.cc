// Pose graph on synthetic graphs with known solutions.
#include "posegraph/pose_graph.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace glc::posegraph {
namespace {

Rigid3 Compose(const Rigid3& a_from_b, const Rigid3& b_from_c) {
  return {a_from_b.q * b_from_c.q, a_from_b.q * b_from_c.p + a_from_b.p};
}

Rigid3 Inverse(const Rigid3& a_from_b) {
  const Eigen::Quaterniond q = a_from_b.q.conjugate();
  return {q, -(q * a_from_b.p)};
}

Rigid3 Between(const Rigid3& world_from_i, const Rigid3& world_from_j) {
  return Compose(Inverse(world_from_i), world_from_j);
}

Rigid3 Perturb(const Rigid3& pose, double rotation_sigma, double translation_sigma,
               std::mt19937* rng) {
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector3d axis_angle(n(*rng), n(*rng), n(*rng));
  const Eigen::Vector3d rv = rotation_sigma * axis_angle;
  const Eigen::Quaterniond dq(Eigen::AngleAxisd(rv.norm(), rv.normalized()));
  return {pose.q * dq, pose.p + translation_sigma * Eigen::Vector3d(n(*rng), n(*rng), n(*rng))};
}

double PositionError(const Rigid3& a, const Rigid3& b) { return (a.p - b.p).norm(); }

// A ring of `count` poses on a circle of radius 5 m, each looking along the tangent.
std::vector<Rigid3> Ring(int count) {
  std::vector<Rigid3> poses;
  for (int k = 0; k < count; ++k) {
    const double angle = 2 * M_PI * k / count;
    Rigid3 pose;
    pose.q = Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()));
    pose.p = Eigen::Vector3d(5 * std::cos(angle), 5 * std::sin(angle), 0.1 * std::sin(3 * angle));
    poses.push_back(pose);
  }
  return poses;
}

// Odometry with noise, integrated into a drifting initial guess; returns the graph.
PoseGraph NoisyRing(const std::vector<Rigid3>& truth, unsigned seed, bool with_loop,
                    std::vector<Rigid3>* measured_odometry = nullptr) {
  std::mt19937 rng(seed);
  PoseGraph graph;
  Rigid3 guess = truth[0];
  graph.AddNode(0, guess);
  const int n = static_cast<int>(truth.size());
  Information info = Information::Identity();
  info.topLeftCorner<3, 3>() *= 1.0 / (0.02 * 0.02);
  info.bottomRightCorner<3, 3>() *= 1.0 / (0.005 * 0.005);
  for (int k = 1; k < n; ++k) {
    const Rigid3 odo = Perturb(Between(truth[k - 1], truth[k]), 0.005, 0.02, &rng);
    if (measured_odometry) measured_odometry->push_back(odo);
    guess = Compose(guess, odo);
    graph.AddNode(k, guess);
    graph.AddEdge({k - 1, k, odo, info, false});
  }
  if (with_loop) graph.AddEdge({n - 1, 0, Between(truth[n - 1], truth[0]), 100 * info, false});
  return graph;
}

TEST(PoseGraph, LoopEdgeBringsTheRingBackToTheTruth) {
  const std::vector<Rigid3> truth = Ring(40);
  PoseGraph drifting = NoisyRing(truth, 1, false);
  PoseGraph closed = NoisyRing(truth, 1, true);
  double drift = 0;
  for (int k = 0; k < 40; ++k) drift = std::max(drift, PositionError(drifting.Pose(k), truth[k]));
  ASSERT_GT(drift, 0.3);  // the odometry alone drifts by more than 30 cm

  Options options;
  const Summary summary = closed.Optimize(options);
  EXPECT_TRUE(summary.usable) << summary.report;
  EXPECT_LT(summary.final_cost, summary.initial_cost);
  double worst = 0;
  for (int k = 0; k < 40; ++k) worst = std::max(worst, PositionError(closed.Pose(k), truth[k]));
  // Odometry noise (2 cm, 0.3 degrees per step, matching the information) over 40 steps,
  // pinned at both ends: a random-walk bridge. Its largest deviation, about half the free
  // walk's, stays well below the open chain's drift.
  printf("drift %.3f m, after loop closure %.3f m\n", drift, worst);
  EXPECT_LT(worst, 0.25);
  EXPECT_LT(worst, 0.6 * drift);
}

TEST(PoseGraph, GaugeNodeStaysFixed) {
  const std::vector<Rigid3> truth = Ring(20);
  PoseGraph graph = NoisyRing(truth, 2, true);
  graph.SetFixed(5);
  const Rigid3 before = graph.Pose(5);
  graph.Optimize(Options{});
  EXPECT_EQ(graph.Pose(5).p, before.p);
  EXPECT_NEAR(graph.Pose(5).q.angularDistance(before.q), 0.0, 1e-12);
  EXPECT_EQ(graph.FixedNodes(), std::vector<int64_t>{5});

  PoseGraph default_gauge = NoisyRing(truth, 2, true);
  const Rigid3 first = default_gauge.Pose(0);
  default_gauge.Optimize(Options{});
  EXPECT_EQ(default_gauge.Pose(0).p, first.p);
}

TEST(PoseGraph, InformationWeightingPullsTowardsTheConfidentEdge) {
  // Two edges from node 0 to node 1 that disagree by 1 m in x: the solution lies at the
  // information-weighted mean, here 0.9 of the way towards the ten-times-stronger edge.
  auto solve = [](double weight_a, double weight_b) {
    PoseGraph graph;
    graph.AddNode(0, Rigid3{});
    Rigid3 start;
    start.p = Eigen::Vector3d(0.5, 0.2, 0);
    graph.AddNode(1, start);
    Rigid3 a, b;
    a.p = Eigen::Vector3d(1, 0, 0);
    b.p = Eigen::Vector3d(2, 0, 0);
    graph.AddEdge({0, 1, a, weight_a * Information::Identity(), false});
    graph.AddEdge({0, 1, b, weight_b * Information::Identity(), false});
    Options options;
    options.function_tolerance = 1e-14;
    options.parameter_tolerance = 1e-14;
    graph.Optimize(options);
    return graph.Pose(1).p.x();
  };
  EXPECT_NEAR(solve(1, 1), 1.5, 1e-6);
  EXPECT_NEAR(solve(1, 9), 1.9, 1e-6);
  EXPECT_NEAR(solve(9, 1), 1.1, 1e-6);
}

TEST(PoseGraph, RobustLossSurvivesAGrosslyWrongLoopEdge) {
  const std::vector<Rigid3> truth = Ring(30);
  PoseGraph clean = NoisyRing(truth, 3, true);
  clean.Optimize(Options{});
  // The same graph plus a false loop: node 15 claimed 5 m away from where it is, as seen from
  // node 0, with a confident information matrix.
  auto deviation_with_outlier = [&](bool robust) {
    PoseGraph graph = NoisyRing(truth, 3, true);
    Rigid3 wrong = Between(truth[0], truth[15]);
    wrong.p += Eigen::Vector3d(4, -3, 1);
    graph.AddEdge({0, 15, wrong, Information::Identity() * 2500, robust});
    graph.Optimize(Options{});
    double worst = 0;
    for (int k = 0; k < 30; ++k)
      worst = std::max(worst, PositionError(graph.Pose(k), clean.Pose(k)));
    return worst;
  };
  const double with_robust = deviation_with_outlier(true);
  const double without = deviation_with_outlier(false);
  printf("deviation from the clean solution: robust %.3f m, plain %.3f m\n", with_robust, without);
  EXPECT_LT(with_robust, 0.05);  // the Cauchy loss all but ignores the outlier
  EXPECT_GT(without, 1.0);       // a plain quadratic edge drags the ring by metres
}

TEST(PoseGraph, CostIsHalfTheWhitenedSquaredError) {
  PoseGraph graph;
  graph.AddNode(0, Rigid3{});
  Rigid3 p1;
  p1.p = Eigen::Vector3d(1, 0, 0);
  p1.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()));
  graph.AddNode(1, p1);
  Rigid3 measured;
  measured.p = Eigen::Vector3d(1.2, 0, 0);
  Information info = Information::Identity();
  info(0, 0) = 4;
  info(5, 5) = 9;
  graph.AddEdge({0, 1, measured, info, false});
  // e_t = (-0.2, 0, 0), e_r = (0, 0, 0.1): cost = 1/2 (4 * 0.04 + 9 * 0.01) = 0.125.
  EXPECT_NEAR(graph.Cost(), 0.125, 1e-12);
}

TEST(PoseGraph, RejectsInvalidInput) {
  PoseGraph graph;
  graph.AddNode(0, Rigid3{});
  graph.AddNode(1, Rigid3{});
  EXPECT_THROW(graph.AddNode(1, Rigid3{}), std::invalid_argument);
  Rigid3 bad;
  bad.p.x() = NAN;
  EXPECT_THROW(graph.AddNode(2, bad), std::invalid_argument);
  EXPECT_THROW(graph.AddEdge({0, 7, Rigid3{}, Information::Identity(), false}),
               std::invalid_argument);
  EXPECT_THROW(graph.AddEdge({1, 1, Rigid3{}, Information::Identity(), false}),
               std::invalid_argument);
  Information asymmetric = Information::Identity();
  asymmetric(0, 1) = 0.5;
  EXPECT_THROW(graph.AddEdge({0, 1, Rigid3{}, asymmetric, false}), std::invalid_argument);
  Information indefinite = Information::Identity();
  indefinite(2, 2) = -1;
  EXPECT_THROW(graph.AddEdge({0, 1, Rigid3{}, indefinite, false}), std::invalid_argument);
  Information semidefinite = Information::Identity();
  semidefinite(5, 5) = 0;
  EXPECT_NO_THROW(graph.AddEdge({0, 1, Rigid3{}, semidefinite, false}));
  EXPECT_THROW(graph.SetFixed(9), std::invalid_argument);
}

}  // namespace
}  // namespace glc::posegraph
