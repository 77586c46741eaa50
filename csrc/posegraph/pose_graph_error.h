// The relative-pose error term of an edge.
//
// Nodes store world_from_i = (q_i, p_i). The estimated relative pose is
//     q_ij = q_i^-1 q_j,   p_ij = q_i^-1 (p_j - p_i)          (i_from_j)
// and with the measurement (q_m, p_m) the 6-vector error is the measured-frame difference
// Delta = measured^-1 (i_from_j) = (q_m^-1 q_ij, q_m^-1 (p_ij - p_m)):
//     e_t = q_m^-1 (p_ij - p_m)           (metres, in the measured frame j)
//     e_r = Log(q_m^-1 q_ij)              (the rotation vector of the error rotation)
// in the g2o order [e_t; e_r]. This is the error g2o's EdgeSE3 and GTSAM's
// BetweenFactor<Pose3> use (g2o: the same translation, the rotation as the quaternion's vector
// part ~ e_r / 2; GTSAM: Logmap(Delta), whose translation part equals e_t to first order), so
// an information matrix read from a g2o file weighs the directions it was written for, also
// when its translation block is anisotropic. (Ceres' pose_graph_3d example takes
// p_ij - p_m in frame i instead, which rotates such a block by q_m.) The residual is whitened
// by S with S^T S = information (from the eigendecomposition, so a positive semi-definite
// information works), and Ceres minimises
//     1/2 sum_edges |S e|^2 = 1/2 sum_edges e^T information e.
#pragma once

#include <ceres/autodiff_cost_function.h>
#include <ceres/rotation.h>

#include "posegraph/pose_graph.h"

namespace glc::posegraph {

class RelativePoseError {
 public:
  RelativePoseError(const Rigid3& i_from_j_measured, const Information& sqrt_information)
      : measured_(i_from_j_measured), sqrt_information_(sqrt_information) {}

  template <typename T>
  bool operator()(const T* const q_i_ptr, const T* const p_i_ptr, const T* const q_j_ptr,
                  const T* const p_j_ptr, T* residual_ptr) const {
    Eigen::Map<const Eigen::Quaternion<T>> q_i(q_i_ptr), q_j(q_j_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_i(p_i_ptr), p_j(p_j_ptr);
    const Eigen::Quaternion<T> q_i_inverse = q_i.conjugate();
    const Eigen::Quaternion<T> q_ij = q_i_inverse * q_j;
    const Eigen::Matrix<T, 3, 1> p_ij = q_i_inverse * (p_j - p_i);

    Eigen::Matrix<T, 6, 1> error;
    const Eigen::Quaternion<T> q_m_inverse = measured_.q.template cast<T>().conjugate();
    error.template head<3>() = q_m_inverse * (p_ij - measured_.p.template cast<T>());
    const Eigen::Quaternion<T> delta = q_m_inverse * q_ij;
    // Eigen stores (x, y, z, w); Ceres' QuaternionToAngleAxis wants (w, x, y, z). Take the
    // shorter rotation (w >= 0) so that the angle stays within [0, pi].
    const T sign = delta.w() < T(0) ? T(-1) : T(1);
    const T wxyz[4] = {sign * delta.w(), sign * delta.x(), sign * delta.y(), sign * delta.z()};
    T rotation_vector[3];
    ceres::QuaternionToAngleAxis(wxyz, rotation_vector);
    for (int k = 0; k < 3; ++k) error(3 + k) = rotation_vector[k];

    Eigen::Map<Eigen::Matrix<T, 6, 1>> residual(residual_ptr);
    residual = sqrt_information_.template cast<T>() * error;
    return true;
  }

  static ceres::CostFunction* Create(const Rigid3& measured, const Information& sqrt_info) {
    return new ceres::AutoDiffCostFunction<RelativePoseError, 6, 4, 3, 4, 3>(
        new RelativePoseError(measured, sqrt_info));
  }

  EIGEN_MAKE_ALIGNED_OPERATOR_NEW

 private:
  Rigid3 measured_;
  Information sqrt_information_;
};

}  // namespace glc::posegraph
