// The tracking loss's arguments as both backends' bindings receive them (tensor_arg.h):
// inputs (rendered colour (H, W, 3), depth (H, W), alpha (H, W), observed colour (H, W, 3),
// depth (H, W)), params (color_weight, alpha_threshold, inlier_factor), gradients (colour,
// depth), loss, median and grad_loss as 0-d tensors. The mapping loss the same, with the
// rendered depth_sq after the depth (6 inputs) and params (color_l1_weight, depth_weight,
// uncertainty_floor).
#pragma once

#include <array>

#include "bindings/tensor_arg.h"
#include "loss/mapping_loss.h"
#include "loss/tracking_loss.h"

namespace glc::bindings {

using LossInputArgs = std::array<MaybeTensor, 5>;
using LossGradArgs = std::array<MaybeTensor, 2>;

loss::TrackingLossInputs TrackingInputsFrom(TensorChecker& check, const LossInputArgs& args);
loss::TrackingLossParams TrackingParams(const std::array<float, 3>& params);
loss::TrackingLossGrads TrackingGradsFrom(TensorChecker& check, const LossGradArgs& args,
                                          const LossInputArgs& inputs);

using MappingInputArgs = std::array<MaybeTensor, 6>;
loss::MappingLossInputs MappingInputsFrom(TensorChecker& check, const MappingInputArgs& args);
loss::MappingLossParams MappingParams(const std::array<float, 3>& params);
loss::MappingLossGrads MappingGradsFrom(TensorChecker& check, const LossGradArgs& args,
                                        const MappingInputArgs& inputs);

}  // namespace glc::bindings
