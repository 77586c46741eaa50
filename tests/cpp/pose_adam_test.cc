// The pose step of pose_adam_impl.h: the series against the closed forms at their switch, the
// left Jacobian and the twist gradient against central differences, Adam's first step, and a
// non-finite gradient stopping the run.
#include "pose/pose_adam.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace glc::pose {
namespace {

using Pose = std::array<double, 16>;
using Twist = std::array<double, 6>;

Pose Exp(const Twist& xi) {
  Pose out;
  Se3Exp(xi.data(), out.data());
  return out;
}

Pose Mul(const Pose& a, const Pose& b) {
  Pose out;
  MatMul(a.data(), b.data(), 4, out.data());
  return out;
}

// L(T) = <W, T> for a fixed W: dL/dT = W.
constexpr std::array<float, 16> kW = {0.3f,  -1.2f, 0.7f, 2.0f, 1.1f, 0.4f, -0.5f, -1.5f,
                                      -0.8f, 0.9f,  0.2f, 0.6f, 0.0f, 0.0f, 0.0f,  0.0f};

double Loss(const Pose& T) {
  double sum = 0.0;
  for (int n = 0; n < 16; ++n) sum += kW[n] * T[n];
  return sum;
}

const Twist kInitTwist = {0.3, -0.1, 0.5, 0.4, -0.7, 0.2};

TEST(PoseStep, SeriesMatchClosedFormsWhereTheySwitch) {
  const double t = kSmallAngle * (1.0 - 1e-9);
  const Se3Coefficients series = CoefficientsOf(t);
  const double t2 = t * t, s = std::sin(t), c = std::cos(t);
  EXPECT_NEAR(series.a, s / t, 1e-14);
  EXPECT_NEAR(series.b, (1.0 - c) / t2, 1e-12);
  EXPECT_NEAR(series.c, (t - s) / (t2 * t), 1e-10);
  // The closed forms of d and e are the ones that lose digits here, not the series.
  EXPECT_NEAR(series.d, (t2 + 2.0 * c - 2.0) / (2.0 * t2 * t2), 1e-8);
  EXPECT_NEAR(series.e, (2.0 * t - 3.0 * s + t * c) / (2.0 * t2 * t2 * t), 1e-4);
}

// dL/dxi for L(xi) = <W, exp(xi^) T0> from TwistGradient (J(xi)^T w, what the step uses)
// against central differences of L.
void ExpectGradientMatchesDifferences(const Twist& xi) {
  double state[kStateSize] = {};
  const Pose T0 = Exp(kInitTwist);
  for (int k = 0; k < 6; ++k) state[kTwist + k] = xi[k];
  for (int n = 0; n < 16; ++n) state[kInit + n] = T0[n];
  double got[6];
  TwistGradient(state, kW.data(), got);
  for (int k = 0; k < 6; ++k) {
    const double h = 1e-6;
    Twist plus = xi, minus = xi;
    plus[k] += h, minus[k] -= h;
    const double want = (Loss(Mul(Exp(plus), T0)) - Loss(Mul(Exp(minus), T0))) / (2 * h);
    EXPECT_NEAR(got[k], want, 1e-7) << "entry " << k;
  }
}

TEST(PoseStep, TwistGradientMatchesCentralDifferences) {
  ExpectGradientMatchesDifferences({0.0, 0.0, 0.0, 0.0, 0.0, 0.0});
  ExpectGradientMatchesDifferences({0.02, -0.01, 0.03, 0.004, -0.002, 0.001});  // series
  ExpectGradientMatchesDifferences({0.2, 0.1, -0.3, 0.3, 0.5, -0.4});           // closed forms
}

PoseAdamSettings Settings() {
  PoseAdamSettings s;
  for (int k = 0; k < 6; ++k) s.learning_rates[k] = k < 3 ? 5e-3 : 2e-3;
  return s;
}

TEST(PoseStep, FirstAdamStepMovesEachEntryByItsRateAgainstTheGradient) {
  double state[kStateSize] = {};
  const Pose T0 = Exp(kInitTwist);
  for (int n = 0; n < 16; ++n) state[kInit + n] = T0[n];
  double g[6];
  TwistGradient(state, kW.data(), g);
  float pose[16];
  double twist[6];
  PoseAdamStepCpu(state, kW.data(), 0, Settings(), pose, twist);
  // Step 1: m / (sqrt(v) / sqrt(1 - b2)) * 1 / (1 - b1) = sign(g) up to eps.
  for (int k = 0; k < 6; ++k) {
    const double rate = k < 3 ? 5e-3 : 2e-3;
    EXPECT_NEAR(twist[k], -rate * (g[k] > 0 ? 1.0 : -1.0), rate * 1e-6) << "entry " << k;
    EXPECT_EQ(twist[k], state[kTwist + k]);
  }
  EXPECT_EQ(state[kSteps], 1.0);
  const Pose want = Mul(Exp({twist[0], twist[1], twist[2], twist[3], twist[4], twist[5]}), T0);
  for (int n = 0; n < 16; ++n) EXPECT_EQ(pose[n], static_cast<float>(want[n])) << n;
}

TEST(PoseStep, NonFiniteGradientStopsTheRun) {
  double state[kStateSize] = {};
  const Pose T0 = Exp(kInitTwist);
  for (int n = 0; n < 16; ++n) state[kInit + n] = T0[n];
  float pose[16];
  double twist[6];
  PoseAdamStepCpu(state, kW.data(), 0, Settings(), pose, twist);
  const Twist after_first = {twist[0], twist[1], twist[2], twist[3], twist[4], twist[5]};
  std::array<float, 16> bad = kW;
  bad[5] = std::numeric_limits<float>::quiet_NaN();
  PoseAdamStepCpu(state, bad.data(), 1, Settings(), pose, twist);
  EXPECT_EQ(state[kStopped], 2.0);  // 1 + the step whose gradient was not finite
  bad[5] = kW[5], bad[0] = std::numeric_limits<float>::infinity();
  PoseAdamStepCpu(state, kW.data(), 2, Settings(), pose, twist);  // a finite one changes nothing
  PoseAdamStepCpu(state, bad.data(), 3, Settings(), pose, twist);
  EXPECT_EQ(state[kStopped], 2.0);
  EXPECT_EQ(state[kSteps], 1.0);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(twist[k], after_first[k]);
  const Pose want = Mul(Exp(after_first), T0);
  for (int n = 0; n < 16; ++n) EXPECT_EQ(pose[n], static_cast<float>(want[n]));
}

TEST(PoseStep, SettingsOutOfRangeAreRefusedByName) {
  double state[kStateSize] = {};
  state[kInit] = state[kInit + 5] = state[kInit + 10] = state[kInit + 15] = 1.0;
  float pose[16];
  double twist[6];
  PoseAdamSettings s = Settings();
  s.beta1 = 1.0;
  EXPECT_THROW(PoseAdamStepCpu(state, kW.data(), 0, s, pose, twist), std::invalid_argument);
  s = Settings();
  s.learning_rates[4] = std::nan("");
  try {
    PoseAdamStepCpu(state, kW.data(), 0, s, pose, twist);
    FAIL() << "a NaN learning rate was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("learning rate 4"), std::string::npos) << e.what();
  }
  EXPECT_THROW(PoseAdamStepCpu(state, kW.data(), -1, Settings(), pose, twist),
               std::invalid_argument);
  EXPECT_EQ(state[kSteps], 0.0);  // nothing was stepped
}

}  // namespace
}  // namespace glc::pose
