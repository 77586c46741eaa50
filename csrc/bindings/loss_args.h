// The tracking loss's arguments as both backends' bindings receive them (tensor_arg.h):
// inputs (rendered colour (H, W, 3), depth (H, W), alpha (H, W), observed colour (H, W, 3),
// depth (H, W)), params (color_weight, alpha_threshold, inlier_factor), gradients (colour,
// depth), loss, median and grad_loss as 0-d tensors.
#pragma once

#include <array>

#include "bindings/tensor_arg.h"
#include "loss/tracking_loss.h"

namespace glc::bindings {

using LossInputArgs = std::array<MaybeTensor, 5>;
using LossGradArgs = std::array<MaybeTensor, 2>;

loss::TrackingLossInputs TrackingInputsFrom(TensorChecker& check, const LossInputArgs& args);
loss::TrackingLossParams TrackingParams(const std::array<float, 3>& params);
loss::TrackingLossGrads TrackingGradsFrom(TensorChecker& check, const LossGradArgs& args,
                                          const LossInputArgs& inputs);

}  // namespace glc::bindings
