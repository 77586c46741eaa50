// One step of Adam on the twist of a camera pose, from the rasterizer's gradient with respect
// to the 4x4 pose, written once for the CPU and CUDA backends (pose_adam.h). On a GPU the
// step runs on the device, so the render-loss tracker's iterations never wait for the host:
// the gradient stays where the rasterizer wrote it and the next pose is written there.
//
// The twist xi (se3_impl.h: translation first, on the left) is optimised with
// cam_from_world(xi) = exp(xi^) T0. The rasterizer returns G = dL/dT for the rendered pose
// T = exp(xi^) T0. By the left Jacobian J(xi) of SE(3),
//
//   exp((xi + d)^) = exp((J(xi) d)^) exp(xi^) + O(|d|^2),
//
// so L(xi + d) = L(exp((J d)^) T) and, with the generators E_k of se(3) (d^ = sum d_k E_k),
//
//   dL/dxi = J(xi)^T w,    w_k = <G, E_k T> = <G T^T, E_k>.
//
// With A = G T^T: for the translation generators <A, E_k> = A[k][3]; for the rotation ones
// it is the component of A[:3, :3]'s skew part: (A21 - A12, A02 - A20, A10 - A01).
//
// Adam (torch.optim.Adam's update: no weight decay, no amsgrad; one learning rate per twist
// entry), with g = dL/dxi and t the number of steps taken including this one:
//
//   m <- b1 m + (1 - b1) g,   v <- b2 v + (1 - b2) g^2,
//   xi <- xi - (lr / (1 - b1^t)) m / (sqrt(v) / sqrt(1 - b2^t) + eps).
//
// A gradient that is not finite stops the run: the state records the step, and xi (so the
// pose written) stays as it was from then on; the caller treats every later loss as lost.
#pragma once

#include <cmath>

#include "common/host_device.h"
#include "common/se3_impl.h"

namespace glc::pose {

// The state, one float64 array of kStateSize on the backend's device.
inline constexpr int kTwist = 0;          // xi (6)
inline constexpr int kFirstMoment = 6;    // m (6)
inline constexpr int kSecondMoment = 12;  // v (6)
inline constexpr int kSteps = 18;         // steps taken
inline constexpr int kStopped = 19;       // 0, or 1 + the step whose gradient was not finite
inline constexpr int kInit = 20;          // T0 = cam_from_world at xi = 0, row-major (16)
inline constexpr int kStateSize = 36;

struct PoseAdamSettings {
  double learning_rates[6] = {};  // per twist entry (translation first)
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
};

// x - x is 0 for every finite x and NaN for inf and NaN (no fast-math in this build).
GLC_HOST_DEVICE bool IsFinite(double x) { return x - x == 0.0; }

// out = exp(xi^) T0 from the state.
GLC_HOST_DEVICE void PoseOfState(const double* state, double* out) {
  double exp_xi[16];
  Se3Exp(state + kTwist, exp_xi);
  MatMul(exp_xi, state + kInit, 4, out);
}

// dL/dxi at the state's xi from G = dL/dT (row-major 4x4), T the pose of the state.
GLC_HOST_DEVICE void TwistGradient(const double* state, const float* grad_pose, double* out) {
  double T[16];
  PoseOfState(state, T);
  double A[16];  // G T^T
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      double sum = 0.0;
      for (int k = 0; k < 4; ++k) sum += static_cast<double>(grad_pose[4 * i + k]) * T[4 * j + k];
      A[4 * i + j] = sum;
    }
  const double w[6] = {A[3], A[7], A[11], A[9] - A[6], A[2] - A[8], A[4] - A[1]};
  Se3LeftJacobianTransposeTimes(state + kTwist, w, out);
}

// Step `step` (0-based) of a run: updates the state from grad_pose, the gradient at the pose
// the state gave before, and writes the new pose (float32, row-major 4x4) and twist (6).
GLC_HOST_DEVICE void PoseAdamStep(double* state, const float* grad_pose, int step,
                                  const PoseAdamSettings& settings, float* next_pose,
                                  double* next_twist) {
  if (state[kStopped] == 0.0) {
    double g[6];
    TwistGradient(state, grad_pose, g);
    bool finite = true;
    for (int k = 0; k < 6; ++k) finite = finite && IsFinite(g[k]);
    if (!finite) {
      state[kStopped] = 1.0 + step;
    } else {
      const double t = state[kSteps] + 1.0;
      state[kSteps] = t;
      const double b1 = settings.beta1, b2 = settings.beta2;
      const double bias1 = 1.0 - pow(b1, t);
      const double bias2_sqrt = sqrt(1.0 - pow(b2, t));
      for (int k = 0; k < 6; ++k) {
        double& m = state[kFirstMoment + k];
        double& v = state[kSecondMoment + k];
        m = b1 * m + (1.0 - b1) * g[k];
        v = b2 * v + (1.0 - b2) * g[k] * g[k];
        const double denominator = sqrt(v) / bias2_sqrt + settings.eps;
        state[kTwist + k] -= (settings.learning_rates[k] / bias1) * m / denominator;
      }
    }
  }
  double T[16];
  PoseOfState(state, T);
  for (int n = 0; n < 16; ++n) next_pose[n] = static_cast<float>(T[n]);
  for (int k = 0; k < 6; ++k) next_twist[k] = state[kTwist + k];
}

}  // namespace glc::pose
