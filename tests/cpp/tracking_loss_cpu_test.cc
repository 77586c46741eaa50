// The CPU tracking loss on hand-computed pixels: mask, lower median, inlier bound, value and
// gradient (tracking_loss_impl.h states the model).
#include <gtest/gtest.h>

#include <stdexcept>
#include <vector>

#include "loss/tracking_loss.h"

namespace glc::loss {
namespace {

TrackingLossParams Params() {
  TrackingLossParams p;
  p.color_weight = 0.5f;
  p.alpha_threshold = 0.9f;
  p.inlier_factor = 3.0f;
  return p;
}

// Five pixels, colour error 0.3 in one channel each; rendered depth sum = D_hat (alpha 1).
struct FivePixels {
  std::vector<float> color = std::vector<float>(15, 0.5f);
  std::vector<float> observed_color = std::vector<float>(15, 0.5f);
  //                    e_d: 0.1   0.2   0.4   0.05  (masked) ; the last is a gross outlier
  std::vector<float> depth_hat{1.1f, 2.2f, 1.6f, 3.05f, 9.0f};
  std::vector<float> alpha{1.0f, 1.0f, 1.0f, 1.0f, 1.0f};
  std::vector<float> depth{1.0f, 2.0f, 2.0f, 3.0f, 1.0f};

  FivePixels() {
    for (int p = 0; p < 5; ++p) color[3 * p] = 0.8f;
    alpha[3] = 0.5f;  // pixel 3 outside M_alpha
  }
  TrackingLossInputs Inputs() const {
    TrackingLossInputs in;
    in.rendered_color = color.data();
    in.rendered_depth = depth_hat.data();
    in.rendered_alpha = alpha.data();
    in.observed_color = observed_color.data();
    in.observed_depth = depth.data();
    in.pixels = 5;
    return in;
  }
};

TEST(TrackingLossCpu, LowerMedianInlierBoundAndValue) {
  FivePixels px;
  px.depth_hat[3] = 3.05f * 0.5f;  // D_hat = S / alpha
  const TrackingLossValue v = TrackingLossCpu(px.Inputs(), Params(), 1);
  // M = {0, 1, 2, 4}, errors {0.1, 0.2, 0.4, 8.0}: the lower median is 0.2, bound 0.6.
  EXPECT_EQ(v.masked, 4);
  EXPECT_NEAR(v.median, 0.2f, 1e-6f);
  // Inliers 0, 1, 2: each 0.5 * 0.1 (colour 0.3 / 3) + 0.5 * e_d.
  const double expected = 3 * 0.05 + 0.5 * (0.1 + 0.2 + 0.4);
  EXPECT_NEAR(v.loss, expected / 5.0, 1e-6);
}

TEST(TrackingLossCpu, GradientIsSignOverAlphaForInliersOnly) {
  FivePixels px;
  px.alpha[0] = 0.95f;
  px.depth_hat[0] = 1.1f * 0.95f;
  std::vector<float> grad_color(15, -1.0f), grad_depth(5, -1.0f);
  const TrackingLossValue v = TrackingLossCpu(px.Inputs(), Params(), 2);
  TrackingLossBackwardCpu(px.Inputs(), Params(), v.median, 2.0f,
                          {grad_color.data(), grad_depth.data()}, 2);
  const float scale = 2.0f / 5.0f;
  EXPECT_NEAR(grad_color[0], 0.5f * scale / 3.0f, 1e-7f);
  EXPECT_EQ(grad_color[1], 0.0f);  // no colour error in channel 1
  EXPECT_NEAR(grad_depth[0], 0.5f * scale / 0.95f, 1e-6f);
  EXPECT_NEAR(grad_depth[2], -0.5f * scale, 1e-6f);  // D_hat below D
  EXPECT_EQ(grad_depth[3], 0.0f);                    // outside M
  EXPECT_EQ(grad_depth[4], 0.0f);                    // outlier
  EXPECT_EQ(grad_color[12], 0.0f);
}

TEST(TrackingLossCpu, EmptyMaskGivesZero) {
  FivePixels px;
  px.depth.assign(5, 0.0f);
  const TrackingLossValue v = TrackingLossCpu(px.Inputs(), Params(), 1);
  EXPECT_EQ(v.masked, 0);
  EXPECT_EQ(v.median, 0.0f);
  EXPECT_EQ(v.loss, 0.0f);
}

TEST(TrackingLossCpu, RejectsBadParameters) {
  FivePixels px;
  TrackingLossParams p = Params();
  p.inlier_factor = 0.0f;
  EXPECT_THROW(TrackingLossCpu(px.Inputs(), p, 1), std::invalid_argument);
  p = Params();
  p.color_weight = 1.5f;
  EXPECT_THROW(TrackingLossCpu(px.Inputs(), p, 1), std::invalid_argument);
  TrackingLossInputs empty = px.Inputs();
  empty.pixels = 0;
  EXPECT_THROW(TrackingLossCpu(empty, Params(), 1), std::invalid_argument);
}

}  // namespace
}  // namespace glc::loss
