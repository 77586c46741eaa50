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

}  // namespace glc::bindings
