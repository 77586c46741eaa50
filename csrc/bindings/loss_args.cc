#include "bindings/loss_args.h"

namespace glc::bindings {

loss::TrackingLossInputs TrackingInputsFrom(TensorChecker& check, const LossInputArgs& args) {
  constexpr int64_t kAny = TensorChecker::kAny;
  loss::TrackingLossInputs in;
  in.rendered_depth = check.Required<const float>(args[1], "rendered depth", {kAny, kAny});
  const int64_t h = args[1]->shape[0], w = args[1]->shape[1];
  in.rendered_color = check.Required<const float>(args[0], "rendered color", {h, w, 3});
  in.rendered_alpha = check.Required<const float>(args[2], "rendered alpha", {h, w});
  in.observed_color = check.Required<const float>(args[3], "rgb", {h, w, 3});
  in.observed_depth = check.Required<const float>(args[4], "depth", {h, w});
  in.pixels = h * w;
  return in;
}

loss::TrackingLossParams TrackingParams(const std::array<float, 3>& params) {
  loss::TrackingLossParams p;
  p.color_weight = params[0];
  p.alpha_threshold = params[1];
  p.inlier_factor = params[2];
  return p;
}

loss::TrackingLossGrads TrackingGradsFrom(TensorChecker& check, const LossGradArgs& args,
                                          const LossInputArgs& inputs) {
  const int64_t h = inputs[1]->shape[0], w = inputs[1]->shape[1];
  loss::TrackingLossGrads g;
  g.rendered_color = check.Required<float>(args[0], "grad rendered color", {h, w, 3});
  g.rendered_depth = check.Required<float>(args[1], "grad rendered depth", {h, w});
  return g;
}

loss::MappingLossInputs MappingInputsFrom(TensorChecker& check, const MappingInputArgs& args) {
  constexpr int64_t kAny = TensorChecker::kAny;
  loss::MappingLossInputs in;
  in.rendered_depth = check.Required<const float>(args[1], "rendered depth", {kAny, kAny});
  const int64_t h = args[1]->shape[0], w = args[1]->shape[1];
  in.rendered_color = check.Required<const float>(args[0], "rendered color", {h, w, 3});
  in.rendered_depth_sq = check.Required<const float>(args[2], "rendered depth_sq", {h, w});
  in.rendered_alpha = check.Required<const float>(args[3], "rendered alpha", {h, w});
  in.observed_color = check.Required<const float>(args[4], "rgb", {h, w, 3});
  in.observed_depth = check.Required<const float>(args[5], "depth", {h, w});
  in.pixels = h * w;
  return in;
}

loss::MappingLossParams MappingParams(const std::array<float, 3>& params) {
  loss::MappingLossParams p;
  p.color_l1_weight = params[0];
  p.depth_weight = params[1];
  p.uncertainty_floor = params[2];
  return p;
}

loss::MappingLossGrads MappingGradsFrom(TensorChecker& check, const LossGradArgs& args,
                                        const MappingInputArgs& inputs) {
  const int64_t h = inputs[1]->shape[0], w = inputs[1]->shape[1];
  loss::MappingLossGrads g;
  g.rendered_color = check.Required<float>(args[0], "grad rendered color", {h, w, 3});
  g.rendered_depth = check.Required<float>(args[1], "grad rendered depth", {h, w});
  return g;
}

}  // namespace glc::bindings
